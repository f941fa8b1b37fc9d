//! Golden images of the renderers: a card of a synthetic swing (the forearm
//! of arm 1 sweeping up, the other arm still) in colour, dithered for a
//! 4-grey panel and for the printer, a status screen and a session
//! summary card. Regenerate with
//! `KINOGRAM_REGENERATE=1 cargo test --release -p kinogram --test render`
//! after a deliberate change, and look at the new files in
//! `app/tests/golden/` before committing them.
//!
//! Pixels must match within 2 levels per channel on all but 0.5 % of the
//! pixels: anti-aliasing in tiny-skia and fontdue is float code, which may
//! round differently on another CPU.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use kinogram::pipeline::depict::{depict, DepictInput, DepictParams, StatusKind, StatusScreen};
use kinogram::pipeline::parts::{FrameTrack, Part, Pt};
use kinogram::render::dither::{eink_frame, print_raster};
use kinogram::render::layout::layout;
use kinogram::render::raster::rasterize;
use kinogram::render::vector::to_vector;
use kinogram::render::{Profile, Sheet};
use kinogram::summarize::Segment;
use kinogram_hal::Cmd;
use tiny_skia::Pixmap;

fn swing() -> Vec<FrameTrack> {
    (0..40)
        .map(|t: i32| {
            let mut f: FrameTrack = [None; 10];
            f[Part::Head.index()] = Some((Pt::px(160, 80), Pt::px(160, 45)));
            f[Part::Torso.index()] = Some((Pt::px(160, 80), Pt::px(160, 160)));
            f[Part::UpperArm1.index()] = Some((Pt::px(145, 85), Pt::px(120, 120)));
            f[Part::UpperArm2.index()] = Some((Pt::px(175, 85), Pt::px(200, 120)));
            f[Part::LowerArm2.index()] = Some((Pt::px(200, 120), Pt::px(205, 160)));
            let a = f64::from(t) / 39.0 * 2.2;
            #[allow(clippy::float_arithmetic)]
            let (dx, dy) = ((-40.0 * a.sin()) as i32, (40.0 * a.cos()) as i32);
            f[Part::LowerArm1.index()] = Some((Pt::px(120, 120), Pt::px(120 + dx, 120 + dy)));
            for (leg, x) in [(Part::UpperLeg1, 150), (Part::UpperLeg2, 170)] {
                f[leg.index()] = Some((Pt::px(x, 160), Pt::px(x, 200)));
            }
            for (leg, x) in [(Part::LowerLeg1, 150), (Part::LowerLeg2, 170)] {
                f[leg.index()] = Some((Pt::px(x, 200), Pt::px(x, 235)));
            }
            f
        })
        .collect()
}

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name)
}

fn check(name: &str, pm: &Pixmap) {
    let path = golden(name);
    if std::env::var_os("KINOGRAM_REGENERATE").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        pm.save_png(&path).unwrap();
        return;
    }
    let want = Pixmap::load_png(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (KINOGRAM_REGENERATE=1 makes it)", path.display()));
    assert_eq!(
        (want.width(), want.height()),
        (pm.width(), pm.height()),
        "{name}"
    );
    let off = want
        .data()
        .chunks(4)
        .zip(pm.data().chunks(4))
        .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.abs_diff(*y) > 2))
        .count();
    let n = (pm.width() * pm.height()) as usize;
    assert!(off * 200 <= n, "{name}: {off} of {n} pixels differ");
}

fn grey_pixmap(w: u32, h: u32, level: impl Fn(u32, u32) -> u8) -> Pixmap {
    let mut pm = Pixmap::new(w, h).unwrap();
    for (i, px) in pm.data_mut().chunks_mut(4).enumerate() {
        let i = u32::try_from(i).unwrap();
        let v = level(i % w, i / w);
        px.copy_from_slice(&[v, v, v, 255]);
    }
    pm
}

fn card() -> kinogram::pipeline::depict::Card {
    let tracks = swing();
    let segs = [Segment { start: 0, end: 40 }];
    let input = DepictInput {
        frames: 40,
        working: (320, 240),
        fps_milli: 25_000,
        segments: &segs,
        tracks: &tracks,
        points: None,
        motion: None,
        thumbs: None,
        time: Some("2026-12-13 09:30"),
        curve: None,
    };
    depict(&input, &DepictParams::default()).remove(0)
}

#[test]
fn colour_card() {
    let c = card();
    assert_eq!(c.legend, vec![Part::LowerArm1]);
    let scene = layout(Sheet::Card(&c), &Profile::colour(400, 300), None);
    check("card-colour.png", &rasterize(&scene, None).unwrap());
}

#[test]
fn eink_card() {
    let c = card();
    let f = eink_frame(
        &layout(Sheet::Card(&c), &Profile::eink(400, 300), None),
        None,
        false,
    )
    .unwrap();
    let pm = grey_pixmap(400, 300, |x, y| f.get(x, y).unwrap().to_luma8());
    check("card-eink.png", &pm);
}

