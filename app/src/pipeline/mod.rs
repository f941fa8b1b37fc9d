//! The pure pipeline: one module per stage of Lu & Jiang.
//!
//! Everything here is integer or fixed-point arithmetic on caller-owned
//! buffers, so one clip gives bit-identical results on every machine. No
//! floats, no files, no clocks, no threads, no hash-map iteration.
#![deny(clippy::float_arithmetic)]
#![warn(clippy::cast_possible_truncation, clippy::cast_sign_loss)]

pub mod background;
pub mod budget;
pub mod clip;
pub mod flow;
pub mod fx;
pub mod image;
pub mod nn;
pub mod parts;
pub mod segment;
