//! The `dtm-retarget` command line.

use std::process::ExitCode;

use clap::Parser;

mod cli;

use cli::args::{Cli, Command};
use cli::commands::*;
use cli::warnings::WARNINGS;

fn main() -> ExitCode {
    if log::set_logger(&WARNINGS).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
    // Panics inside pipeline threads are caught and reported as errors naming the
    // stage; anything else is a bug, reported in one line.
    std::panic::set_hook(Box::new(|info| {
        let t = std::thread::current();
        let name = t.name().unwrap_or("");
        if !dtm_retarget::runtime::is_pipeline_thread(name) {
            eprintln!("error: internal error (please report): {info}");
        }
    }));
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let r = match cli.command {
        Command::Analyze(a) => analyze(a),
        Command::Transcode(a) => transcode(a),
        Command::Demo(a) => demo(a),
        Command::Live(a) => live(a),
        Command::Devices => devices(),
        Command::Run(a) => run_file(a),
        Command::Validate(a) => validate(a),
        Command::Config(a) => print_config(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            f.print();
            ExitCode::from(f.exit_code())
        }
    }
}
