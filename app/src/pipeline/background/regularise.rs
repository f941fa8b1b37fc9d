//! Spatial regularisation of a binary mask (values 0 / 1): square
//! morphology, connected components and hole filling, all on caller-owned
//! scratch buffers.

/// Square dilation or erosion of radius `r` (a `(2r+1) × (2r+1)` window) of
/// a 0 / 1 mask, in place, with `tmp` (`w * h`) and `cols` (`w`) as scratch.
/// Outside the image counts as 0 for dilation and as 1 for erosion, so the
/// frame border neither grows nor eats the mask. Separable, with running
/// counts: O(1) per pixel whatever the radius.
pub fn morph(
    mask: &mut [u8],
    tmp: &mut [u8],
    cols: &mut [u16],
    w: usize,
    h: usize,
    r: usize,
    dilate: bool,
) {
    if r == 0 || w == 0 || h == 0 {
        return;
    }
    // The value that spreads: 1 for dilation, 0 for erosion.
    let grow = u8::from(dilate);
    let other = 1 - grow;
    for y in 0..h {
        let row = &mask[y * w..(y + 1) * w];
        let out = &mut tmp[y * w..(y + 1) * w];
        let mut c: u32 = row[..=r.min(w - 1)]
            .iter()
            .map(|&v| u32::from(v == grow))
            .sum();
        for x in 0..w {
            out[x] = if c > 0 { grow } else { other };
            if x + r + 1 < w {
                c += u32::from(row[x + r + 1] == grow);
            }
            if x >= r {
                c -= u32::from(row[x - r] == grow);
            }
        }
    }
    let cols = &mut cols[..w];
    cols.fill(0);
    for y in 0..=r.min(h - 1) {
        for (c, &v) in cols.iter_mut().zip(&tmp[y * w..(y + 1) * w]) {
            *c += u16::from(v == grow);
        }
    }
    for y in 0..h {
        for (m, &c) in mask[y * w..(y + 1) * w].iter_mut().zip(cols.iter()) {
            *m = if c > 0 { grow } else { other };
        }
        if y + r + 1 < h {
            let add = &tmp[(y + r + 1) * w..(y + r + 2) * w];
            for (c, &v) in cols.iter_mut().zip(add) {
                *c += u16::from(v == grow);
            }
        }
        if y >= r {
            let sub = &tmp[(y - r) * w..(y - r + 1) * w];
            for (c, &v) in cols.iter_mut().zip(sub) {
                *c -= u16::from(v == grow);
            }
        }
    }
}

/// One connected component found by [`Labeller`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Component {
    /// Pixels in the component.
    pub area: u32,
    /// Whether it touches the frame border.
    pub touches_border: bool,
    /// Whether any of its pixels has bit 0 set in the `flag` plane passed
    /// to [`Labeller::label`].
    pub flagged: bool,
    /// Its pixels with bit 1 set in the `flag` plane (the foreground's
    /// frame differences: moving pixels).
    pub moving: u32,
    /// Bounding box `(x0, y0, x1, y1)`, end exclusive.
    pub bbox: (u16, u16, u16, u16),
}

/// 4-connected component labelling by flood fill with an explicit stack;
/// every buffer is sized once for `w × h`.
#[derive(Debug, Clone)]
pub struct Labeller {
    w: usize,
    h: usize,
    /// Label + 1 per pixel, 0 for pixels of the other value.
    pub labels: Vec<u32>,
    /// The components of the last call, indexed by label.
    pub comps: Vec<Component>,
    stack: Vec<u32>,
}

impl Labeller {
    /// Heap bytes of the buffers.
    pub fn heap_bytes(&self) -> usize {
        4 * (self.labels.capacity() + self.stack.capacity())
            + self.comps.capacity() * std::mem::size_of::<Component>()
    }

    /// Buffers for `w × h` masks.
    pub fn new(w: usize, h: usize) -> Self {
        let n = w * h;
        Self {
            w,
            h,
            labels: vec![0; n],
            comps: Vec::with_capacity(n / 2 + 1),
            stack: Vec::with_capacity(n + 1),
        }
    }

