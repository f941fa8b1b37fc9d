//! Colour thumbnails kept while recording, for the ghost poses of §2.3
//! ("semi-transparent ending frame and intermediate frame") and the
//! overview's thumbnail strip.
//!
//! The raw clip is not kept (DESIGN.md), so the depiction cannot go back
//! to the frame it wants; it takes the nearest thumbnail this ring kept.
//! The ring keeps two kinds of frame in one buffer sized once:
//!
//! - **scheduled** slots, one frame every `period` frames (0.5 s by
//!   default), in frame order. When they are all used, every other one is
//!   dropped (the kept ones are compacted into the first half) and the
//!   period doubles, so any recording length fits and the kept frames stay
//!   evenly spread over the clip;
//! - **recent** slots, a small ring holding the latest frames, so the last
//!   frame of the clip (the ending pose of the last sub-action) is always
//!   there exactly.
//!
//! # Layout and bytes
//!
//! Each slot is `tw × th` RGB pixels (3 bytes each), a box-filtered
//! reduction of the working frame by an integer factor `k`; a grey source is
//! stored with the luma in all three channels. [`ThumbRing::new`] picks the
//! smallest `k` (largest thumbnail) for which the scheduled slots a full
//! recording needs (`max_frames / period + 1`) plus the recent slots fit the
//! byte budget; thumbnails are never smaller than [`MIN_THUMB_WIDTH`], and
//! if the budget cannot hold that many such slots, the ring takes as many as
//! fit and the halving above spreads them out. The heap holds
//! `slots × tw × th × 3` pixel bytes plus 8 bytes per slot for its frame
//! index ([`ThumbRing::heap_bytes`]). Example (sim board, working 320×240,
//! 25 fps, 60 s, 500 ms period, 4 recent, 4 MiB budget): 121 + 4 slots of
//! 106×80 (`k = 3`), 3.18 MB.
//!
//! [`ThumbRing::push`] does not allocate.

use super::image::WorkingFrame;

/// Thumbnails are never narrower than this (pixels), however small the
/// budget.
pub const MIN_THUMB_WIDTH: usize = 32;

/// How the ring is sized and scheduled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ThumbParams {
    /// Heap bytes the ring may use.
    pub budget_bytes: usize,
    /// Time between two scheduled thumbnails, in milliseconds.
    pub period_ms: u32,
    /// Latest frames always kept.
    pub recent: usize,
    /// Longest recording, in frames.
    pub max_frames: usize,
    /// Frame rate in frames per 1000 s ([`kinogram_hal::Fps::millis`]).
    pub fps_milli: u64,
}

impl Default for ThumbParams {
    fn default() -> Self {
        Self {
            budget_bytes: 4 << 20,
            period_ms: 500,
            recent: 4,
            max_frames: 1500,
            fps_milli: 25_000,
        }
    }
}

/// A kept thumbnail, borrowed from the ring.
#[derive(Debug, Clone, Copy)]
pub struct Thumb<'a> {
    /// Slot in the ring (stable until the next [`ThumbRing::push`]).
    pub slot: usize,
    /// The clip frame it shows.
    pub frame: usize,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Interleaved RGB, `width × height × 3` bytes, row-major.
    pub rgb: &'a [u8],
}

/// Marks an unused slot.
const EMPTY: usize = usize::MAX;

/// The ring of thumbnails.
#[derive(Debug, Clone)]
pub struct ThumbRing {
    working: (usize, usize),
    factor: usize,
    tw: usize,
    th: usize,
    sched_slots: usize,
    recent_slots: usize,
    /// Frames between scheduled thumbnails (doubles on each halving).
    period: usize,
    /// Scheduled slots in use.
    sched_used: usize,
    /// Next recent slot to overwrite.
    recent_next: usize,
    frame_of: Vec<usize>,
    data: Vec<u8>,
}

impl ThumbRing {
    /// A ring for working frames of `working` size, planned from `params`.
    pub fn new(working: (usize, usize), params: &ThumbParams) -> Self {
        let (w, h) = (working.0.max(1), working.1.max(1));
        let period_by_time =
            u64::from(params.period_ms).saturating_mul(params.fps_milli) / 1_000_000;
        let period = usize::try_from(period_by_time).unwrap_or(1).max(1);
        let recent = params.recent.max(1);
        let wanted = params.max_frames / period + 1 + recent;
        let slot_bytes = |k: usize| (w / k).max(1) * (h / k).max(1) * 3;
        let mut factor = 1;
        while slot_bytes(factor).saturating_mul(wanted) > params.budget_bytes
            && w / (factor + 1) >= MIN_THUMB_WIDTH
        {
            factor += 1;
        }
        let bytes = slot_bytes(factor);
        let fit = params.budget_bytes / (bytes + std::mem::size_of::<usize>());
        let slots = wanted.min(fit).max(recent + 2);
        let recent_slots = recent.min(slots / 2);
        let sched_slots = slots - recent_slots;
        Self {
            working: (w, h),
            factor,
            tw: (w / factor).max(1),
            th: (h / factor).max(1),
            sched_slots,
            recent_slots,
            period,
            sched_used: 0,
            recent_next: 0,
            frame_of: vec![EMPTY; slots],
            data: vec![0; slots * bytes],
        }
    }

