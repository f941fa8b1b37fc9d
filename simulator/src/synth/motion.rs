//! The motion script and the 3-D skeleton it drives.
//!
//! A clip is a list of [`Phase`]s laid end to end: an empty scene, a walk-in,
//! a turn to face the camera, then for every exercise and repetition
//! "move out → hold at the top → move back → rest". Moves follow the
//! minimum-jerk profile `10u³ − 15u⁴ + 6u⁵` (Flash & Hogan 1985), whose
//! velocity and acceleration are zero at both ends, so every phase start is a
//! frame where the body is at rest — which is where the truth boundaries sit.
//!
//! The skeleton is built in body units of one head height `H` (the 8-head
//! canon) by forward kinematics from joint angles, so bone lengths are
//! constant by construction. Axes: `x` to the person's left, `y` up, `z`
//! forward (towards the camera when the person faces it), origin between the
//! feet on the floor. A yaw about `y` turns the whole body; the camera is
//! always orthographic along `z`, so a side view is just a yaw of ±90°.

use std::f64::consts::{FRAC_PI_2, PI};

use super::rng::SplitMix64;
use super::{Exercise, View};

/// A 3-D point or direction in head heights.
pub(crate) type V3 = [f64; 3];

/// Neck (midpoint of the shoulders) to the crown.
pub(crate) const NECK_TO_TOP: f64 = 1.4;
/// Crown to the centre of the head.
pub(crate) const HEAD_HALF: f64 = 0.5;
/// Neck to pelvis (midpoint of the hips).
pub(crate) const TORSO: f64 = 2.5;
/// Neck to each shoulder joint.
pub(crate) const SHOULDER_HALF: f64 = 0.95;
/// Pelvis to each hip joint.
pub(crate) const HIP_HALF: f64 = 0.5;
/// Shoulder to elbow.
pub(crate) const UPPER_ARM: f64 = 1.5;
/// Elbow to wrist.
pub(crate) const FOREARM: f64 = 1.25;
/// Wrist to finger tips.
pub(crate) const HAND: f64 = 0.7;
/// Hip to knee.
pub(crate) const THIGH: f64 = 1.95;
/// Knee to ankle.
pub(crate) const SHIN: f64 = 1.85;
/// Ankle joint above the floor when standing.
pub(crate) const ANKLE_HEIGHT: f64 = 0.3;
/// Ankle to toe.
pub(crate) const FOOT: f64 = 0.85;
/// Height of the standing figure (crown above the floor).
pub(crate) const STANDING_HEIGHT: f64 = ANKLE_HEIGHT + SHIN + THIGH + TORSO + NECK_TO_TOP;

/// Arms hang slightly away from the body at rest (radians).
const REST_ABD: f64 = 0.10;
/// Elbows are slightly bent at rest (radians).
const REST_ELBOW: f64 = 0.12;
/// Walking speed, head heights per second (about 1 m/s).
const WALK_SPEED: f64 = 4.2;
/// Stride (two steps), head heights.
const STRIDE: f64 = 6.0;

/// Index of each joint in [`crate::truth::JOINT_NAMES`] order.
pub(crate) mod joint {
    pub(crate) const HEAD_TOP: usize = 0;
    pub(crate) const NECK: usize = 1;
    pub(crate) const PELVIS: usize = 2;
    /// Shoulder, elbow, wrist of side `s` (0 = left, 1 = right).
    pub(crate) const fn arm(s: usize) -> [usize; 3] {
        [3 + 3 * s, 4 + 3 * s, 5 + 3 * s]
    }
    /// Hip, knee, ankle of side `s`.
    pub(crate) const fn leg(s: usize) -> [usize; 3] {
        [9 + 3 * s, 10 + 3 * s, 11 + 3 * s]
    }
}

