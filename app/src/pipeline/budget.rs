//! Turns the board's memory budget into every capacity, once, at start-up
//! (as smoltcp fixes its buffer sizes before the first packet).
//!
//! A recording keeps a fixed part (working frames, kernels' scratch) and a
//! per-frame record; the number of frames that fit is
//! `min(max_recording_s * fps, (budget - reserve - fixed) / per_frame)`.
//! `reserve` is held back for the whole-clip stages and the renderer.

/// Why no recording can be planned in the budget.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BudgetError {
    /// The fixed buffers alone do not fit.
    #[error("the fixed buffers need {needed} bytes but the budget leaves {available}")]
    TooSmall {
        /// Bytes the fixed part needs.
        needed: u64,
        /// Bytes left after the reserve.
        available: u64,
    },
}

/// Fraction of the budget, in percent, held back for the whole-clip stages
/// (association, point trajectories, physio: a few hundred bytes a frame)
/// and rendering (an 800×600 RGBA card and its PNG, a few MiB). Measured:
/// a recording that filled the 32 MiB sim.toml budget (landmark network
/// on its own thread, 1,769 frames at 30 fps, 320×240) peaked at
/// 29,711,799 B, 2.9 MB above the recording's own state — 8.6 % of the
/// budget; 15 % keeps 2.1 MB of margin above that (`kinogram-sim run` on a
/// 60 s clip, `memory.peak_heap_bytes`; README).
pub const RESERVE_PERCENT: u64 = 15;

/// What a recording may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capacity {
    /// Most frames one recording keeps.
    pub max_frames: usize,
    /// Bytes of the fixed part.
    pub fixed_bytes: u64,
    /// Bytes kept per frame.
    pub per_frame_bytes: u64,
    /// The budget this was planned for.
    pub budget_bytes: u64,
}

/// Plans a recording. `max_frames_by_time` is `max_recording_s * fps`.
pub fn plan(
    budget_bytes: u64,
    fixed_bytes: u64,
    per_frame_bytes: u64,
    max_frames_by_time: u64,
) -> Result<Capacity, BudgetError> {
    let available = budget_bytes - budget_bytes / 100 * RESERVE_PERCENT;
    if fixed_bytes >= available {
        return Err(BudgetError::TooSmall {
            needed: fixed_bytes,
            available,
        });
    }
    let by_memory = (available - fixed_bytes) / per_frame_bytes.max(1);
    let frames = by_memory.min(max_frames_by_time);
    Ok(Capacity {
        max_frames: usize::try_from(frames).unwrap_or(usize::MAX),
        fixed_bytes,
        per_frame_bytes,
        budget_bytes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_or_memory_limits_the_frames() {
        let c = plan(32 << 20, 1 << 20, 10 << 10, 1500).unwrap();
        assert_eq!(c.max_frames, 1500);
        let c = plan(32 << 20, 1 << 20, 100 << 10, 1500).unwrap();
        let available = (32u64 << 20) - (32u64 << 20) / 100 * RESERVE_PERCENT;
        let by_memory = (available - (1 << 20)) / (100 << 10);
        assert_eq!(c.max_frames as u64, by_memory);
        assert!(matches!(
            plan(4 << 20, 7 << 19, 1, 10),
            Err(BudgetError::TooSmall { .. })
        ));
    }
}
