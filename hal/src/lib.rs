//! Hardware traits of the Kinogram appliance, in the style of embedded-hal 1.0.
//!
//! Four small capability traits — [`FrameSource`], [`RecordButton`],
//! [`CardDisplay`], [`CardPrinter`] — each with an associated error type whose
//! [`Error::kind`] is all that generic code looks at. Every method is blocking,
//! the caller owns every buffer, and methods return small `Copy` metadata.
//! Time comes from the devices (frame and button timestamps), never from a
//! clock read here.
//!
//! Real Linux drivers live under `linux/` behind cargo features (`serial`,
//! `v4l2`, `gpio`, `libcamera`); their device-free parts (pixel conversion,
//! the capture state machine, the button's press logic) are always built and
//! tested. The simulator crate implements the same traits over files.

pub mod button;
pub mod display;
pub mod error;
pub mod frame;
pub mod linux;
pub mod mailbox;
pub mod printer;

pub use button::{ButtonEvent, ButtonEventKind, RecordButton};
pub use display::{CardDisplay, Cmd, EinkFrame, Gray, Screen, Size, VectorList};
pub use error::{Error, ErrorKind, ErrorType};
pub use frame::{Fps, FrameBuf, FrameFormat, FrameInfo, FrameSource, PixelFormat};
pub use printer::{CardPrinter, PrintRaster};
