//! The board binary: `kinogram --board board-configs/X.toml`.
//!
//! It validates the board configuration and plans the recording budget. The
//! hardware drivers and the firmware loop are separate issues; until they are
//! built this binary says so and exits with status 2 rather than pretending to run.

use std::path::PathBuf;
use std::process::ExitCode;

use kinogram::config::BoardConfig;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let board = match (args.next().as_deref(), args.next()) {
        (Some("--board"), Some(path)) => PathBuf::from(path),
        _ => {
            eprintln!("usage: kinogram --board board-configs/BOARD.toml");
            return ExitCode::from(2);
        }
    };
    match BoardConfig::load(&board) {
        Ok(cfg) => {
            eprintln!(
                "kinogram: board {:?} configured ({} MiB budget); this build has no hardware drivers yet",
                cfg.name,
                cfg.memory_budget_bytes >> 20
            );
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("kinogram: {e}");
            ExitCode::from(2)
        }
    }
}
