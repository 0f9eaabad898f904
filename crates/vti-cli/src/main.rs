//! The `vti` command. `cli.rs` declares the flags, one file per subcommand does the work, and
//! `main` prints an error once and exits non-zero.
#![allow(clippy::print_stdout, reason = "a command-line tool prints its results")]

mod bench;
mod benchbus;
mod benchrt;
mod benchsplit;
mod benchsplitbus;
mod benchworld;
mod bridge;
mod cli;
mod drive;
mod fmu;
mod ground;
mod outputs;
mod plate;
mod plot;
mod risk;
mod run;
mod serve;
mod soak;
mod status;
mod top;
mod view;

use clap::Parser;
use cli::{Cli, Command, LogFormat};
use std::io::IsTerminal;
use std::process::ExitCode;
use tracing_subscriber::EnvFilter;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(&cli.log));
    let json = cli.log_format == LogFormat::Json;
    if matches!(cli.command, Command::Top(_)) {
        // `vti top` owns the terminal: a log line (the client's "waiting for the VTI daemon"
        // once the daemon is gone) would be drawn over its screen. Its state is on the screen.
        tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::sink).init();
    } else if json {
        tracing_subscriber::fmt().json().with_env_filter(filter).with_writer(std::io::stderr).init();
    } else {
        // Escape codes only for a person at a terminal: `vti serve 2>file`, `vti run`'s
        // daemon.log and the Python package's daemon logs get plain text.
        let ansi = std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
        tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_ansi(ansi).init();
    }
    let result = match &cli.command {
        Command::Plate(args) => plate::run(args),
        Command::Bench(args) => bench::run_bench(args),
        Command::BenchWorld(args) => benchworld::run(args),
        Command::Run(args) => run::run(args),
        Command::Serve(args) => serve::run(args),
        Command::Bridge(args) => bridge::run(args),
        Command::Drive(args) => drive::run(args),
        Command::BenchBus(args) => benchbus::run(args),
        Command::BenchRt(args) => benchrt::run(args),
        Command::BenchPong(args) => benchbus::pong(args),
        Command::Soak(args) => soak::run(args),
        Command::Fmu(args) => fmu::run(args),
        Command::Status(args) => status::run(args),
        Command::Top(args) => top::run(args),
        Command::Ground(args) => ground::run(args),
        Command::Risk(args) => risk::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if json => {
            tracing::error!(error = %format!("{e:#}"), "vti {} failed", command_name(&cli.command));
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The subcommand's name as typed (for the JSON error record).
fn command_name(c: &Command) -> String {
    let debug = format!("{c:?}");
    let variant = debug.split(['(', ' ', '{']).next().unwrap_or("");
    let mut name = String::new();
    for (k, ch) in variant.chars().enumerate() {
        if ch.is_ascii_uppercase() && k > 0 {
            name.push('-');
        }
        name.push(ch.to_ascii_lowercase());
    }
    name
}