/// The bones whose length must not change: (proximal, distal) joint indices.
#[cfg(test)]
pub(crate) const BONES: [(usize, usize); 14] = [
    (1, 0),
    (1, 2),
    (1, 3),
    (1, 6),
    (3, 4),
    (4, 5),
    (6, 7),
    (7, 8),
    (2, 9),
    (2, 12),
    (9, 10),
    (10, 11),
    (12, 13),
    (13, 14),
];

/// Angles of one arm or leg, radians.
///
/// `flex` swings the limb forward in the sagittal plane, `bend` flexes the
/// middle joint (elbow forwards, knee backwards), `abd` then turns the whole
/// limb outwards in the frontal plane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Limb {
    pub(crate) abd: f64,
    pub(crate) flex: f64,
    pub(crate) bend: f64,
}

/// Everything that places a figure: joint angles and where it stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose {
    /// Left, right.
    pub(crate) arms: [Limb; 2],
    /// Left, right.
    pub(crate) legs: [Limb; 2],
    /// Trunk forward lean about the hips.
    pub(crate) lean: f64,
    /// Trunk lateral bend towards the person's left.
    pub(crate) tilt: f64,
    /// Jump height above floor contact, head heights.
    pub(crate) hop: f64,
    /// Turn about the vertical; 0 faces the camera, +π/2 faces image right.
    pub(crate) yaw: f64,
    /// World position of the figure along the image x axis, head heights.
    pub(crate) x: f64,
    /// World depth offset (negative = further from the camera).
    pub(crate) z: f64,
    /// Keep the supporting foot fixed front-to-back (exercises); walking
    /// does not.
    pub(crate) plant: bool,
}

impl Pose {
    /// Standing at rest, facing the camera.
    pub(crate) fn rest() -> Self {
        let arm = Limb {
            abd: REST_ABD,
            flex: 0.0,
            bend: REST_ELBOW,
        };
        Self {
            arms: [arm; 2],
            legs: [Limb::default(); 2],
            lean: 0.0,
            tilt: 0.0,
            hop: 0.0,
            yaw: 0.0,
            x: 0.0,
            z: 0.0,
            plant: true,
        }
    }
}

/// Joint positions of one posed figure, world coordinates (head heights).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Skeleton {
    /// The 15 joints in `JOINT_NAMES` order.
    pub(crate) joints: [V3; 15],
    /// Finger tips, left and right.
    pub(crate) hands: [V3; 2],
    /// Toes, left and right.
    pub(crate) toes: [V3; 2],
    /// Centre of the head.
    pub(crate) head: V3,
    /// Unit vector up along the trunk.
    pub(crate) up: V3,
    /// Unit vector the chest faces.
    pub(crate) fwd: V3,
    /// Unit vector to the person's left.
    pub(crate) left: V3,
    /// Body yaw (radians).
    pub(crate) yaw: f64,
}

pub(crate) fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub(crate) fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn scale(a: V3, k: f64) -> V3 {
    [a[0] * k, a[1] * k, a[2] * k]
}

