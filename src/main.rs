//! The `unisphere` command line: one file per subcommand in `cli/`.

mod cli;

use clap::Parser;
use std::process::ExitCode;

/// Prints the library's warnings (the `log` crate) to stderr as "warning: …".
struct StderrLog;

impl log::Log for StderrLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Warn
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            eprintln!("{}: {}", r.level().as_str().to_lowercase(), r.args());
        }
    }
    fn flush(&self) {}
}

fn main() -> ExitCode {
    // Mesa's Vulkan drivers print an error line when XDG_RUNTIME_DIR is unset (as in CI and
    // containers); compute needs no display, so point it somewhere harmless. Set here, before
    // any thread starts.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    // `unisphere measure … | head -1`: a closed pipe ends the process quietly, as it does
    // for cat or grep, instead of a panic in println!. (Files are not pipes: an atomic write
    // to disk never sees SIGPIPE.)
    #[cfg(unix)]
    // SAFETY: restoring a default signal disposition before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let _ = log::set_logger(&StderrLog).map(|()| log::set_max_level(log::LevelFilter::Warn));
    let args = cli::Cli::parse();
    match cli::execute(args) {
        Ok(()) => ExitCode::SUCCESS,
        // What was saved, and how to resume, is printed where it happened.
        Err(e) if e.downcast_ref::<cli::interrupt::Interrupted>().is_some() => {
            ExitCode::from(cli::interrupt::EXIT_CODE)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