    /// Thumbnail `(width, height)`.
    pub fn thumb_size(&self) -> (usize, usize) {
        (self.tw, self.th)
    }

    /// The reduction factor from working pixels to thumbnail pixels.
    pub fn factor(&self) -> usize {
        self.factor
    }

    /// Working `(width, height)` the ring was planned for.
    pub fn working_size(&self) -> (usize, usize) {
        self.working
    }

    /// Number of slots.
    pub fn slots(&self) -> usize {
        self.frame_of.len()
    }

    /// Frames between two scheduled thumbnails now.
    pub fn period(&self) -> usize {
        self.period
    }

    /// Heap bytes held (pixels and frame indices).
    pub fn heap_bytes(&self) -> usize {
        self.data.len() + self.frame_of.len() * std::mem::size_of::<usize>()
    }

    /// Offers frame `index` (0-based, ascending over the clip). Keeps it in
    /// the recent ring, and in a scheduled slot when it falls on the
    /// schedule. Never allocates. A frame of another size than planned is
    /// ignored.
    pub fn push(&mut self, index: usize, frame: &WorkingFrame) {
        if (frame.luma.width(), frame.luma.height()) != self.working {
            return;
        }
        if index.is_multiple_of(self.period) {
            if self.sched_used == self.sched_slots {
                self.halve();
            }
            // After halving, the period doubled: the frame may now be off
            // the schedule.
            if index.is_multiple_of(self.period) && self.sched_used < self.sched_slots {
                let slot = self.sched_used;
                self.sched_used += 1;
                self.store(slot, index, frame);
            }
        }
        if self.recent_slots > 0 {
            let slot = self.sched_slots + self.recent_next;
            self.recent_next = (self.recent_next + 1) % self.recent_slots;
            self.store(slot, index, frame);
        }
    }

    /// Removes every thumbnail (a new recording).
    pub fn clear(&mut self) {
        self.frame_of.fill(EMPTY);
        self.sched_used = 0;
        self.recent_next = 0;
    }