#[cfg(test)]
pub(crate) fn norm(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Direction at angle `t` from straight down, towards the front.
fn sag(t: f64) -> V3 {
    [0.0, -t.cos(), t.sin()]
}

fn rot_x(v: V3, a: f64) -> V3 {
    let (s, c) = a.sin_cos();
    [v[0], v[1] * c - v[2] * s, v[1] * s + v[2] * c]
}

fn rot_y(v: V3, a: f64) -> V3 {
    let (s, c) = a.sin_cos();
    [v[0] * c + v[2] * s, v[1], -v[0] * s + v[2] * c]
}

fn rot_z(v: V3, a: f64) -> V3 {
    let (s, c) = a.sin_cos();
    [v[0] * c - v[1] * s, v[0] * s + v[1] * c, v[2]]
}

impl Skeleton {
    /// Forward kinematics of `pose`; the lower ankle stands at ankle height.
    pub(crate) fn new(pose: &Pose) -> Self {
        let trunk = |v: V3| rot_z(rot_x(v, pose.lean), -pose.tilt);
        let mut j = [[0.0; 3]; 15];
        let neck = trunk([0.0, TORSO, 0.0]);
        j[joint::NECK] = neck;
        j[joint::HEAD_TOP] = add(neck, trunk([0.0, NECK_TO_TOP, 0.0]));
        let head = add(neck, trunk([0.0, NECK_TO_TOP - HEAD_HALF, 0.0]));
        let mut hands = [[0.0; 3]; 2];
        let mut toes = [[0.0; 3]; 2];
        for s in 0..2 {
            let side = if s == 0 { 1.0 } else { -1.0 };
            let a = pose.arms[s];
            let [sh, el, wr] = joint::arm(s);
            j[sh] = add(neck, trunk([side * SHOULDER_HALF, 0.0, 0.0]));
            let upper = trunk(rot_z(sag(a.flex), side * a.abd));
            let fore = trunk(rot_z(sag(a.flex + a.bend), side * a.abd));
            j[el] = add(j[sh], scale(upper, UPPER_ARM));
            j[wr] = add(j[el], scale(fore, FOREARM));
            hands[s] = add(j[wr], scale(fore, HAND));
            let l = pose.legs[s];
            let [hp, kn, an] = joint::leg(s);
            j[hp] = [side * HIP_HALF, 0.0, 0.0];
            let thigh = rot_z(sag(l.flex), side * l.abd);
            let shin = rot_z(sag(l.flex - l.bend), side * l.abd);
            // The foot stays flat while the shin leans back (squat) and
            // follows the shin when it swings forward (knee raise, gait).
            let foot = rot_z(sag(FRAC_PI_2 + (l.flex - l.bend).max(0.0)), side * l.abd);
            j[kn] = add(j[hp], scale(thigh, THIGH));
            j[an] = add(j[kn], scale(shin, SHIN));
            toes[s] = add(j[an], scale(foot, FOOT));
        }
        let (al, ar) = (j[joint::leg(0)[2]], j[joint::leg(1)[2]]);
        let anchor = if al[1] <= ar[1] { al } else { ar };
        let back = if pose.plant { -anchor[2] } else { 0.0 };
        let offset = [0.0, ANKLE_HEIGHT - anchor[1] + pose.hop, back];
        let place = |v: V3| add(rot_y(add(v, offset), pose.yaw), [pose.x, 0.0, pose.z]);
        let turn = |v: V3| rot_y(v, pose.yaw);
        Self {
            joints: j.map(place),
            hands: hands.map(place),
            toes: toes.map(place),
            head: place(head),
            up: turn(trunk([0.0, 1.0, 0.0])),
            fwd: turn(trunk([0.0, 0.0, 1.0])),
            left: turn(trunk([1.0, 0.0, 0.0])),
            yaw: pose.yaw,
        }
    }
}

/// Minimum-jerk position profile on `[0, 1]`.
pub(crate) fn min_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

/// Derivative of [`min_jerk`]; peaks at 1.875 for `u = 0.5`.
fn min_jerk_rate(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    30.0 * u * u * (1.0 - u) * (1.0 - u)
}

fn lerp(a: f64, b: f64, e: f64) -> f64 {
    a + (b - a) * e
}

/// The pose of `ex` at extent `e` (0 = rest, 1 = the top of the movement),
/// for repetition `rep` with amplitude factor `amp`. Every exercise has the
/// same rest pose, so exercises chain without jumps.
pub(crate) fn exercise_pose(ex: Exercise, rep: u32, amp: f64, e: f64) -> Pose {
    let mut p = Pose::rest();
    let deg = |d: f64| d.to_radians() * amp;
    match ex {
        Exercise::ArmRaise => {
            for a in &mut p.arms {
                a.abd = lerp(REST_ABD, deg(160.0), e);
            }
        }
        Exercise::BicepCurl => {
            for a in &mut p.arms {
                a.bend = lerp(REST_ELBOW, deg(145.0), e);
                a.flex = 0.12 * e;
            }
        }
        Exercise::Squat => {
            for l in &mut p.legs {
                l.flex = deg(75.0) * e;
                l.bend = deg(105.0) * e;
                l.abd = 0.10 * e;
            }
            p.lean = deg(35.0) * e;
            for a in &mut p.arms {
                a.flex = deg(85.0) * e;
                a.bend = lerp(REST_ELBOW, 0.05, e);
            }
        }
        Exercise::JumpingJack => {
            for a in &mut p.arms {
                a.abd = lerp(REST_ABD, deg(150.0), e);
            }
            for l in &mut p.legs {
                l.abd = deg(13.0) * e;
            }
            p.hop = 0.3 * (PI * e).sin();
        }
        Exercise::KneeRaise => {
            let l = &mut p.legs[(rep % 2) as usize];
            l.flex = deg(90.0) * e;
            l.bend = deg(95.0) * e;
            for a in &mut p.arms {
                a.abd = lerp(REST_ABD, 0.25, e);
            }
        }
        Exercise::SideBend => {
            let side = if rep.is_multiple_of(2) { 1.0 } else { -1.0 };
            p.tilt = side * deg(30.0) * e;
        }
    }
    p
}

/// A walking pose at gait phase `phi` with gait strength `g` in `[0, 1]`.
fn gait_pose(phi: f64, g: f64) -> Pose {
    let mut p = Pose::rest();
    p.plant = false;
    for s in 0..2 {
        let ph = phi + if s == 0 { 0.0 } else { PI };
        p.legs[s].flex = 0.42 * g * ph.sin();
        p.legs[s].bend = 0.9 * g * ph.cos().max(0.0).powi(2);
        p.arms[s].flex = -0.6 * p.legs[s].flex;
        p.arms[s].bend = REST_ELBOW + 0.25 * g;
    }
    p
}

/// What the patient does during one phase.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Act {
    /// Not in the scene.
    Absent,
    /// Walks from `from_x` (head heights, off frame) to the centre facing
    /// the walking direction (`yaw` ±π/2).
    Walk { from_x: f64, yaw: f64 },
    /// Turns on the spot from yaw `from` to `to`.
    Turn { from: f64, to: f64 },
    /// Holds still at `extent` of the exercise (0 = rest).
    Hold {
        ex: Exercise,
        rep: u32,
        amp: f64,
        extent: f64,
    },
    /// Moves out (rest → top) or back (top → rest).
    Move {
        ex: Exercise,
        rep: u32,
        amp: f64,
        out: bool,
    },
}

