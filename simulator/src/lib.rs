//! The Kinogram simulator: the hal traits implemented over files, a synthetic
//! clip generator with exact ground truth, and the `run` / `eval` / `demo`
//! commands of the `kinogram-sim` binary.
//!
//! Every device here runs the same `Recorder` and `summarize` code as the
//! board; `run` is the reference that tests and outside tools score.

pub mod archive_cmd;
pub mod button;
pub mod cards;
pub mod device;
pub mod display;
pub mod error;
pub mod eval;
pub mod flowcmd;
pub mod heap;
pub mod imagedir;
pub mod panel_emulator;
pub mod physio_eval;
pub mod printer;
pub mod printer_emulator;
pub mod qrscene;
pub mod run;
pub mod synth;
pub mod truth;
mod watch;
pub mod y4m;

pub use error::SimError;

/// The shared real clips under `shared_dir()/data/real`, each a folder
/// with `frames/` and `truth.json`, in the order figures are printed.
pub const REAL_CLIPS: [&str; 5] = [
    "jumping_jacks_a",
    "taiji_hybrik",
    "bicep_curl",
    "jhmdb_catch_goalkeeping",
    "davis_dance-twirl",
];

/// The shared data folder beside the repository (`../shared`), which tests
/// and benchmarks read in place; `KINOGRAM_SHARED` overrides it.
pub fn shared_dir() -> std::path::PathBuf {
    std::env::var_os("KINOGRAM_SHARED")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared"))
}
