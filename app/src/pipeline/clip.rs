//! What the whole-clip stages after stop (association §2.2.1,
//! trajectories §2.2.2, depiction §2.3) read of a recorded clip: the
//! per-frame motion field and foreground, behind one small trait so that
//! the recorder's compact per-frame store and a test's synthetic field look
//! the same.

use super::parts::Pt;

/// Per-frame motion and foreground of a recorded clip, in working pixels.
pub trait ClipMotion {
    /// Number of frames.
    fn frames(&self) -> usize;

    /// Working `(width, height)`.
    fn size(&self) -> (usize, usize);

    /// Where the point at `p` in frame `t` moves to in frame `t + 1`, as a
    /// displacement in Q4 pixels (bilinear in the stored grid). Zero for the
    /// last frame and outside the clip.
    fn flow(&self, t: usize, p: Pt) -> Pt;

    /// Whether [`Self::flow`] measures the image motion. A clip known only
    /// by its masks (its flow all zero) says no, and the depiction then
    /// does not ask the flow to confirm an arrow.
    fn has_flow(&self) -> bool {
        true
    }

    /// Writes §2.2.2's `g` of frame `t` into `out` (`width × height`,
    /// row-major): the Gaussian-filtered chamfer 3-4 distance to the nearest
    /// foreground pixel (3 per pixel step, 0 inside), as
    /// [`super::background::ForegroundFrame::g`]; `G_EMPTY` everywhere when
    /// frame `t` has no foreground. `out` is the caller's buffer.
    fn g_plane(&self, t: usize, out: &mut [u16]);

    /// [`Self::g_plane`] where only the pixels inside `roi` are read
    /// afterwards: those must equal `g_plane`'s, the rest of `out` is
    /// unspecified. Stores that rebuild `g` from a mask override it to do
    /// only the work `roi` needs; the default writes the whole plane.
    fn g_plane_within(&self, t: usize, roi: super::background::Roi, out: &mut [u16]) {
        let _ = roi;
        self.g_plane(t, out);
    }

    /// Whether working pixel `(x, y)` of frame `t` is on the person.
    fn is_foreground(&self, t: usize, x: usize, y: usize) -> bool;
}

/// Frames `start..start + len` of a clip, seen as a clip of their own
/// (frame 0 of the window is frame `start` of the clip): what the
/// per-sub-action stages read.
#[derive(Debug, Clone, Copy)]
pub struct ClipWindow<'a, M: ClipMotion + ?Sized> {
    clip: &'a M,
    start: usize,
    len: usize,
}

impl<'a, M: ClipMotion + ?Sized> ClipWindow<'a, M> {
    /// The window `start..start + len` of `clip`, clamped to the clip.
    pub fn new(clip: &'a M, start: usize, len: usize) -> Self {
        let start = start.min(clip.frames());
        let len = len.min(clip.frames() - start);
        Self { clip, start, len }
    }
}

impl<M: ClipMotion + ?Sized> ClipMotion for ClipWindow<'_, M> {
    fn frames(&self) -> usize {
        self.len
    }

    fn size(&self) -> (usize, usize) {
        self.clip.size()
    }

    fn flow(&self, t: usize, p: Pt) -> Pt {
        // The window's last frame has no successor inside it.
        if t + 1 >= self.len {
            return Pt::new(0, 0);
        }
        self.clip.flow(self.start + t, p)
    }

    fn has_flow(&self) -> bool {
        self.clip.has_flow()
    }

    fn g_plane(&self, t: usize, out: &mut [u16]) {
        if t < self.len {
            self.clip.g_plane(self.start + t, out);
        } else {
            out.fill(super::background::G_EMPTY);
        }
    }

    fn g_plane_within(&self, t: usize, roi: super::background::Roi, out: &mut [u16]) {
        if t < self.len {
            self.clip.g_plane_within(self.start + t, roi, out);
        } else {
            out.fill(super::background::G_EMPTY);
        }
    }

    fn is_foreground(&self, t: usize, x: usize, y: usize) -> bool {
        t < self.len && self.clip.is_foreground(self.start + t, x, y)
    }
}
