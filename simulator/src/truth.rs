//! `truth.json`: joints and sub-action boundaries of a clip (format fixed in
//! DESIGN.md), written by the synthetic generator and read by `eval`.
//! Unknown fields (the real clips carry extra notes) are ignored on reading.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// The 15 joint names, in DESIGN.md order.
pub const JOINT_NAMES: [&str; 15] = [
    "head_top",
    "neck",
    "pelvis",
    "shoulder_l",
    "elbow_l",
    "wrist_l",
    "shoulder_r",
    "elbow_r",
    "wrist_r",
    "hip_l",
    "knee_l",
    "ankle_l",
    "hip_r",
    "knee_r",
    "ankle_r",
];

/// A joint position in pixels, or `None` where the joint is not available.
pub type JointTrack = Vec<Option<[f64; 2]>>;

/// Ground truth of one clip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Always 1.
    pub kinogram_truth: u32,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Frames per second.
    pub fps: f64,
    /// Number of frames.
    pub frames: usize,
    /// First frame of each new sub-action, ascending.
    pub boundaries: Vec<usize>,
    /// Per joint name, one entry per frame.
    pub joints: BTreeMap<String, JointTrack>,
}

impl Truth {
    /// Reads and checks a truth file: version, one entry per frame for every
    /// joint present, ascending boundaries inside the clip.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let name = path.display();
        let text = std::fs::read_to_string(path).map_err(|e| SimError::io(&name, &e))?;
        let t: Truth = serde_json::from_str(&text)
            .map_err(|e| SimError::format(&name, format!("not a truth.json: {e}")))?;
        if t.kinogram_truth != 1 {
            return Err(SimError::format(&name, "kinogram_truth must be 1"));
        }
        for (joint, track) in &t.joints {
            if track.len() != t.frames {
                return Err(SimError::format(
                    &name,
                    format!(
                        "joint {joint} has {} entries for {} frames",
                        track.len(),
                        t.frames
                    ),
                ));
            }
        }
        if t.boundaries.windows(2).any(|w| w[0] >= w[1])
            || t.boundaries.iter().any(|&b| b == 0 || b >= t.frames)
        {
            return Err(SimError::format(
                &name,
                "boundaries must ascend strictly inside (0, frames)",
            ));
        }
        Ok(t)
    }

    /// The track of `joint`, if the truth has it.
    pub fn joint(&self, joint: &str) -> Option<&JointTrack> {
        self.joints.get(joint)
    }
}
