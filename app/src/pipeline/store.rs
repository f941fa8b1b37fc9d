//! The per-frame store: what each recorded frame leaves behind for the
//! whole-clip stages (DESIGN.md "Per-frame state"), in buffers sized once
//! for the planned number of frames, and its [`ClipMotion`] view.
//!
//! # Layout per frame
//!
//! | what | type | bytes at 320×240 |
//! |---|---|---|
//! | capture time | `u64` | 8 |
//! | flow to the next frame, on a grid [`STORED_SPACING`] px apart | `Flow` (2 × Q10.6) per node | 40 × 30 × 4 = 4 800 |
//! | foreground box and status | `Option<BBox>`, `FrameStatus` | 12 |
//! | foreground mask at half resolution, bit-packed | `u8` | 2 400 |
//! | part candidates | [`FrameParts`] | size_of (≤ 600) |
//!
//! The flow grid is the estimator's grid averaged over blocks of nodes so
//! that nodes are [`STORED_SPACING`] working pixels apart (an 8-px grid,
//! the density DESIGN.md budgets); averaging `k × k` nodes of a grid with
//! spacing `s` gives exactly a grid of spacing `k·s` under the
//! [`FlowField`] node convention (node `i` centred at `i·S + (S − 1)/2`).
//! §2.2.2's term `g` is rebuilt from the packed mask on demand
//! ([`ClipMotion::g_plane`]): a chamfer transform and a blur, well under a
//! millisecond a frame.

use std::cell::RefCell;

use super::background::{
    g_from_half, g_from_half_within, BBox, ForegroundFrame, FrameStatus, Roi, G_EMPTY,
};
use super::clip::ClipMotion;
use super::flow::FlowField;
use super::fx::Flow;
use super::parts::{FrameParts, Pt, COORD_ONE};

/// Distance between stored flow nodes, working pixels.
pub const STORED_SPACING: usize = 8;

/// Shape of one frame's record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StoreLayout {
    /// Working width.
    pub width: usize,
    /// Working height.
    pub height: usize,
    /// Stored flow grid columns.
    pub flow_cols: usize,
    /// Stored flow grid rows.
    pub flow_rows: usize,
    /// Stored flow node spacing, working pixels.
    pub flow_spacing: usize,
    /// Estimator nodes averaged per stored node along each axis.
    pub block: usize,
    /// Bytes of one packed half-resolution mask.
    pub mask_bytes: usize,
    /// `g` blur passes at half resolution.
    pub g_half_passes: u32,
}

impl StoreLayout {
    /// The layout for a `width × height` working frame whose flow comes from
    /// a grid of `field_cols × field_rows` nodes `field_spacing` apart.
    pub fn new(
        width: usize,
        height: usize,
        field_cols: usize,
        field_rows: usize,
        field_spacing: usize,
        g_half_passes: u32,
    ) -> Self {
        let block = (STORED_SPACING / field_spacing.max(1)).max(1);
        Self {
            width,
            height,
            flow_cols: (field_cols / block).max(1),
            flow_rows: (field_rows / block).max(1),
            flow_spacing: field_spacing.max(1) * block,
            block,
            mask_bytes: ForegroundFrame::packed_len(width, height),
            g_half_passes,
        }
    }

    /// Heap bytes of a store's fixed scratch for rebuilding `g` (a
    /// half-resolution mask, distance and blur plane).
    pub fn scratch_bytes(&self) -> usize {
        5 * self.width.div_ceil(2) * self.height.div_ceil(2)
    }

    /// Flow nodes per frame.
    pub fn flow_nodes(&self) -> usize {
        self.flow_cols * self.flow_rows
    }

    /// Bytes one recorded frame takes.
    pub fn frame_bytes(&self) -> usize {
        std::mem::size_of::<u64>()
            + self.flow_nodes() * std::mem::size_of::<Flow>()
            + std::mem::size_of::<(Option<BBox>, FrameStatus)>()
            + self.mask_bytes
            + std::mem::size_of::<FrameParts>()
    }
}

/// One frame as the recorder hands it to [`FrameStore::push`].
#[derive(Debug, Clone, Copy)]
pub struct FrameInput<'a> {
    /// Capture time, µs.
    pub timestamp_us: u64,
    /// The flow from the previous frame to this one (`None` for the first).
    pub flow_from_previous: Option<&'a FlowField>,
    /// This frame's foreground.
    pub foreground: &'a ForegroundFrame,
    /// This frame's part candidates.
    pub parts: &'a FrameParts,
}

