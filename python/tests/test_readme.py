"""The README's Python example runs as written (a notebook user pastes it)."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_readme_python_example_runs(capsys):
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Python\n", 1)
    assert len(section) == 2, "README.md has no `## Python` section"
    body = section[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", body, flags=re.S)
    assert blocks, "the README's Python section has no ```python example"
    for code in blocks:
        exec(compile(code, "README.md (Python)", "exec"), {})
    assert "converged" in capsys.readouterr().out


def test_help_teaches():
    import pydoc

    import unisphere

    text = pydoc.render_doc(unisphere.optimize, renderer=pydoc.plaintext)
    for words in ["potential", "v3 = (r0/r)^α", "gtol", "KeyboardInterrupt", "e.result.points", "ValueError"]:
        assert words in text, words
    assert "OptimizeResult" in pydoc.render_doc(unisphere, renderer=pydoc.plaintext)
