//! Scoring of card arrows against the synthetic generator's truth, shared
//! by the depiction tests (truth tracks) and the pipeline measurement.

use kinogram::pipeline::depict::Card;
use kinogram::pipeline::parts::{Part, COORD_ONE};
use kinogram::summarize::Segment;
use kinogram_sim::cards::{distal_joint, part_joints};
use kinogram_sim::truth::Truth;

/// Counts of one scoring run.
#[derive(Default, Debug)]
pub struct Tally {
    pub arrows: usize,
    pub within_30: usize,
    /// Arrows whose part truly moved < 5 % of the torso (neither of its
    /// end joints got that far from where it started).
    pub still_with_arrow: usize,
    /// Parts that truly moved ≥ 5 % but got no arrow (not a gate: the
    /// clutter threshold drops short ones on purpose).
    pub moved_without_arrow: usize,
    /// Arrows whose distal joint ends where it started (net displacement
    /// < 5 % of the torso, an out-and-back or a part turning about its
    /// distal end): the angle is undefined and not counted.
    pub undefined: usize,
    pub worst: Vec<String>,
}

fn torso_px(truth: &Truth, t: usize) -> Option<f64> {
    let n = truth.joint("neck")?[t]?;
    let p = truth.joint("pelvis")?[t]?;
    Some((n[0] - p[0]).hypot(n[1] - p[1]))
}

/// Scores the arrows of `cards` (card `i` stands for `segs[i]`) against
/// the true motion of each part's distal joint.
#[allow(clippy::float_arithmetic)]
pub fn score_cards(
    truth: &Truth,
    cards: &[Card],
    segs: &[Segment],
    label: &str,
    tally: &mut Tally,
) {
    for (card, seg) in cards.iter().zip(segs) {
        let mut torso: Vec<f64> = (seg.start..seg.end)
            .filter_map(|t| torso_px(truth, t))
            .collect();
        torso.sort_by(f64::total_cmp);
        let Some(&torso) = torso.get(torso.len() / 2) else {
            continue;
        };
        for part in Part::ALL {
            let track = truth.joint(distal_joint(part)).unwrap();
            let Some(p0) = track[seg.start] else { continue };
            // How far the part truly moved: the farthest either of its end
            // joints got from where it started (a rigid segment's points
            // move no farther). A lower leg turning about a still ankle, or
            // a trunk bending over still hips, moved.
            let (proximal, distal) = part_joints(part);
            let moved = [proximal, distal]
                .into_iter()
                .filter_map(|j| {
                    let track = truth.joint(j)?;
                    let q0 = (*track.get(seg.start)?)?;
                    Some(
                        (seg.start..seg.end)
                            .filter_map(|t| *track.get(t)?)
                            .map(|p| (p[0] - q0[0]).hypot(p[1] - q0[1]))
                            .fold(0.0, f64::max),
                    )
                })
                .fold(0.0, f64::max);
            let arrow = card.arrows.iter().find(|a| a.part == part);
            match arrow {
                Some(a) => {
                    tally.arrows += 1;
                    if moved < 0.05 * torso {
                        tally.arrows -= 1;
                        tally.still_with_arrow += 1;
                        tally.worst.push(format!(
                            "{label} {}..{} {}: arrow, moved {moved:.1} px",
                            seg.start,
                            seg.end,
                            part.name()
                        ));
                        continue;
                    }
                    let Some(p1) = track[seg.end - 1] else {
                        continue;
                    };
                    let (tx, ty) = (p1[0] - p0[0], p1[1] - p0[1]);
                    if tx.hypot(ty) < 0.05 * torso {
                        tally.arrows -= 1;
                        tally.undefined += 1;
                        continue;
                    }
                    let (q0, q1) = (a.points[0], a.points[a.points.len() - 1]);
                    let c = f64::from(COORD_ONE);
                    let (ax, ay) = (f64::from(q1.x - q0.x) / c, f64::from(q1.y - q0.y) / c);
                    let cos = (tx * ax + ty * ay) / (tx.hypot(ty) * ax.hypot(ay)).max(1e-9);
                    let angle = cos.clamp(-1.0, 1.0).acos().to_degrees();
                    if angle <= 30.0 {
                        tally.within_30 += 1;
                    } else {
                        tally.worst.push(format!(
                            "{label} {}..{} {}: {angle:.0}° (true {tx:.1},{ty:.1}; arrow {ax:.1},{ay:.1})",
                            seg.start,
                            seg.end,
                            part.name()
                        ));
                    }
                }
                None if moved >= 0.05 * torso => tally.moved_without_arrow += 1,
                None => {}
            }
        }
    }
}