/// Scratch for rebuilding `g`.
#[derive(Debug, Clone)]
struct GScratch {
    hmask: Vec<u8>,
    hdist: Vec<u16>,
    htmp: Vec<u16>,
}

/// The per-frame records of one recording; see the module doc.
#[derive(Debug, Clone)]
pub struct FrameStore {
    layout: StoreLayout,
    max_frames: usize,
    timestamps: Vec<u64>,
    /// Frame `t`'s flow to frame `t + 1` at `t · flow_nodes()`.
    flows: Vec<Flow>,
    boxes: Vec<(Option<BBox>, FrameStatus)>,
    masks: Vec<u8>,
    parts: Vec<FrameParts>,
    scratch: RefCell<GScratch>,
}

impl FrameStore {
    /// A store for up to `max_frames` frames of `layout`; every buffer is
    /// allocated here.
    pub fn new(layout: StoreLayout, max_frames: usize) -> Self {
        let half = layout.width.div_ceil(2) * layout.height.div_ceil(2);
        Self {
            layout,
            max_frames,
            timestamps: Vec::with_capacity(max_frames),
            flows: Vec::with_capacity(max_frames * layout.flow_nodes()),
            boxes: Vec::with_capacity(max_frames),
            masks: Vec::with_capacity(max_frames * layout.mask_bytes),
            parts: Vec::with_capacity(max_frames),
            scratch: RefCell::new(GScratch {
                hmask: vec![0; half],
                hdist: vec![0; half],
                htmp: vec![0; half],
            }),
        }
    }

    /// Forgets every frame, keeping the buffers.
    pub fn clear(&mut self) {
        self.timestamps.clear();
        self.flows.clear();
        self.boxes.clear();
        self.masks.clear();
        self.parts.clear();
    }

    /// Heap bytes of the fixed scratch (not per frame).
    pub fn scratch_bytes(&self) -> usize {
        self.layout.scratch_bytes()
    }

    /// The layout.
    pub fn layout(&self) -> &StoreLayout {
        &self.layout
    }

    /// Frames stored.
    pub fn len(&self) -> usize {
        self.timestamps.len()
    }

    /// No frame stored.
    pub fn is_empty(&self) -> bool {
        self.timestamps.is_empty()
    }

    /// Whether another frame fits.
    pub fn is_full(&self) -> bool {
        self.len() >= self.max_frames
    }

    /// Appends one frame. Returns `false` (and stores nothing) when full.
    /// Never allocates: every buffer has its capacity from [`Self::new`].
    pub fn push(&mut self, f: &FrameInput<'_>) -> bool {
        if self.is_full() {
            return false;
        }
        if !self.timestamps.is_empty() {
            match f.flow_from_previous {
                Some(field) => self.push_flow(field),
                None => {
                    let n = self.flows.len() + self.layout.flow_nodes();
                    self.flows.resize(n, Flow::ZERO);
                }
            }
        }
        self.timestamps.push(f.timestamp_us);
        self.boxes.push((f.foreground.bbox, f.foreground.status));
        let start = self.masks.len();
        self.masks.resize(start + self.layout.mask_bytes, 0);
        f.foreground.pack_half(&mut self.masks[start..]);
        self.parts.push(*f.parts);
        true
    }

    /// Averages `field` onto the stored grid and appends it as the flow of
    /// the previous frame.
    fn push_flow(&mut self, field: &FlowField) {
        let l = self.layout;
        let k = l.block;
        let n = i32::try_from(k * k).unwrap_or(1);
        for j in 0..l.flow_rows {
            for i in 0..l.flow_cols {
                let (mut su, mut sv) = (0i32, 0i32);
                for dj in 0..k {
                    for di in 0..k {
                        let fi = (i * k + di).min(field.cols().saturating_sub(1));
                        let fj = (j * k + dj).min(field.rows().saturating_sub(1));
                        let (u, v) = field.at(fi, fj).to_bits();
                        su += i32::from(u);
                        sv += i32::from(v);
                    }
                }
                let avg = |s: i32| {
                    let r = if s >= 0 {
                        (s + n / 2) / n
                    } else {
                        (s - n / 2) / n
                    };
                    i16::try_from(r).unwrap_or(if r > 0 { i16::MAX } else { i16::MIN })
                };
                self.flows.push(Flow::from_bits(avg(su), avg(sv)));
            }
        }
    }

    /// Capture times, one per frame.
    pub fn timestamps(&self) -> &[u64] {
        &self.timestamps
    }

    /// Part candidates, one per frame.
    pub fn parts(&self) -> &[FrameParts] {
        &self.parts
    }

