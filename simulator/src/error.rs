//! The one error type of the simulated devices and commands: the input it
//! concerns and what is wrong with it, printed as one line.

use std::fmt;

use kinogram_hal::ErrorKind;

/// A problem with a named input (file, folder, option).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimError {
    /// The file, folder or option the problem is in.
    pub input: String,
    /// What is wrong, in words.
    pub message: String,
    /// The coarse kind, as hal devices report it.
    pub kind: ErrorKind,
}

impl SimError {
    /// A problem of `kind` with `input`.
    pub fn new(input: impl fmt::Display, kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            input: input.to_string(),
            message: message.into(),
            kind,
        }
    }

    /// A malformed input.
    pub fn format(input: impl fmt::Display, message: impl Into<String>) -> Self {
        Self::new(input, ErrorKind::Format, message)
    }

    /// An I/O failure on `input`.
    pub fn io(input: impl fmt::Display, err: &std::io::Error) -> Self {
        let kind = match err.kind() {
            std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock => ErrorKind::Timeout,
            std::io::ErrorKind::NotFound | std::io::ErrorKind::BrokenPipe => {
                ErrorKind::Disconnected
            }
            _ => ErrorKind::Other,
        };
        let message = match err.kind() {
            std::io::ErrorKind::NotFound => "no such file or directory".to_string(),
            _ => err.to_string(),
        };
        Self::new(input, kind, message)
    }
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.input, self.message)
    }
}

impl std::error::Error for SimError {}

impl kinogram_hal::Error for SimError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}
