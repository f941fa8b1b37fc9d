//! Real Linux drivers, one file per backend, each behind a cargo feature:
//! - `serial`: the Waveshare 4.3" UART e-paper module
//!   ([`epaper::SerialEpaper`]) and ESC/POS thermal printers
//!   ([`escpos::EscPosPrinter`]);
//! - `v4l2`: V4L2 capture ([`v4l2::V4l2Device`] under
//!   [`v4l2_stream::V4l2Source`]);
//! - `gpio`: the record button, status LED and panel pins on the GPIO
//!   character device ([`gpio::CdevEdges`] under [`gpio::Button`], [`gpio::CdevLed`],
//!   [`gpio::CdevPanelPins`]);
//! - `libcamera`: libcamera capture (off by default).
//!
//! What needs no device is built without any feature and tested here:
//! pixel-format conversion ([`v4l2_convert`]), the capture state machine
//! over a trait for the ioctl layer ([`v4l2_stream`]), and the press logic
//! above GPIO edge events ([`gpio::Debouncer`], [`gpio::Button`]).
//!
//! The serial drivers only encode and push bytes; they are generic over the
//! byte transport so the same code runs on a `serialport` port on the board,
//! on a pseudo-terminal against the simulator's emulators in CI, and on an
//! in-memory mock in the unit tests. The transport is the small
//! `Transport` trait (write all, read with a timeout), implemented here for
//! `serialport`'s `TTYPort` and `Box<dyn SerialPort>`.

#[cfg(feature = "serial")]
pub mod epaper;
#[cfg(feature = "serial")]
pub mod escpos;
pub mod gpio;
#[cfg(feature = "libcamera")]
pub mod libcamera;
#[cfg(feature = "v4l2")]
pub mod v4l2;
pub mod v4l2_convert;
pub mod v4l2_stream;

#[cfg(feature = "serial")]
mod transport;
#[cfg(feature = "serial")]
pub use transport::*;