    /// Foreground box and status of frame `t`.
    pub fn foreground_box(&self, t: usize) -> Option<(Option<BBox>, FrameStatus)> {
        self.boxes.get(t).copied()
    }

    /// The packed half-resolution mask of frame `t`.
    pub fn packed_mask(&self, t: usize) -> Option<&[u8]> {
        let b = self.layout.mask_bytes;
        self.masks.get(t * b..(t + 1) * b)
    }

    /// The stored flow grid of frame `t` (to `t + 1`), if any.
    pub fn flow_grid(&self, t: usize) -> Option<&[Flow]> {
        let n = self.layout.flow_nodes();
        self.flows.get(t * n..(t + 1) * n)
    }

    /// Grid coordinate of a Q4 position along one axis, Q16, clamped to the
    /// outer nodes: `(i0, i1, weight of i1 in Q16)`.
    fn axis(&self, p: i32, nodes: usize) -> (usize, usize, i64) {
        let s = i64::try_from(self.layout.flow_spacing).unwrap_or(1);
        let one = i64::from(COORD_ONE);
        // Node i sits at i·s + (s − 1)/2 px, i.e. at 16·i·s + 8·(s − 1) in Q4.
        let num = (i64::from(p) - 8 * (s - 1)) << 16;
        let g = num.div_euclid(one * s);
        let last = i64::try_from(nodes.saturating_sub(1)).unwrap_or(0);
        let g = g.clamp(0, last << 16);
        let i0 = usize::try_from(g >> 16).unwrap_or(0);
        (i0, (i0 + 1).min(nodes.saturating_sub(1)), g & 0xFFFF)
    }
}

impl ClipMotion for FrameStore {
    fn frames(&self) -> usize {
        self.len()
    }

    fn size(&self) -> (usize, usize) {
        (self.layout.width, self.layout.height)
    }

    fn flow(&self, t: usize, p: Pt) -> Pt {
        let Some(grid) = self.flow_grid(t) else {
            return Pt::default();
        };
        let l = &self.layout;
        let (i0, i1, wx) = self.axis(p.x, l.flow_cols);
        let (j0, j1, wy) = self.axis(p.y, l.flow_rows);
        let at = |i: usize, j: usize| grid[j * l.flow_cols + i].to_bits();
        let (a, b, c, d) = (at(i0, j0), at(i1, j0), at(i0, j1), at(i1, j1));
        let one = 1i64 << 16;
        let blend = |f: fn((i16, i16)) -> i16| {
            let top = i64::from(f(a)) * (one - wx) + i64::from(f(b)) * wx;
            let bot = i64::from(f(c)) * (one - wx) + i64::from(f(d)) * wx;
            let v = top * (one - wy) + bot * wy; // Q6 · Q32
                                                 // Q6 → Q4 is a further 2 bits: shift by 34 with rounding.
            let r = (v + (1i64 << 33)) >> 34;
            i32::try_from(r).unwrap_or(0)
        };
        Pt::new(blend(|q| q.0), blend(|q| q.1))
    }

    fn g_plane(&self, t: usize, out: &mut [u16]) {
        let (w, h) = (self.layout.width, self.layout.height);
        let n = (w * h).min(out.len());
        let Some(packed) = self.packed_mask(t) else {
            out[..n].fill(G_EMPTY);
            return;
        };
        if packed.iter().all(|&b| b == 0) || out.len() < w * h {
            out[..n].fill(G_EMPTY);
            return;
        }
        let mut s = self.scratch.borrow_mut();
        let GScratch { hmask, hdist, htmp } = &mut *s;
        for (i, m) in hmask.iter_mut().enumerate() {
            *m = (packed[i / 8] >> (i % 8)) & 1;
        }
        g_from_half(hmask, w, h, self.layout.g_half_passes, hdist, htmp, out);
    }

    fn g_plane_within(&self, t: usize, roi: Roi, out: &mut [u16]) {
        let (w, h) = (self.layout.width, self.layout.height);
        let n = (w * h).min(out.len());
        let Some(packed) = self.packed_mask(t) else {
            out[..n].fill(G_EMPTY);
            return;
        };
        if out.len() < w * h {
            out[..n].fill(G_EMPTY);
            return;
        }
        let mut s = self.scratch.borrow_mut();
        let GScratch { hmask, hdist, htmp } = &mut *s;
        for (i, m) in hmask.iter_mut().enumerate() {
            *m = (packed[i / 8] >> (i % 8)) & 1;
        }
        let passes = self.layout.g_half_passes;
        g_from_half_within(hmask, w, h, passes, roi, hdist, htmp, out);
    }

