//! The `vti` command. `cli.rs` declares the flags, one file per subcommand does the work, and
//! `main` prints an error once and exits non-zero.
#![allow(clippy::print_stdout, reason = "a command-line tool prints its results")]

mod bench;
mod benchbus;
mod benchrt;
mod benchworld;
mod cli;
mod drive;
mod fmu;
mod outputs;
mod plate;
mod plot;
mod run;
mod serve;
mod soak;

use clap::Parser;
use cli::{Cli, Command};
use std::process::ExitCode;
use tracing_subscriber::EnvFilter;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(&cli.log));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
    let result = match &cli.command {
        Command::Plate(args) => plate::run(args),
        Command::Bench(args) => bench::run_bench(args),
        Command::BenchWorld(args) => benchworld::run(args),
        Command::Run(args) => run::run(args),
        Command::Serve(args) => serve::run(args),
        Command::Drive(args) => drive::run(args),
        Command::BenchBus(args) => benchbus::run(args),
        Command::BenchRt(args) => benchrt::run(args),
        Command::BenchPong(args) => benchbus::pong(args),
        Command::Soak(args) => soak::run(args),
        Command::Fmu(args) => fmu::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
