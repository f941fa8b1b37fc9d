//! The session's summary card: what a physiotherapist files after the
//! movement cards (§2.3 stops at pictures; the numbers come from
//! [`super::physio`]). An output-independent model, laid out by
//! `crate::render::layout` like the cards.
//!
//! It lists the exercise time (the frames covered by movements), each
//! movement with its repetitions and tempo, and a range-of-motion table:
//! per movement, the image-plane angles that moved in it by at least
//! [`ROM_MIN_RANGE`], per side, min / max / range in degrees, with the angle
//! convention printed under the table and whether the sides are the
//! patient's or only "A/B". With an earlier session of the same patient and
//! movement ([`Earlier`], found by `crate::firmware::compare`), every row
//! carries the change since then.
//!
//! Everything is integer (tenths of a degree), formatted here, so the card
//! reads the same on every machine.

use super::physio::{Deci, Joint, Physio};

/// A ROM row is listed when the angle spans at least this much within the
/// movement (tenths of a degree): the joints that took part in it.
pub const ROM_MIN_RANGE: Deci = 100;
/// Rows of the ROM table at most (the card has room for this many).
pub const ROM_ROWS: usize = 10;

/// The angle convention, as printed under the table.
pub const CONVENTION: &str = "Image-plane angles, degrees (0\u{b0} = hanging / straight): \
     shoulder = upper arm vs torso, elbow = forearm vs upper arm, hip = thigh vs torso, \
     knee = shank vs thigh, trunk = torso vs vertical.";

/// One movement of an earlier session that matches a movement of this
/// one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EarlierMovement {
    /// Index of the matching movement in this session's [`Physio`].
    pub movement: usize,
    /// Its repetitions then.
    pub repetitions: usize,
    /// Its ranges then: `(joint name, side name, range)`, tenths of a degree.
    pub rom: Vec<(String, String, Deci)>,
}

/// The earlier session compared with (same patient code).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Earlier {
    /// How the card names it, e.g. "session 3 (2026-12-06 09:30)".
    pub label: String,
    /// The movements that match one of this session's.
    pub movements: Vec<EarlierMovement>,
}

/// One movement row.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MovementRow {
    /// What moved, e.g. "elbow flexion".
    pub name: String,
    /// Repetitions counted.
    pub repetitions: usize,
    /// Seconds per repetition, "2.4 s", or "–".
    pub tempo: String,
    /// Change of the count since the earlier session, e.g. "+2 reps".
    pub change: Option<String>,
}

/// One ROM row.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RomRow {
    /// 1-based movement number it belongs to.
    pub movement: usize,
    /// Joint name ("shoulder").
    pub joint: String,
    /// Side name ("left", "right", "A", "B", "both").
    pub side: String,
    /// Smallest angle, tenths of a degree.
    pub min: Deci,
    /// Largest angle.
    pub max: Deci,
    /// Change of the range since the earlier session, tenths of a degree.
    pub change: Option<Deci>,
}

/// The summary card's model.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionSummary {
    /// "Session summary".
    pub title: String,
    /// Date and time of the recording, or "time unknown".
    pub time: String,
    /// "patient P-0042", when a code was shown.
    pub patient: Option<String>,
    /// "exercise 24.6 s of 31.0 s".
    pub exercise: String,
    /// One row per movement, in time order.
    pub movements: Vec<MovementRow>,
    /// The ROM table.
    pub rom: Vec<RomRow>,
    /// Rows left out of the table for room.
    pub rom_more: usize,
    /// How the sides are named.
    pub sides: String,
    /// The angle convention ([`CONVENTION`]).
    pub convention: String,
    /// "Compared with session 3 (...)" when there is an earlier session.
    pub compared: Option<String>,
    /// Plain-language notes.
    pub notes: Vec<String>,
}

/// `v` tenths as "12.3".
pub fn tenths(v: i64) -> String {
    let sign = if v < 0 { "-" } else { "" };
    format!("{sign}{}.{}", v.abs() / 10, v.abs() % 10)
}

/// Tenths of a second of `frames` at `fps_milli`, rounded.
fn ds(frames: usize, fps_milli: u64) -> i64 {
    let f = u64::try_from(frames).unwrap_or(u64::MAX / 10_000);
    let v = (f.saturating_mul(10_000) + fps_milli / 2) / fps_milli.max(1);
    i64::try_from(v).unwrap_or(i64::MAX)
}

/// The side name of slot `k` of `joint` under `p`'s naming.
fn side_name(p: &Physio, joint: Joint, k: usize) -> &'static str {
    if joint.is_paired() {
        p.sides.name(k)
    } else {
        "both"
    }
}