/// One phase of the script, in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Phase {
    pub(crate) start: f64,
    pub(crate) dur: f64,
    pub(crate) act: Act,
}

/// The whole clip's motion.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Script {
    pub(crate) phases: Vec<Phase>,
    /// Yaw of the figure while exercising.
    pub(crate) yaw: f64,
    /// End time of the last phase, seconds.
    pub(crate) end: f64,
}

/// Move duration range (seconds) of each exercise.
fn move_range(ex: Exercise) -> (f64, f64) {
    match ex {
        Exercise::ArmRaise => (1.0, 1.4),
        Exercise::BicepCurl => (0.8, 1.1),
        Exercise::Squat => (1.2, 1.5),
        Exercise::JumpingJack => (0.6, 0.75),
        Exercise::KneeRaise => (0.8, 1.1),
        Exercise::SideBend => (1.1, 1.5),
    }
}

/// Hold-at-the-top range (seconds).
fn top_range(ex: Exercise) -> (f64, f64) {
    match ex {
        Exercise::JumpingJack => (0.4, 0.45),
        _ => (0.4, 0.6),
    }
}

impl Script {
    /// Lays out the phases. `half_width` is half the frame width in head
    /// heights (the walk starts just outside the frame).
    pub(crate) fn new(
        exercises: &[Exercise],
        reps: u32,
        view: View,
        lead_in: f64,
        half_width: f64,
        rng: &mut SplitMix64,
    ) -> Self {
        let from_left = rng.coin();
        let walk_yaw = if from_left { FRAC_PI_2 } else { -FRAC_PI_2 };
        let yaw = match view {
            View::Front => 0.0,
            View::Side => walk_yaw,
        };
        let mut phases = Vec::new();
        let mut t = 0.0;
        let mut push = |act: Act, dur: f64| {
            phases.push(Phase { start: t, dur, act });
            t += dur;
        };
        let first = exercises.first().copied().unwrap_or(Exercise::ArmRaise);
        let rest = |ex: Exercise| Act::Hold {
            ex,
            rep: 0,
            amp: 1.0,
            extent: 0.0,
        };
        if lead_in > 0.0 {
            push(Act::Absent, lead_in);
            let dist = half_width + 2.5;
            let from_x = if from_left { -dist } else { dist };
            // Mean speed of a minimum-jerk move is 1/1.875 of its peak.
            push(
                Act::Walk {
                    from_x,
                    yaw: walk_yaw,
                },
                (1.875 * dist / WALK_SPEED).max(1.0),
            );
            if view == View::Front {
                push(
                    Act::Turn {
                        from: walk_yaw,
                        to: 0.0,
                    },
                    rng.range(0.8, 1.0),
                );
            }
        }
        push(rest(first), rng.range(0.8, 1.0));
        for &ex in exercises {
            let (m0, m1) = move_range(ex);
            let (p0, p1) = top_range(ex);
            for rep in 0..reps {
                let amp = rng.range(0.92, 1.0);
                push(
                    Act::Move {
                        ex,
                        rep,
                        amp,
                        out: true,
                    },
                    rng.range(m0, m1),
                );
                push(
                    Act::Hold {
                        ex,
                        rep,
                        amp,
                        extent: 1.0,
                    },
                    rng.range(p0, p1),
                );
                push(
                    Act::Move {
                        ex,
                        rep,
                        amp,
                        out: false,
                    },
                    rng.range(m0, m1),
                );
                let pause = if rep + 1 == reps {
                    rng.range(1.0, 1.4)
                } else {
                    rng.range(0.6, 1.0)
                };
                push(rest(ex), pause);
            }
        }
        Self {
            phases,
            yaw,
            end: t,
        }
    }

