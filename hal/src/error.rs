//! Error traits shared by every device: a concrete error per driver, and a
//! coarse [`ErrorKind`] that generic code reacts to (retry on `Timeout`,
//! "camera lost" on `Disconnected`).

use core::convert::Infallible;
use core::fmt;

/// What kind of failure a device reported.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// The device went away (camera unplugged, serial port closed).
    Disconnected,
    /// The device did not answer in time; retrying may help.
    Timeout,
    /// The device is busy with an earlier request.
    Busy,
    /// The device or the input delivered data in a form we cannot read.
    Format,
    /// Anything else.
    Other,
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ErrorKind::Disconnected => "disconnected",
            ErrorKind::Timeout => "timed out",
            ErrorKind::Busy => "busy",
            ErrorKind::Format => "bad data format",
            ErrorKind::Other => "device error",
        })
    }
}

/// A device error.
pub trait Error: std::error::Error + Send + Sync + 'static {
    /// The coarse kind of this error.
    fn kind(&self) -> ErrorKind;
}

impl Error for Infallible {
    fn kind(&self) -> ErrorKind {
        match *self {}
    }
}

/// Carries a device's error type.
pub trait ErrorType {
    /// The error this device returns.
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}
