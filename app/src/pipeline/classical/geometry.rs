//! Directions, segments and their sample points in Q4 working pixels.
//!
//! A direction is one of [`DIRS`] = 32 unit vectors, 11.25° apart, in Q12:
//! index 0 points down the image (+y), 8 right (+x), 16 up, 24 left. A
//! segment is a proximal point (Q4), a direction and a length (Q4).

use crate::pipeline::parts::Pt;

/// Number of directions.
pub const DIRS: usize = 32;

/// `(dx, dy)` of each direction, Q12 (`round(4096 · (sin, cos)(2πk/32))`).
pub const DIR_Q12: [(i32, i32); DIRS] = [
    (0, 4096),
    (799, 4017),
    (1567, 3784),
    (2276, 3406),
    (2896, 2896),
    (3406, 2276),
    (3784, 1567),
    (4017, 799),
    (4096, 0),
    (4017, -799),
    (3784, -1567),
    (3406, -2276),
    (2896, -2896),
    (2276, -3406),
    (1567, -3784),
    (799, -4017),
    (0, -4096),
    (-799, -4017),
    (-1567, -3784),
    (-2276, -3406),
    (-2896, -2896),
    (-3406, -2276),
    (-3784, -1567),
    (-4017, -799),
    (-4096, 0),
    (-4017, 799),
    (-3784, 1567),
    (-3406, 2276),
    (-2896, 2896),
    (-2276, 3406),
    (-1567, 3784),
    (-799, 4017),
];

/// Direction `k` turned by `steps` (positive: from down towards right).
#[inline]
pub fn turn(k: usize, steps: i32) -> usize {
    let n = i32::try_from(DIRS).unwrap_or(32);
    let k = i32::try_from(k % DIRS).unwrap_or(0);
    usize::try_from((k + steps).rem_euclid(n)).unwrap_or(0)
}

/// Angular distance in steps between two directions (0..=16).
#[inline]
pub fn dir_gap(a: usize, b: usize) -> usize {
    let d = (a % DIRS).abs_diff(b % DIRS);
    d.min(DIRS - d)
}

/// `p + len · dir(k)`, all Q4 (`len` Q4).
#[inline]
pub fn advance(p: Pt, k: usize, len: i32) -> Pt {
    let (dx, dy) = DIR_Q12[k % DIRS];
    Pt::new(p.x + ((len * dx) >> 12), p.y + ((len * dy) >> 12))
}

/// `p + off · perp(k)`, the perpendicular of direction `k` turned a
/// quarter towards +x of "down" (so for the torso pointing down, positive
/// `off` goes to the image right).
#[inline]
pub fn sideways(p: Pt, k: usize, off: i32) -> Pt {
    // perp of (dx, dy) = (dy, −dx): for down (0, 1) that is (1, 0).
    let (dx, dy) = DIR_Q12[k % DIRS];
    Pt::new(p.x + ((off * dy) >> 12), p.y - ((off * dx) >> 12))
}

/// Integer square root (floor) of a non-negative `i64`.
pub fn isqrt(v: i64) -> i64 {
    if v <= 0 {
        return 0;
    }
    let mut x = v;
    let mut y = (x + 1) / 2;
    while y < x {
        x = y;
        y = (x + v / x) / 2;
    }
    x
}

/// Distance between two Q4 points, Q4.
pub fn dist_q4(a: Pt, b: Pt) -> i32 {
    i32::try_from(isqrt(a.dist2(b))).unwrap_or(i32::MAX)
}

#[cfg(test)]
#[allow(clippy::float_arithmetic)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn table_is_unit_and_ordered() {
        for (k, &(dx, dy)) in DIR_Q12.iter().enumerate() {
            let a = 2.0 * std::f64::consts::PI * k as f64 / 32.0;
            assert!((f64::from(dx) - 4096.0 * a.sin()).abs() < 1.0);
            assert!((f64::from(dy) - 4096.0 * a.cos()).abs() < 1.0);
        }
        assert_eq!(turn(0, -1), 31);
        assert_eq!(turn(31, 2), 1);
        assert_eq!(dir_gap(1, 31), 2);
        assert_eq!(dir_gap(0, 16), 16);
    }

    #[test]
    fn sideways_of_down_is_right() {
        let p = sideways(Pt::px(10, 10), 0, 16 * 5);
        assert_eq!(p, Pt::px(15, 10));
    }

    proptest! {
        #[test]
        fn isqrt_matches_float(v in 0i64..(1i64 << 40)) {
            let r = isqrt(v);
            prop_assert!(r * r <= v && (r + 1) * (r + 1) > v);
            prop_assert!(((v as f64).sqrt() - r as f64).abs() < 1.0);
        }

        #[test]
        fn advance_matches_float(x in -2000i32..2000, y in -2000i32..2000, k in 0usize..32, len in 0i32..4000) {
            let p = advance(Pt::new(x, y), k, len);
            let a = 2.0 * std::f64::consts::PI * k as f64 / 32.0;
            let fx = f64::from(x) + f64::from(len) * a.sin();
            let fy = f64::from(y) + f64::from(len) * a.cos();
            prop_assert!((f64::from(p.x) - fx).abs() <= 1.5);
            prop_assert!((f64::from(p.y) - fy).abs() <= 1.5);
        }
    }
}