    /// The phase that contains time `t` (the last one for `t` past the end).
    pub(crate) fn phase_at(&self, t: f64) -> Option<&Phase> {
        let i = self.phases.partition_point(|p| p.start <= t);
        self.phases.get(i.saturating_sub(1))
    }

    /// The patient's pose at time `t`, `None` while absent.
    pub(crate) fn pose_at(&self, t: f64) -> Option<Pose> {
        let ph = self.phase_at(t)?;
        let u = if ph.dur > 0.0 {
            ((t - ph.start) / ph.dur).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let mut p = match ph.act {
            Act::Absent => return None,
            Act::Walk { from_x, yaw } => {
                let k = min_jerk(u);
                let travelled = from_x.abs() * k;
                let mut p = gait_pose(2.0 * PI * travelled / STRIDE, min_jerk_rate(u) / 1.875);
                p.x = from_x * (1.0 - k);
                p.yaw = yaw;
                return Some(p);
            }
            Act::Turn { from, to } => {
                let mut p = Pose::rest();
                p.yaw = from + (to - from) * min_jerk(u);
                return Some(p);
            }
            Act::Hold {
                ex,
                rep,
                amp,
                extent,
            } => exercise_pose(ex, rep, amp, extent),
            Act::Move { ex, rep, amp, out } => {
                let e = if out { min_jerk(u) } else { 1.0 - min_jerk(u) };
                exercise_pose(ex, rep, amp, e)
            }
        };
        p.yaw = self.yaw;
        Some(p)
    }
}