    fn is_foreground(&self, t: usize, x: usize, y: usize) -> bool {
        let (w, h) = (self.layout.width, self.layout.height);
        if x >= w || y >= h {
            return false;
        }
        let Some(packed) = self.packed_mask(t) else {
            return false;
        };
        let bit = (y / 2) * w.div_ceil(2) + x / 2;
        (packed[bit / 8] >> (bit % 8)) & 1 != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout() -> StoreLayout {
        StoreLayout::new(32, 24, 8, 6, 4, 1)
    }

    fn field(u: i16, v: i16) -> FlowField {
        let mut f = FlowField::new(8, 6, 4);
        for x in f.vectors_mut() {
            *x = Flow::from_bits(u, v);
        }
        f
    }

    #[test]
    fn a_frame_at_320_by_240_takes_7724_bytes() {
        let l = StoreLayout::new(320, 240, 80, 60, 4, 1);
        assert_eq!(l.frame_bytes(), 8 + 4800 + 12 + 2400 + 504);
    }

    #[test]
    fn stores_flow_on_an_eight_pixel_grid() {
        let l = layout();
        assert_eq!((l.flow_cols, l.flow_rows, l.flow_spacing), (4, 3, 8));
        let mut s = FrameStore::new(l, 3);
        let fg = ForegroundFrame::new(32, 24);
        let parts = FrameParts::default();
        let f1 = field(64, -32); // (1, −0.5) px
        for (t, flow) in [None, Some(&f1), Some(&f1)].into_iter().enumerate() {
            assert!(s.push(&FrameInput {
                timestamp_us: t as u64,
                flow_from_previous: flow,
                foreground: &fg,
                parts: &parts,
            }));
        }
        assert!(s.is_full());
        assert!(!s.push(&FrameInput {
            timestamp_us: 9,
            flow_from_previous: Some(&f1),
            foreground: &fg,
            parts: &parts,
        }));
        assert_eq!(s.flow(0, Pt::px(10, 10)), Pt::new(16, -8));
        assert_eq!(s.flow(1, Pt::px(31, 0)), Pt::new(16, -8));
        assert_eq!(s.flow(2, Pt::px(10, 10)), Pt::default(), "last frame");
    }

    #[test]
    fn flow_is_bilinear_between_nodes() {
        let l = layout();
        let mut s = FrameStore::new(l, 2);
        let mut f = FlowField::new(8, 6, 4);
        for j in 0..6 {
            for i in 0..8 {
                // u = 1 px per fine column pair: stored node i has u = 2i + 0.5 px.
                f.vectors_mut()[j * 8 + i] = Flow::from_bits(i16::try_from(64 * i).unwrap(), 0);
            }
        }
        let fg = ForegroundFrame::new(32, 24);
        let parts = FrameParts::default();
        for flow in [None, Some(&f)] {
            s.push(&FrameInput {
                timestamp_us: 0,
                flow_from_previous: flow,
                foreground: &fg,
                parts: &parts,
            });
        }
        // Node 0 at x = 3.5 px (u = 0.5), node 1 at 11.5 (u = 2.5).
        assert_eq!(s.flow(0, Pt::new(56, 100)).x, 8);
        assert_eq!(s.flow(0, Pt::new(184, 100)).x, 40);
        assert_eq!(s.flow(0, Pt::new(120, 100)).x, 24, "half way");
    }

    #[test]
    fn mask_and_g_round_trip() {
        let l = layout();
        let mut s = FrameStore::new(l, 2);
        let mut fg = ForegroundFrame::new(32, 24);
        for y in 8..16 {
            for x in 10..20 {
                fg.mask[y * 32 + x] = 1;
            }
        }
        let parts = FrameParts::default();
        s.push(&FrameInput {
            timestamp_us: 0,
            flow_from_previous: None,
            foreground: &fg,
            parts: &parts,
        });
        s.push(&FrameInput {
            timestamp_us: 1,
            flow_from_previous: None,
            foreground: &ForegroundFrame::new(32, 24),
            parts: &parts,
        });
        assert!(s.is_foreground(0, 12, 10));
        assert!(!s.is_foreground(0, 2, 2));
        assert!(!s.is_foreground(1, 12, 10));
        let mut g = vec![0u16; 32 * 24];
        s.g_plane(0, &mut g);
        assert_eq!(g[12 * 32 + 14], 0, "inside");
        assert!(g[2 * 32 + 2] > g[8 * 32 + 8], "grows away from the person");
        s.g_plane(1, &mut g);
        assert!(g.iter().all(|&v| v == G_EMPTY));
    }
}
