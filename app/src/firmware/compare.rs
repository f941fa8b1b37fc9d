//! Comparison with the patient's last session: for a session that carries
//! a patient code, the newest earlier session in the archive with the same
//! code and at least one movement that matches one of this session's.
//!
//! A movement matches when both count on the same joint (the same
//! `physio.movements[].name`) and their feature vectors
//! (`physio.movements[].features`, the per-joint change; see
//! [`crate::pipeline::physio::Features`]) point the same way: cosine at
//! least [`MATCH_PERMILLE`]. Never across patients, and nothing without a
//! code: a session without a code is compared with nothing, and an earlier
//! session without one (or with another) is never read as the patient's.
//! Earlier sessions are read through [`Archive::sessions`] and their
//! `report.json`; unreadable ones are skipped.

use crate::pipeline::physio::{similarity_permille, Features, Physio};
use crate::pipeline::session::{Earlier, EarlierMovement};
use crate::report::Report;

use super::archive::Archive;

/// Two movements are the same exercise when their feature vectors' cosine
/// is at least this, per mille.
pub const MATCH_PERMILLE: i64 = 800;

/// An earlier session found for comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct EarlierSession {
    /// Its archive number.
    pub number: u32,
    /// Its report.
    pub report: Report,
}

fn features_of(v: &[i32]) -> Option<Features> {
    let mut f = [0; 10];
    if v.len() != f.len() {
        return None;
    }
    f.copy_from_slice(v);
    Some(f)
}

/// For each movement of `physio`, the index of the matching movement of
/// `earlier` (its newest match wins when several do).
fn matches(physio: &Physio, earlier: &Report) -> Vec<(usize, usize)> {
    let Some(then) = &earlier.physio else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (i, m) in physio.movements.iter().enumerate() {
        let best = then
            .movements
            .iter()
            .enumerate()
            .filter(|(_, e)| e.name == m.joint.movement())
            .filter_map(|(k, e)| {
                let f = features_of(&e.features)?;
                let s = similarity_permille(&m.features, &f);
                (s >= MATCH_PERMILLE).then_some((s, k))
            })
            .max();
        if let Some((_, k)) = best {
            out.push((i, k));
        }
    }
    out
}

/// The newest session in `archive` with the code `patient` in which a
/// movement of `physio` matches one; `None` without a code.
pub fn find_earlier(
    archive: &Archive,
    patient: Option<&str>,
    physio: &Physio,
) -> Option<EarlierSession> {
    let code = patient?.trim();
    if code.is_empty() {
        return None;
    }
    let sessions = archive.sessions().ok()?;
    for s in sessions.iter().rev() {
        let Ok(bytes) = std::fs::read(s.path.join("report.json")) else {
            continue;
        };
        let Ok(report) = serde_json::from_slice::<Report>(&bytes) else {
            continue;
        };
        if report.patient.as_deref().map(str::trim) != Some(code) {
            continue;
        }
        if !matches(physio, &report).is_empty() {
            return Some(EarlierSession {
                number: s.number,
                report,
            });
        }
    }
    None
}

/// What the summary card shows of `earlier` next to `physio`.
pub fn earlier_view(physio: &Physio, earlier: &EarlierSession) -> Earlier {
    let movements = matches(physio, &earlier.report)
        .into_iter()
        .filter_map(|(i, k)| {
            let e = earlier.report.physio.as_ref()?.movements.get(k)?;
            let rom = e
                .rom
                .iter()
                .flat_map(|(joint, sides)| {
                    sides.iter().map(move |(side, r)| {
                        #[allow(clippy::cast_possible_truncation)]
                        let range = (r.range * 10.0).round() as i32;
                        (joint.clone(), side.clone(), range)
                    })
                })
                .collect();
            Some(EarlierMovement {
                movement: i,
                repetitions: e.repetitions,
                rom,
            })
        })
        .collect();
    Earlier {
        label: format!("session {}", earlier.number),
        movements,
    }
}
