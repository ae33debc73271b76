"""Shared fixtures: the command-line binary the Python results are compared with."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _binary() -> pathlib.Path:
    # scripts/test sets UNISPHERE_BIN; else the root crate's release build.
    env = os.environ.get("UNISPHERE_BIN")
    if env:
        return pathlib.Path(env)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "release" / "unisphere"


@pytest.fixture(scope="session")
def cli():
    """Runs the real `unisphere` binary; returns its CompletedProcess (text)."""
    exe = _binary()
    if not exe.exists():
        pytest.fail(
            f"{exe} not found: build it with `cargo build --release` at the root "
            "(or set UNISPHERE_BIN); the Python ≡ CLI tests need it"
        )

    def run(*args, check=True):
        p = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"unisphere {' '.join(map(str, args))} failed:\n{p.stderr}")
        return p

    return run