    /// Labels the 4-connected components of pixels equal to `value`.
    /// `flag` (same size): bit 0 marks pixels whose components are reported
    /// as [`Component::flagged`], bit 1 pixels counted in
    /// [`Component::moving`].
    pub fn label(&mut self, mask: &[u8], value: u8, flag: &[u8]) {
        self.label_in(mask, value, flag, (0, 0, self.w, self.h));
    }

    /// [`Self::label`] within the rectangle `(x0, y0, x1, y1)` (end
    /// exclusive) only: its edge counts as the border, labels outside it are
    /// left as they were.
    pub fn label_in(
        &mut self,
        mask: &[u8],
        value: u8,
        flag: &[u8],
        (x0, y0, x1, y1): (usize, usize, usize, usize),
    ) {
        let w = self.w;
        let (x1, y1) = (x1.min(w), y1.min(self.h));
        self.comps.clear();
        if x0 >= x1 || y0 >= y1 {
            return;
        }
        for y in y0..y1 {
            self.labels[y * w + x0..y * w + x1].fill(0);
        }
        for sy in y0..y1 {
            for sx in x0..x1 {
                let start = sy * w + sx;
                if mask[start] != value || self.labels[start] != 0 {
                    continue;
                }
                let id = u32::try_from(self.comps.len() + 1).unwrap_or(u32::MAX);
                let mut comp = Component {
                    bbox: (u16::MAX, u16::MAX, 0, 0),
                    ..Component::default()
                };
                self.labels[start] = id;
                self.stack.clear();
                self.stack.push(u32::try_from(start).unwrap_or(0));
                while let Some(i) = self.stack.pop() {
                    let i = i as usize;
                    comp.area += 1;
                    comp.flagged |= flag[i] & 1 != 0;
                    comp.moving += u32::from(flag[i] & 2 != 0);
                    let (x, y) = (i % w, i / w);
                    let (bx, by) = (
                        u16::try_from(x).unwrap_or(u16::MAX),
                        u16::try_from(y).unwrap_or(u16::MAX),
                    );
                    comp.bbox.0 = comp.bbox.0.min(bx);
                    comp.bbox.1 = comp.bbox.1.min(by);
                    comp.bbox.2 = comp.bbox.2.max(bx.saturating_add(1));
                    comp.bbox.3 = comp.bbox.3.max(by.saturating_add(1));
                    if x == x0 || y == y0 || x + 1 == x1 || y + 1 == y1 {
                        comp.touches_border = true;
                    }
                    let visit = |j: usize, labels: &mut [u32], stack: &mut Vec<u32>| {
                        if mask[j] == value && labels[j] == 0 {
                            labels[j] = id;
                            stack.push(u32::try_from(j).unwrap_or(0));
                        }
                    };
                    if x > x0 {
                        visit(i - 1, &mut self.labels, &mut self.stack);
                    }
                    if x + 1 < x1 {
                        visit(i + 1, &mut self.labels, &mut self.stack);
                    }
                    if y > y0 {
                        visit(i - w, &mut self.labels, &mut self.stack);
                    }
                    if y + 1 < y1 {
                        visit(i + w, &mut self.labels, &mut self.stack);
                    }
                }
                // Never grows past the capacity: 4-connected components of
                // one value number at most n / 2 + 1.
                self.comps.push(comp);
            }
        }
    }
}

/// Keeps the components of `mask` (value 1) that `keep` accepts, clearing
/// the others; returns the kept area.
pub fn keep_components(
    mask: &mut [u8],
    lab: &Labeller,
    mut keep: impl FnMut(&Component) -> bool,
) -> u32 {
    let mut area = 0;
    for (m, &l) in mask.iter_mut().zip(&lab.labels) {
        if *m != 0 {
            let c = &lab.comps[(l - 1) as usize];
            if keep(c) {
                area += 1;
            } else {
                *m = 0;
            }
        }
    }
    area
}

