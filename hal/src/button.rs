//! The record button: debounced edges with the time they happened.
//!
//! The button reports raw presses and releases; telling short, long and double
//! presses apart is the firmware's job (the thresholds are in the board config).

use crate::error::ErrorType;

/// Which edge a [`ButtonEvent`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ButtonEventKind {
    /// The button went down.
    Pressed,
    /// The button came up.
    Released,
}

/// A debounced button edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ButtonEvent {
    /// Down or up.
    pub kind: ButtonEventKind,
    /// When it happened, in microseconds on the same clock as the frames.
    pub timestamp_us: u64,
}

/// A push button.
pub trait RecordButton: ErrorType {
    /// The next debounced edge, if one has happened since the last call.
    fn poll_event(&mut self) -> Result<Option<ButtonEvent>, Self::Error>;
}

impl<T: RecordButton + ?Sized> RecordButton for &mut T {
    fn poll_event(&mut self) -> Result<Option<ButtonEvent>, Self::Error> {
        T::poll_event(self)
    }
}