    /// The thumbnail in `slot`, if it holds one.
    pub fn get(&self, slot: usize) -> Option<Thumb<'_>> {
        let frame = *self.frame_of.get(slot)?;
        if frame == EMPTY {
            return None;
        }
        let bytes = self.tw * self.th * 3;
        Some(Thumb {
            slot,
            frame,
            width: self.tw,
            height: self.th,
            rgb: &self.data[slot * bytes..(slot + 1) * bytes],
        })
    }

    /// The kept thumbnail whose frame is nearest to `frame` (the earlier one
    /// on a tie), or `None` when nothing is kept.
    pub fn nearest(&self, frame: usize) -> Option<Thumb<'_>> {
        let mut best: Option<(usize, usize, usize)> = None;
        for (slot, &f) in self.frame_of.iter().enumerate() {
            if f == EMPTY {
                continue;
            }
            let d = f.abs_diff(frame);
            let better = match best {
                None => true,
                Some((bd, bf, _)) => d < bd || (d == bd && f < bf),
            };
            if better {
                best = Some((d, f, slot));
            }
        }
        best.and_then(|(_, _, slot)| self.get(slot))
    }

    /// Keeps every other scheduled thumbnail, compacted to the front, and
    /// doubles the period. The kept frames are the multiples of the new
    /// period (slot 0, 2, 4, ... hold multiples of the old period in order).
    fn halve(&mut self) {
        let bytes = self.tw * self.th * 3;
        let mut kept = 0;
        let new_period = self.period.saturating_mul(2);
        for slot in 0..self.sched_used {
            let f = self.frame_of[slot];
            if f != EMPTY && f.is_multiple_of(new_period) {
                if slot != kept {
                    self.data
                        .copy_within(slot * bytes..(slot + 1) * bytes, kept * bytes);
                    self.frame_of[kept] = f;
                }
                kept += 1;
            }
        }
        for f in &mut self.frame_of[kept..self.sched_slots] {
            *f = EMPTY;
        }
        self.sched_used = kept;
        self.period = new_period;
    }

    /// Box-reduces `frame` into `slot`.
    fn store(&mut self, slot: usize, index: usize, frame: &WorkingFrame) {
        let (tw, th, k) = (self.tw, self.th, self.factor);
        let bytes = tw * th * 3;
        let out = &mut self.data[slot * bytes..(slot + 1) * bytes];
        let w = self.working.0;
        let area = u32::try_from(k * k).unwrap_or(u32::MAX).max(1);
        let (src, ch) = match frame.rgb.as_ref() {
            Some(rgb) => (rgb.data(), 3),
            None => (frame.luma.data(), 1),
        };
        for ty in 0..th {
            for tx in 0..tw {
                for c in 0..3 {
                    let cc = if ch == 3 { c } else { 0 };
                    let mut sum = 0u32;
                    for dy in 0..k {
                        let row = (ty * k + dy) * w;
                        for dx in 0..k {
                            sum += u32::from(src[(row + tx * k + dx) * ch + cc]);
                        }
                    }
                    out[(ty * tw + tx) * 3 + c] =
                        u8::try_from((sum + area / 2) / area).unwrap_or(u8::MAX);
                }
            }
        }
        self.frame_of[slot] = index;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::image::Plane;

    fn frame(w: usize, h: usize, v: u8) -> WorkingFrame {
        let mut luma = Plane::new(w, h, 1);
        luma.data_mut().fill(v);
        let mut rgb = Plane::new(w, h, 3);
        for (i, p) in rgb.data_mut().chunks_mut(3).enumerate() {
            p.copy_from_slice(&[v, u8::try_from(i % 256).unwrap(), 7]);
        }
        WorkingFrame {
            luma,
            rgb: Some(rgb),
        }
    }

    fn params(budget: usize, max_frames: usize) -> ThumbParams {
        ThumbParams {
            budget_bytes: budget,
            period_ms: 500,
            recent: 2,
            max_frames,
            fps_milli: 10_000,
        }
    }

    #[test]
    fn sized_from_the_budget() {
        // 10 fps, 500 ms: period 5; 100 frames need 21 + 2 slots.
        let r = ThumbRing::new((320, 240), &params(23 * 80 * 60 * 3 + 23 * 8, 100));
        assert_eq!(r.factor(), 4);
        assert_eq!(r.slots(), 23);
        assert!(r.heap_bytes() <= 23 * 80 * 60 * 3 + 23 * 8);
        let big = ThumbRing::new((320, 240), &params(64 << 20, 100));
        assert_eq!(big.factor(), 1);
    }

    #[test]
    fn keeps_the_schedule_and_the_latest() {
        let mut r = ThumbRing::new((64, 48), &params(1 << 20, 100));
        for i in 0..23 {
            r.push(i, &frame(64, 48, u8::try_from(i).unwrap()));
        }
        assert_eq!(r.nearest(0).unwrap().frame, 0);
        assert_eq!(r.nearest(6).unwrap().frame, 5);
        assert_eq!(r.nearest(8).unwrap().frame, 10);
        assert_eq!(r.nearest(22).unwrap().frame, 22);
        assert_eq!(r.nearest(21).unwrap().frame, 21);
        let t = r.nearest(10).unwrap();
        assert_eq!(t.rgb[0], 10);
    }

    #[test]
    fn halves_when_full_and_stays_spread() {
        // Budget for 6 slots at the minimum size: 4 scheduled + 2 recent.
        let bytes = 32 * 24 * 3 + 8;
        let mut r = ThumbRing::new((64, 48), &params(6 * bytes, 1000));
        assert_eq!(r.slots(), 6);
        for i in 0..100 {
            r.push(i, &frame(64, 48, 1));
        }
        let kept: Vec<usize> = (0..4).filter_map(|s| r.get(s).map(|t| t.frame)).collect();
        assert_eq!(r.period(), 40);
        assert_eq!(kept, [0, 40, 80]);
        assert_eq!(r.nearest(99).unwrap().frame, 99);
    }

    #[test]
    fn grey_frames_fill_three_channels_and_wrong_sizes_are_ignored() {
        let mut r = ThumbRing::new((8, 8), &params(1 << 16, 10));
        let mut f = frame(8, 8, 9);
        f.rgb = None;
        r.push(0, &f);
        assert_eq!(&r.nearest(0).unwrap().rgb[..3], &[9, 9, 9]);
        r.push(1, &frame(4, 4, 1));
        assert_eq!(r.nearest(1).unwrap().frame, 0);
        r.clear();
        assert!(r.nearest(0).is_none());
    }
}