/// Fills the holes of `mask`: 4-connected background components that do
/// not touch the border and have at most `max_area` pixels. Only the
/// bounding rectangle `rect` of the mask (end exclusive) is searched: a hole
/// lies inside it by definition.
pub fn fill_holes(
    mask: &mut [u8],
    lab: &mut Labeller,
    zeros: &[u8],
    max_area: u32,
    rect: (usize, usize, usize, usize),
) {
    lab.label_in(mask, 0, zeros, rect);
    let (x0, y0, x1, y1) = rect;
    let w = lab.w;
    for y in y0..y1.min(lab.h) {
        for x in x0..x1.min(w) {
            let i = y * w + x;
            let l = lab.labels[i];
            if mask[i] == 0 && l != 0 {
                let c = &lab.comps[(l - 1) as usize];
                if !c.touches_border && c.area <= max_area {
                    mask[i] = 1;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[rustfmt::skip]
    const SPECKLE: [u8; 49] = [
        0, 0, 0, 0, 0, 0, 1,
        0, 1, 1, 1, 1, 0, 0,
        0, 1, 1, 1, 1, 0, 0,
        0, 1, 1, 0, 1, 0, 0,
        0, 1, 1, 1, 1, 0, 0,
        0, 0, 0, 0, 0, 0, 0,
        1, 0, 0, 0, 0, 0, 0,
    ];

    #[test]
    fn opening_removes_speckles_and_keeps_the_block() {
        let mut m = SPECKLE;
        let mut tmp = [0u8; 49];
        morph(&mut m, &mut tmp, &mut [0; 7], 7, 7, 1, false);
        #[rustfmt::skip]
        let eroded = [
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
        ];
        // The hole at (3,3) makes every 3×3 window of the block touch a 0.
        assert_eq!(m, eroded);
        let mut m = SPECKLE;
        m[3 * 7 + 3] = 1;
        morph(&mut m, &mut tmp, &mut [0; 7], 7, 7, 1, false);
        morph(&mut m, &mut tmp, &mut [0; 7], 7, 7, 1, true);
        let mut want = [0u8; 49];
        for y in 1..5 {
            for x in 1..5 {
                want[y * 7 + x] = 1;
            }
        }
        assert_eq!(m, want);
    }

    #[test]
    fn two_dilations_equal_one_of_the_summed_radius() {
        let mut a = SPECKLE;
        let mut b = SPECKLE;
        let (mut tmp, mut cols) = ([0u8; 49], [0u16; 7]);
        morph(&mut a, &mut tmp, &mut cols, 7, 7, 1, true);
        morph(&mut a, &mut tmp, &mut cols, 7, 7, 1, true);
        morph(&mut b, &mut tmp, &mut cols, 7, 7, 2, true);
        assert_eq!(a, b);
    }

    #[test]
    fn erosion_treats_the_border_as_set() {
        let mut m = [1u8; 9];
        let mut tmp = [0u8; 9];
        morph(&mut m, &mut tmp, &mut [0; 3], 3, 3, 1, false);
        assert_eq!(m, [1; 9]);
        let mut m = [0, 0, 0, 0, 1, 0, 0, 0, 0];
        morph(&mut m, &mut tmp, &mut [0; 3], 3, 3, 1, true);
        assert_eq!(m, [1; 9]);
    }

    #[test]
    fn labels_components_and_fills_holes() {
        let mut lab = Labeller::new(7, 7);
        let zeros = [0u8; 49];
        lab.label(&SPECKLE, 1, &zeros);
        let mut areas: Vec<u32> = lab.comps.iter().map(|c| c.area).collect();
        areas.sort_unstable();
        assert_eq!(areas, vec![1, 1, 15]);
        let mut m = SPECKLE;
        let biggest = lab.comps.iter().map(|c| c.area).max().unwrap_or(0);
        let area = keep_components(&mut m, &lab, |c| c.area == biggest);
        assert_eq!(area, 15);
        assert_eq!(m[6], 0);
        assert_eq!(m[42], 0);
        fill_holes(&mut m, &mut lab, &zeros, 4, (0, 0, 7, 7));
        assert_eq!(m[3 * 7 + 3], 1);
        // A hole larger than the limit stays open.
        let mut m = SPECKLE;
        fill_holes(&mut m, &mut lab, &zeros, 0, (1, 1, 5, 5));
        assert_eq!(m[3 * 7 + 3], 0);
    }
}