#[test]
fn print_card() {
    let c = card();
    let r = print_raster(&layout(Sheet::Card(&c), &Profile::print(384), None), None).unwrap();
    assert_eq!((r.width(), r.height()), (384, 512));
    let pm = grey_pixmap(384, 512, |x, y| if r.get(x, y) { 0 } else { 255 });
    check("card-print.png", &pm);
}

#[test]
fn status_screen_in_colour_and_as_primitives() {
    let s = StatusScreen::new(StatusKind::Processing {
        step: "Finding the movements".into(),
        percent: 40,
    });
    let scene = layout(Sheet::Status(&s), &Profile::colour(400, 300), None);
    check("status.png", &rasterize(&scene, None).unwrap());
    let v = to_vector(&layout(Sheet::Status(&s), &Profile::vector(), None));
    let texts: Vec<&str> = v
        .cmds
        .iter()
        .filter_map(|c| match c {
            Cmd::Text { text, .. } => Some(text.as_str()),
            _ => None,
        })
        .collect();
    assert_eq!(texts, ["Making the cards", "Finding the movements", "40%"]);
}

#[test]
fn one_card_every_output_same_layout() {
    // The vector list of a card has the same arrowheads as its raster
    // scene: one layout, two backends.
    let c = card();
    let scene = layout(Sheet::Card(&c), &Profile::vector(), None);
    let tris = scene
        .prims
        .iter()
        .filter(|p| matches!(p, kinogram::render::Prim::Triangle { .. }))
        .count();
    let v = to_vector(&scene);
    let vtris = v
        .cmds
        .iter()
        .filter(|c| matches!(c, Cmd::Triangle { .. }))
        .count();
    assert_eq!(tris, vtris);
    assert!(tris >= 2, "{tris}"); // the arrow and its legend swatch, each outlined
}

/// A session of two movements, compared with an earlier one.
fn session_summary() -> kinogram::pipeline::session::SessionSummary {
    use kinogram::pipeline::physio::{Joint, Movement, Physio, Range, Repetition, Sides};
    use kinogram::pipeline::session::{summarize_session, Earlier, EarlierMovement};
    let mut rom = [[None; 2]; 10];
    rom[0] = [
        Some(Range { min: 52, max: 1493 }),
        Some(Range { min: 61, max: 1388 }),
    ];
    let raise = Movement {
        joint: Joint::Shoulder,
        segments: vec![0, 1, 2, 3, 4, 5],
        frames: Segment { start: 0, end: 240 },
        repetitions: vec![
            Repetition {
                start: 0,
                end: 70,
                rom
            };
            3
        ],
        rom,
        tempo_ms: 2600,
        peak_speed: 1500,
        features: [1440, 80, 0, 0, 0, 0, 0, 0, 0, 0],
    };
    let mut rom = [[None; 2]; 10];
    rom[2] = [
        Some(Range { min: 20, max: 880 }),
        Some(Range { min: 15, max: 120 }),
    ];
    rom[3] = [Some(Range { min: 0, max: 905 }), None];
    let knee = Movement {
        joint: Joint::Hip,
        segments: vec![6, 7, 8, 9],
        frames: Segment {
            start: 250,
            end: 400,
        },
        repetitions: vec![
            Repetition {
                start: 250,
                end: 320,
                rom
            };
            2
        ],
        rom,
        tempo_ms: 3100,
        peak_speed: 900,
        features: [0, 0, 860, 905, 0, 0, 0, 0, 0, 0],
    };
    let p = Physio {
        movements: vec![raise, knee],
        sides: Sides::OneIsLeft,
    };
    let e = Earlier {
        label: "session 3".into(),
        movements: vec![EarlierMovement {
            movement: 0,
            repetitions: 0,
            rom: vec![("shoulder".into(), "left".into(), 1250)],
        }],
    };
    summarize_session(
        &p,
        420,
        25_000,
        Some("2026-12-13 09:30"),
        Some("P-0042"),
        Some(&e),
    )
}

#[test]
fn summary_card() {
    let s = session_summary();
    let scene = layout(Sheet::Summary(&s), &Profile::colour(800, 600), None);
    check("summary.png", &rasterize(&scene, None).unwrap());
    // The vector panel gets it too, in its own fonts.
    let v = to_vector(&layout(Sheet::Summary(&s), &Profile::vector(), None));
    let texts: Vec<&str> = v
        .cmds
        .iter()
        .filter_map(|c| match c {
            Cmd::Text { text, .. } => Some(text.as_str()),
            _ => None,
        })
        .collect();
    assert!(texts.contains(&"x 3"), "{texts:?}");
    assert!(texts.contains(&"+3 reps"), "{texts:?}");
}
