//! Kinogram turns an exercise clip into a few static movement cards, after Lu
//! & Jiang, "Human movement summarization and depiction from videos".
//!
//! - [`pipeline`]: the pure, integer-only image and trajectory code, one module
//!   per stage of the paper. It never sees a device, a file or a clock.
//! - [`recorder`]: the per-frame step that runs while recording and keeps a
//!   small fixed record of every frame; [`summarize`] runs the whole-clip
//!   stages over that record after stop.
//! - [`config`]: the board configuration, validated once.
//! - [`report`]: the `report.json` that outside tools read.
//! - [`firmware`]: the appliance loop (press to record, cards, archive),
//!   shared by the board binary and the simulator.
//! - [`patient`]: pseudonymous patient codes and the camera's QR card reader.
//! - `devices` (feature `board`, default): the board's real devices opened
//!   from its configuration.

pub mod config;
#[cfg(feature = "board")]
pub mod devices;
pub mod firmware;
#[cfg(feature = "nn-reference")]
pub mod nnref;
pub mod patient;
pub mod pipeline;
pub mod recorder;
pub mod render;
pub mod report;
pub mod summarize;
