//! Framing help on the Ready screen (issue 11, item 2): the appliance idles
//! in front of a synthetic patient who exercises in full view and then walks
//! out of the picture (a lead-in clip played backwards), with the landmark
//! network fitted; the Ready screen's framing must start at "all in view"
//! and change when the person leaves. Run in release: `cargo test
//! --release -p kinogram-tests --test framing`.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::sync::{Arc, Mutex};

use kinogram::firmware::{CardOutput, Presenter, SessionView, Status};
use kinogram_hal::display::{Cmd, Gray, Screen, Size, VectorList};
use kinogram_hal::error::ErrorType;
use kinogram_hal::{FrameBuf, FrameFormat, FrameInfo, FrameSource};
use kinogram_sim::device::run_device;
use kinogram_sim::run::{sim_board, DetectorChoice};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};
use kinogram_sim::SimError;

/// Remembers the framing line of every Ready screen.
#[derive(Clone, Default)]
struct Framings(Arc<Mutex<Vec<Option<String>>>>);

impl Presenter for Framings {
    fn status(&mut self, status: &Status, _size: Size) -> Screen {
        if let Status::Ready { framing, .. } = status {
            self.0.lock().unwrap().push(framing.clone());
        }
        let mut v = VectorList::new();
        v.push(Cmd::Text {
            origin: (1, 1),
            text: format!("{status:?}"),
            size: 1,
            color: Gray::BLACK,
        });
        Screen::Vector(v)
    }

    fn cards(&mut self, _s: &SessionView<'_>) -> Vec<CardOutput> {
        Vec::new()
    }
}

/// The scene's frames from last to first.
struct Backwards {
    scene: SyntheticScene,
    next: usize,
}

impl ErrorType for Backwards {
    type Error = SimError;
}

impl FrameSource for Backwards {
    fn format(&self) -> FrameFormat {
        self.scene.format()
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, SimError> {
        let n = self.scene.frame_count();
        if self.next >= n {
            return Ok(None);
        }
        self.scene.render_frame(n - 1 - self.next, buf)?;
        let index = self.next as u64;
        self.next += 1;
        Ok(Some(FrameInfo {
            index,
            timestamp_us: index * 40_000,
        }))
    }
}

#[test]
fn the_ready_screen_says_when_the_person_steps_out_of_view() {
    let scene = SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise").unwrap(),
        reps: 1,
        width: 160,
        height: 120,
        lead_in: 2.0,
        seed: 4,
        ..SynthOptions::default()
    })
    .unwrap();
    let board = sim_board();
    let detector = DetectorChoice::Landmark.build(&board, scene.format());
    let out = tempfile::tempdir().unwrap();
    let seen = Framings::default();
    let outcome = run_device(
        &board,
        Backwards { scene, next: 0 },
        "",
        out.path(),
        detector,
        None,
        seen.clone(),
    )
    .unwrap();
    let framings = seen.0.lock().unwrap().clone();
    let all = Some("all in view".to_string());
    assert!(framings.len() >= 3, "{framings:?} {:?}", outcome.log);
    // The first Ready screen comes before any frame: no advice yet.
    assert_eq!(framings[0], None, "{framings:?}");
    assert_eq!(framings[1], all, "{framings:?}");
    let later = &framings[2..];
    assert!(later.iter().any(|f| f != &all), "{framings:?}");
    // Nobody in view at the end: no advice.
    assert_eq!(framings.last(), Some(&None), "{framings:?}");
    // Every Ready screen after the first shows a change.
    assert!(
        framings.windows(2).skip(1).all(|w| w[0] != w[1]),
        "{framings:?}"
    );
    assert!(outcome.log.iter().any(|l| l.starts_with("framing: ")));
}
