//! `kinogram-sim`: the simulator's command line.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Kinogram simulator: synthetic clips, runs of the pipeline, scoring.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(2);
        }
    };
    match cli.command {}
}