/// The summary card of a session: `physio` its numbers, `frames` and
/// `fps_milli` the clip, `time` the recording's wall time, `patient` its
/// code, `earlier` the session compared with.
pub fn summarize_session(
    physio: &Physio,
    frames: usize,
    fps_milli: u64,
    time: Option<&str>,
    patient: Option<&str>,
    earlier: Option<&Earlier>,
) -> SessionSummary {
    let covered: usize = physio
        .movements
        .iter()
        .map(|m| m.frames.end.saturating_sub(m.frames.start))
        .sum();
    let exercise = format!(
        "exercise {} s of {} s",
        tenths(ds(covered, fps_milli)),
        tenths(ds(frames, fps_milli))
    );
    let then = |i: usize| earlier.and_then(|e| e.movements.iter().find(|m| m.movement == i));
    let movements = physio
        .movements
        .iter()
        .enumerate()
        .map(|(i, m)| MovementRow {
            name: m.joint.movement().to_string(),
            repetitions: m.repetitions.len(),
            tempo: if m.tempo_ms > 0 {
                format!("{} s", tenths(i64::from(m.tempo_ms / 100)))
            } else {
                "\u{2013}".to_string()
            },
            change: then(i).map(|e| {
                let d = i64::try_from(m.repetitions.len()).unwrap_or(0)
                    - i64::try_from(e.repetitions).unwrap_or(0);
                format!("{d:+} reps")
            }),
        })
        .collect();
    let mut rom = Vec::new();
    for (i, m) in physio.movements.iter().enumerate() {
        for (j, joint) in Joint::ALL.iter().enumerate() {
            if !joint.is_angle() {
                continue;
            }
            for (k, r) in m.rom[j].iter().enumerate() {
                let Some(r) = r else { continue };
                if r.span() < ROM_MIN_RANGE {
                    continue;
                }
                let side = side_name(physio, *joint, k);
                let change = then(i).and_then(|e| {
                    e.rom
                        .iter()
                        .find(|(jn, sn, _)| jn == joint.name() && sn == side)
                        .map(|(_, _, range)| r.span() - range)
                });
                rom.push(RomRow {
                    movement: i + 1,
                    joint: joint.name().to_string(),
                    side: side.to_string(),
                    min: r.min,
                    max: r.max,
                    change,
                });
            }
        }
    }
    let rom_more = rom.len().saturating_sub(ROM_ROWS);
    rom.truncate(ROM_ROWS);
    let sides = match physio.sides {
        super::physio::Sides::Unknown => {
            "Sides A / B: not told apart from this view (no guess is made).".to_string()
        }
        _ => "Left and right are the patient's.".to_string(),
    };
    let mut notes = Vec::new();
    if physio.movements.is_empty() {
        notes.push("No movement was found in this recording.".to_string());
    }
    if physio
        .movements
        .iter()
        .any(|m| !m.joint.is_angle() && m.joint != Joint::Height && m.joint != Joint::Trunk)
    {
        notes.push(
            "Movements toward the camera are counted from foreshortening; their angles are \
             not measured in the image plane."
                .to_string(),
        );
    }
    if physio.movements.iter().any(|m| m.joint == Joint::Height) {
        notes.push(
            "A squat seen from the front bends hips and knees toward the camera: it is counted \
             from how low the pelvis goes, and those angles are not measured in the image plane."
                .to_string(),
        );
    }
    SessionSummary {
        title: "Session summary".to_string(),
        time: match time {
            Some(t) if !t.trim().is_empty() => t.trim().to_string(),
            _ => "time unknown".to_string(),
        },
        patient: patient.map(|p| format!("patient {p}")),
        exercise,
        movements,
        rom,
        rom_more,
        sides,
        convention: CONVENTION.to_string(),
        compared: earlier.map(|e| format!("Changes since {}.", e.label)),
        notes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::physio::{Movement, Range, Repetition, Sides};
    use crate::summarize::Segment;

    pub(crate) fn physio() -> Physio {
        let mut rom = [[None; 2]; 10];
        rom[0] = [
            Some(Range { min: 50, max: 1500 }),
            Some(Range { min: 40, max: 1420 }),
        ];
        rom[1][0] = Some(Range { min: 0, max: 60 });
        let rep = Repetition {
            start: 10,
            end: 60,
            rom,
        };
        Physio {
            movements: vec![Movement {
                joint: Joint::Shoulder,
                segments: vec![0, 1, 2, 3],
                frames: Segment { start: 0, end: 150 },
                repetitions: vec![rep.clone(), rep],
                rom,
                tempo_ms: 2000,
                peak_speed: 1200,
                features: [1460, 60, 0, 0, 0, 0, 0, 0, 0, 0],
            }],
            sides: Sides::OneIsLeft,
        }
    }

    #[test]
    fn lists_movements_rom_and_changes() {
        let p = physio();
        let s = summarize_session(&p, 200, 25_000, Some("2026-12-13 09:30"), Some("P-7"), None);
        assert_eq!(s.exercise, "exercise 6.0 s of 8.0 s");
        assert_eq!(s.movements[0].repetitions, 2);
        assert_eq!(s.movements[0].tempo, "2.0 s");
        // The elbow moved 6°: below the table's threshold.
        let rows: Vec<(&str, &str)> = s
            .rom
            .iter()
            .map(|r| (r.joint.as_str(), r.side.as_str()))
            .collect();
        assert_eq!(rows, [("shoulder", "left"), ("shoulder", "right")]);
        assert!(s.compared.is_none() && s.rom[0].change.is_none());
        let e = Earlier {
            label: "session 1".into(),
            movements: vec![EarlierMovement {
                movement: 0,
                repetitions: 3,
                rom: vec![("shoulder".into(), "left".into(), 1200)],
            }],
        };
        let s = summarize_session(&p, 200, 25_000, None, None, Some(&e));
        assert_eq!(s.movements[0].change.as_deref(), Some("-1 reps"));
        assert_eq!(s.rom[0].change, Some(250));
        assert_eq!(s.rom[1].change, None, "no earlier right shoulder");
        assert_eq!(s.compared.as_deref(), Some("Changes since session 1."));
        assert_eq!(tenths(-25), "-2.5");
    }

    #[test]
    fn a_squat_counted_on_the_pelvis_says_why_knees_have_no_angle() {
        let mut p = physio();
        assert!(summarize_session(&p, 200, 25_000, None, None, None)
            .notes
            .is_empty());
        p.movements[0].joint = Joint::Height;
        let s = summarize_session(&p, 200, 25_000, None, None, None);
        assert_eq!(s.movements[0].name, "squat / rise");
        assert_eq!(s.notes.len(), 1);
        assert!(
            s.notes[0].contains("how low the pelvis goes"),
            "{:?}",
            s.notes
        );
    }
}
