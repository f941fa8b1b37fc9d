//! The pure pipeline: one module per stage of Lu & Jiang.
//!
//! Everything here is integer or fixed-point arithmetic on caller-owned
//! buffers, so one clip gives bit-identical results on every machine. No
//! floats, no files, no clocks, no threads, no hash-map iteration.
#![deny(clippy::float_arithmetic)]
#![warn(clippy::cast_possible_truncation, clippy::cast_sign_loss)]

pub mod associate;
pub mod background;
pub mod budget;
pub mod classical;
pub mod clip;
pub mod combined;
pub mod depict;
pub mod flow;
pub mod follow;
pub mod framing;
pub mod fx;
pub mod image;
pub mod landmark;
pub mod nn;
pub mod parts;
pub mod physio;
pub mod rng;
pub mod segment;
pub mod session;
pub mod store;
pub mod thumbs;
pub mod trajectory;
