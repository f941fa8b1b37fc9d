//! `ScriptedButton` and `SimClock`: edges in order, each once, when the
//! clock reaches them; script parsing and its errors.

// Test helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use kinogram_hal::{ButtonEvent, ButtonEventKind, RecordButton};
use kinogram_sim::button::{Press, ScriptedButton, SimClock, DEFAULT_HOLD_US};

fn pressed(t: u64) -> ButtonEvent {
    ButtonEvent {
        kind: ButtonEventKind::Pressed,
        timestamp_us: t,
    }
}

fn released(t: u64) -> ButtonEvent {
    ButtonEvent {
        kind: ButtonEventKind::Released,
        timestamp_us: t,
    }
}

/// Every event available now.
fn drain(b: &mut impl RecordButton<Error = std::convert::Infallible>) -> Vec<ButtonEvent> {
    let mut out = Vec::new();
    while let Ok(Some(e)) = b.poll_event() {
        out.push(e);
    }
    out
}

#[test]
fn script_parses_to_presses() {
    let b = ScriptedButton::parse("1.0,4.5:1.2", SimClock::new()).unwrap();
    assert_eq!(
        b.presses(),
        [
            Press {
                at_us: 1_000_000,
                hold_us: DEFAULT_HOLD_US
            },
            Press {
                at_us: 4_500_000,
                hold_us: 1_200_000
            },
        ]
    );
    let spaced = ScriptedButton::parse(" 1 , 2.25 : 0.5 ", SimClock::new()).unwrap();
    assert_eq!(spaced.presses()[1].at_us, 2_250_000);
    assert_eq!(spaced.presses()[1].hold_us, 500_000);
}

#[test]
fn edges_come_when_the_clock_reaches_them() {
    let clock = SimClock::new();
    let mut b = ScriptedButton::parse("1.0,4.5:1.2", clock.clone()).unwrap();
    assert_eq!(drain(&mut b), []);
    clock.set_us(999_999);
    assert_eq!(drain(&mut b), []);
    clock.set_us(1_000_000); // exactly at the press
    assert_eq!(drain(&mut b), [pressed(1_000_000)]);
    assert_eq!(drain(&mut b), [], "each edge once");
    clock.advance_us(100_000);
    assert_eq!(drain(&mut b), [released(1_100_000)]);
    // A big jump delivers every edge passed, in order, with scripted times.
    clock.set_us(60_000_000);
    assert_eq!(drain(&mut b), [pressed(4_500_000), released(5_700_000)]);
    assert!(b.is_finished());
    assert_eq!(drain(&mut b), []);
}

#[test]
fn frame_by_frame_polling_sees_each_edge_once() {
    let clock = SimClock::new();
    let mut b = ScriptedButton::parse("0.5,2:0.4", clock.clone()).unwrap();
    let mut seen = Vec::new();
    for frame in 0..100u64 {
        clock.set_us(frame * 40_000); // 25 fps
        seen.extend(drain(&mut &mut b)); // through the `&mut T` impl too
    }
    assert_eq!(
        seen,
        [
            pressed(500_000),
            released(600_000),
            pressed(2_000_000),
            released(2_400_000)
        ]
    );
}

#[test]
fn empty_script_never_presses() {
    let clock = SimClock::new();
    let mut b = ScriptedButton::parse("  ", clock.clone()).unwrap();
    clock.set_us(u64::MAX);
    assert_eq!(drain(&mut b), []);
    assert!(b.is_finished());
}

#[test]
fn clock_is_shared_between_clones() {
    let clock = SimClock::new();
    let b = ScriptedButton::parse("1", clock.clone()).unwrap();
    clock.advance_us(7);
    assert_eq!(b.clock().now_us(), 7);
    // The handle can cross threads.
    let c = clock.clone();
    std::thread::spawn(move || c.advance_us(3)).join().unwrap();
    assert_eq!(clock.now_us(), 10);
}

#[test]
fn script_errors_are_one_line_and_name_the_entry() {
    let err = |s: &str| {
        ScriptedButton::parse(s, SimClock::new())
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        err("1.0,x"),
        "button script: entry 2 'x': bad press time (expected seconds like 1.5, at most 6 \
         decimals; entries are time[:hold], comma-separated)"
    );
    assert!(err("1.0:").starts_with("button script: entry 1 '1.0:': bad hold time"));
    assert!(err("-1").starts_with("button script: entry 1 '-1': bad press time"));
    assert!(err("1,,2").starts_with("button script: entry 2 '': bad press time"));
    assert!(err("1.0000001").contains("bad press time"));
    assert_eq!(
        err("1:0"),
        "button script: press 1 at 1 s: hold time must be above 0"
    );
    assert_eq!(
        err("1:2,2.5"),
        "button script: press 2 at 2.5 s starts before the previous press is released \
         (at 3 s); presses must be in time order"
    );
    assert!(err("5,1").contains("press 2 at 1 s starts before"));
    let e = ScriptedButton::new(
        vec![Press {
            at_us: u64::MAX,
            hold_us: 1,
        }],
        SimClock::new(),
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "button script: press 1: release time overflows"
    );
}
