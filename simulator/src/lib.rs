//! The Kinogram simulator: the hal traits implemented over files, a synthetic
//! clip generator with exact ground truth, and the `run` / `eval` / `demo`
//! commands of the `kinogram-sim` binary.
//!
//! Every device here runs the same `Recorder` and `summarize` code as the
//! board; `run` is the reference that tests and outside tools score.

pub mod button;
pub mod display;
pub mod error;
pub mod eval;
pub mod heap;
pub mod imagedir;
pub mod printer;
pub mod run;
pub mod synth;
pub mod truth;
pub mod y4m;

pub use error::SimError;
