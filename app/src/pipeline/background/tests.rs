use super::*;
use crate::pipeline::image::Plane;

const W: usize = 48;
const H: usize = 36;

/// A textured wall with a square "person" of colour `fg` at `(x, y)`, size
/// `s`, scaled in brightness by `light` (Q8).
fn scene(person: Option<(usize, usize, usize)>, light: u32) -> WorkingFrame {
    let mut rgb = Plane::new(W, H, 3);
    let mut luma = Plane::new(W, H, 1);
    for y in 0..H {
        for x in 0..W {
            let t = u32::try_from((x / 4 + y / 4) % 2).unwrap_or(0);
            let mut c = [150 + 30 * t, 160 + 20 * t, 170];
            if let Some((px, py, s)) = person {
                if (px..px + s).contains(&x) && (py..py + s).contains(&y) {
                    c = [200, 40, 40];
                }
            }
            let c = c.map(|v| u8::try_from((v * light) >> 8).unwrap_or(255));
            rgb.data_mut()[3 * (y * W + x)..3 * (y * W + x) + 3].copy_from_slice(&c);
            luma.data_mut()[y * W + x] = crate::pipeline::image::luma_of(c[0], c[1], c[2]);
        }
    }
    WorkingFrame {
        luma,
        rgb: Some(rgb),
    }
}

fn flat(v: u8) -> WorkingFrame {
    let mut rgb = Plane::new(W, H, 3);
    rgb.data_mut().fill(v);
    let mut luma = Plane::new(W, H, 1);
    luma.data_mut().fill(v);
    WorkingFrame {
        luma,
        rgb: Some(rgb),
    }
}

#[allow(clippy::float_arithmetic)]
fn iou(mask: &[u8], person: (usize, usize, usize)) -> f64 {
    let (px, py, s) = person;
    let (mut inter, mut uni) = (0u32, 0u32);
    for y in 0..H {
        for x in 0..W {
            let t = (px..px + s).contains(&x) && (py..py + s).contains(&y);
            let m = mask[y * W + x] != 0;
            inter += u32::from(t && m);
            uni += u32::from(t || m);
        }
    }
    f64::from(inter) / f64::from(uni.max(1))
}

#[test]
fn idle_learned_model_finds_a_still_person() {
    let mut fg = Foreground::new(W, H, ForegroundParams::default());
    for _ in 0..3 {
        fg.learn_idle(&scene(None, 256));
    }
    let mut out = ForegroundFrame::new(W, H);
    let person = (18, 10, 12);
    for _ in 0..5 {
        fg.step(&scene(Some(person), 256), &mut out);
    }
    assert_eq!(out.status, FrameStatus::Ok);
    assert!(iou(&out.mask, person) > 0.95, "{}", iou(&out.mask, person));
    assert_eq!(
        out.bbox,
        Some(BBox {
            x0: 18,
            y0: 10,
            x1: 30,
            y1: 22
        })
    );
    // g is 0 deep inside and grows outside.
    assert_eq!(out.g[16 * W + 24], 0);
    assert!(out.g[16 * W + 40] > out.g[16 * W + 33]);
}

#[test]
fn clip_only_model_finds_the_person_in_frame_zero_and_follows_it() {
    let mut fg = Foreground::new(W, H, ForegroundParams::default());
    let mut out = ForegroundFrame::new(W, H);
    for k in 0..30 {
        let person = (8 + k / 2, 10, 12);
        fg.step(&scene(Some(person), 256), &mut out);
        assert!(
            iou(&out.mask, person) > 0.9,
            "frame {k}: {}",
            iou(&out.mask, person)
        );
    }
}

#[test]
fn empty_scene_gives_an_empty_mask() {
    let mut fg = Foreground::new(W, H, ForegroundParams::default());
    let mut out = ForegroundFrame::new(W, H);
    for _ in 0..10 {
        fg.step(&scene(None, 256), &mut out);
        assert_eq!(out.area, 0);
        assert!(out.g.iter().all(|&v| v == G_EMPTY));
    }
}

#[test]
fn black_and_white_frames_are_rejected_without_touching_the_model() {
    let mut fg = Foreground::new(W, H, ForegroundParams::default());
    let mut out = ForegroundFrame::new(W, H);
    fg.learn_idle(&flat(0));
    fg.step(&flat(0), &mut out);
    assert_eq!((out.status, out.area), (FrameStatus::TooDark, 0));
    fg.step(&flat(255), &mut out);
    assert_eq!((out.status, out.area), (FrameStatus::TooBright, 0));
    fg.learn_idle(&scene(None, 256));
    let person = (18, 10, 12);
    fg.step(&scene(Some(person), 256), &mut out);
    assert!(iou(&out.mask, person) > 0.9);
}

#[test]
fn dimming_and_lights_off_stay_sane() {
    let mut fg = Foreground::new(W, H, ForegroundParams::default());
    fg.learn_idle(&scene(None, 256));
    let mut out = ForegroundFrame::new(W, H);
    let person = (18, 10, 12);
    // A global dimming to 70 % is compensated by the gain.
    for _ in 0..3 {
        fg.step(&scene(Some(person), 180), &mut out);
        assert!(iou(&out.mask, person) > 0.9, "{}", iou(&out.mask, person));
    }
    // Lights off: too dark, empty.
    fg.step(&scene(Some(person), 10), &mut out);
    assert_eq!(out.area, 0);
    // Back on: the person again.
    fg.step(&scene(Some(person), 256), &mut out);
    assert!(iou(&out.mask, person) > 0.9);
}

#[test]
fn grey_sources_work_from_luma_alone() {
    let mut fg = Foreground::new(W, H, ForegroundParams::default());
    let mut f = scene(None, 256);
    f.rgb = None;
    fg.learn_idle(&f);
    let mut f = scene(Some((18, 10, 12)), 256);
    f.rgb = None;
    let mut out = ForegroundFrame::new(W, H);
    fg.step(&f, &mut out);
    assert!(iou(&out.mask, (18, 10, 12)) > 0.9);
}

#[test]
fn packs_the_mask_at_half_resolution() {
    let mut f = ForegroundFrame::new(5, 3);
    f.mask[0] = 1; // block (0,0)
    f.mask[2 * 5 + 4] = 1; // block (2,1)
    assert_eq!(ForegroundFrame::packed_len(5, 3), 1);
    let mut out = [0xffu8; 1];
    f.pack_half(&mut out);
    assert_eq!(out, [0b0010_0001]);
}

#[test]
fn shadows_are_not_foreground() {
    let fg = Foreground::new(W, H, ForegroundParams::default());
    assert!(!fg.differs([100, 110, 120], [160, 176, 192]));
    assert!(fg.differs([200, 40, 40], [160, 176, 192]));
    assert!(fg.differs([20, 22, 24], [160, 176, 192]));
}
