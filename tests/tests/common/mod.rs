//! Test doubles shared by the firmware tests.

use std::sync::{Arc, Mutex};

use kinogram::firmware::{CardOutput, Presenter, SessionView, Status};
use kinogram_hal::display::{Cmd, Gray, Screen, Size, VectorList};
use kinogram_hal::printer::PrintRaster;

/// A presenter that names every screen it makes. By default it remembers
/// the names in order and makes one card per segment;
/// [`Names::fixed_cards`] makes a fixed number and remembers nothing (for
/// long runs whose heap is measured).
#[derive(Clone, Default)]
pub struct Names {
    seen: Option<Arc<Mutex<Vec<String>>>>,
    cards: Option<usize>,
}

#[allow(dead_code)]
impl Names {
    /// Remembers every screen; one card per segment.
    pub fn recording() -> Self {
        Self {
            seen: Some(Arc::default()),
            cards: None,
        }
    }

    /// Exactly `n` cards per session, nothing remembered.
    pub fn fixed_cards(n: usize) -> Self {
        Self {
            seen: None,
            cards: Some(n),
        }
    }

    /// The names of every screen made so far.
    pub fn all(&self) -> Vec<String> {
        self.seen
            .as_ref()
            .map(|s| s.lock().unwrap().clone())
            .unwrap_or_default()
    }

    fn named(&self, name: String) -> Screen {
        let mut v = VectorList::new();
        v.push(Cmd::Text {
            origin: (10, 10),
            text: name.clone(),
            size: 1,
            color: Gray::BLACK,
        });
        if let Some(s) = &self.seen {
            s.lock().unwrap().push(name);
        }
        Screen::Vector(v)
    }
}

impl Presenter for Names {
    fn status(&mut self, status: &Status, _size: Size) -> Screen {
        let name = match status {
            Status::Ready { .. } => "ready".to_string(),
            Status::Recording { elapsed_s, .. } => format!("recording {elapsed_s}"),
            Status::Processing { .. } => "processing".to_string(),
            Status::Message { title, .. } => format!("message {title}"),
        };
        self.named(name)
    }

    fn cards(&mut self, s: &SessionView<'_>) -> Vec<CardOutput> {
        let n = self
            .cards
            .unwrap_or_else(|| s.report.segments.as_ref().map_or(1, Vec::len));
        (0..n)
            .map(|i| {
                let name = format!("card {}", i + 1);
                CardOutput {
                    file: format!("card-{:02}.png", i + 1),
                    png: name.clone().into_bytes(),
                    screen: self.named(name),
                    print: s.printer_width.map(|w| PrintRaster::new(w, 8)),
                    segments: None,
                }
            })
            .collect()
    }
}
