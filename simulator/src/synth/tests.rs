//! Tests of the synthetic generator: determinism, truth consistency,
//! boundaries at rest frames, masks and option errors.

use super::motion::{norm, sub, Act, BONES};
use super::*;

fn opts(exercises: &[Exercise]) -> SynthOptions {
    SynthOptions {
        exercises: exercises.to_vec(),
        reps: 2,
        seed: 5,
        ..SynthOptions::default()
    }
}

fn track(t: &Truth, k: usize) -> &[Option<[f64; 2]>] {
    t.joint(JOINT_NAMES[k]).expect("every joint is present")
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Largest per-frame displacement over all joints between frames `a` and `b`.
fn max_step(t: &Truth, a: usize, b: usize) -> f64 {
    (0..15)
        .filter_map(|k| {
            let tr = track(t, k);
            Some(dist2(tr[a]?, tr[b]?))
        })
        .fold(0.0, f64::max)
}

fn render_all(o: &SynthOptions) -> Vec<Vec<u8>> {
    let mut s = SyntheticScene::new(o).expect("valid options");
    let mut buf = FrameBuf::new(s.format());
    let mut out = Vec::new();
    while let Some(info) = s.read_frame(&mut buf).expect("renders") {
        assert_eq!(info.index as usize, out.len());
        assert_eq!(info.timestamp_us, o.fps.frame_time_us(info.index));
        let mut v = buf.rgb.clone();
        v.extend_from_slice(&buf.luma);
        out.push(v);
    }
    out
}

#[test]
fn same_seed_same_bytes() {
    let o = SynthOptions {
        reps: 1,
        noise: 4.0,
        shake: 3.0,
        clutter: true,
        people: 2,
        lead_in: 0.5,
        seed: 42,
        ..opts(&[Exercise::JumpingJack])
    };
    let a = render_all(&o);
    let b = render_all(&o);
    assert_eq!(a.len(), SyntheticScene::new(&o).unwrap().frame_count());
    assert!(a == b, "two renders differ");
    let c = render_all(&SynthOptions {
        seed: 43,
        ..o.clone()
    });
    assert!(a != c, "seed does not matter");
    let s = SyntheticScene::new(&o).unwrap();
    assert_eq!(s.truth(), SyntheticScene::new(&o).unwrap().truth());
}

#[test]
fn luma_matches_rgb_and_stream_ends() {
    let mut s = SyntheticScene::new(&opts(&[Exercise::ArmRaise])).unwrap();
    let mut buf = FrameBuf::new(s.format());
    let mut n = 0;
    while s.read_frame(&mut buf).unwrap().is_some() {
        n += 1;
    }
    assert_eq!(n, s.frame_count());
    assert!(s.read_frame(&mut buf).unwrap().is_none());
    for (l, p) in buf.luma.iter().zip(buf.rgb.chunks_exact(3)) {
        assert_eq!(*l, luma_of(p[0], p[1], p[2]));
    }
}

#[test]
fn truth_tracks_have_one_entry_per_frame() {
    for ex in Exercise::ALL {
        let s = SyntheticScene::new(&opts(&[ex])).unwrap();
        let t = s.truth();
        assert_eq!(t.kinogram_truth, 1);
        assert_eq!(t.frames, s.frame_count());
        assert_eq!(t.joints.len(), 15);
        for name in JOINT_NAMES {
            let tr = t.joint(name).unwrap();
            assert_eq!(tr.len(), t.frames, "{name}");
            // Standing at the centre all the time: every joint is visible.
            assert!(tr.iter().all(Option::is_some), "{ex} {name}");
        }
        assert!(t.boundaries.windows(2).all(|w| w[0] < w[1]));
        assert!(t.boundaries.iter().all(|&b| b > 0 && b < t.frames));
        // Per rep: move out, hold, move back, rest; plus the first move.
        assert_eq!(t.boundaries.len(), 4 * 2, "{ex}");
    }
}

#[test]
fn sub_actions_cover_the_clip_and_match_the_boundaries() {
    let o = SynthOptions {
        lead_in: 0.8,
        ..opts(&[Exercise::KneeRaise, Exercise::SideBend])
    };
    let s = SyntheticScene::new(&o).unwrap();
    let subs = s.sub_actions();
    assert_eq!(subs[0].start, 0);
    assert_eq!(subs.last().unwrap().end, s.frame_count());
    assert!(subs
        .windows(2)
        .all(|w| w[0].end == w[1].start && w[0].start < w[0].end));
    let starts: Vec<usize> = subs.iter().skip(1).map(|a| a.start).collect();
    assert_eq!(starts, s.truth().boundaries);
    let kinds: Vec<SubActionKind> = subs.iter().take(5).map(|a| a.kind).collect();
    use SubActionKind::*;
    assert_eq!(kinds, [Absent, WalkIn, Turn, Pause, MoveOut]);
    let outs = subs.iter().filter(|a| a.kind == MoveOut).count();
    assert_eq!(outs, 4);
    assert_eq!(subs[4].exercise, Some(Exercise::KneeRaise));
}

#[test]
fn in_plane_front_exercises_keep_2d_bone_lengths() {
    for ex in [
        Exercise::ArmRaise,
        Exercise::JumpingJack,
        Exercise::SideBend,
    ] {
        let s = SyntheticScene::new(&opts(&[ex])).unwrap();
        let t = s.truth();
        for (a, b) in BONES {
            let (ta, tb) = (track(t, a), track(t, b));
            let lens: Vec<f64> = (0..t.frames)
                .map(|n| dist2(ta[n].unwrap(), tb[n].unwrap()))
                .collect();
            let lo = lens.iter().copied().fold(f64::MAX, f64::min);
            let hi = lens.iter().copied().fold(0.0, f64::max);
            assert!(hi - lo < 0.01, "{ex} bone {a}-{b}: {lo}..{hi}");
        }
    }
}

#[test]
fn bone_lengths_are_constant_in_3d() {
    for view in [View::Front, View::Side] {
        let o = SynthOptions {
            view,
            lead_in: 0.4,
            ..opts(&Exercise::ALL)
        };
        let s = SyntheticScene::new(&o).unwrap();
        let mut first: Option<Vec<f64>> = None;
        for n in 0..s.frame_count() {
            let Some(sk) = s.patient_at(s.time(n)) else {
                continue;
            };
            let lens: Vec<f64> = BONES
                .iter()
                .map(|&(a, b)| norm(sub(sk.joints[a], sk.joints[b])))
                .collect();
            match &first {
                None => first = Some(lens),
                Some(f) => {
                    for (x, y) in f.iter().zip(&lens) {
                        assert!((x - y).abs() < 1e-9, "{view} frame {n}");
                    }
                }
            }
        }
        assert!(first.is_some());
    }
}

#[test]
fn boundaries_sit_where_the_body_is_at_rest() {
    for view in [View::Front, View::Side] {
        let o = SynthOptions {
            view,
            lead_in: 0.6,
            ..opts(&Exercise::ALL)
        };
        let s = SyntheticScene::new(&o).unwrap();
        let t = s.truth();
        let peak = (1..t.frames)
            .map(|n| max_step(t, n - 1, n))
            .fold(0.0, f64::max);
        assert!(peak > 2.0, "nothing moves");
        for &b in &t.boundaries {
            let before = max_step(t, b - 1, b);
            let after = if b + 1 < t.frames {
                max_step(t, b, b + 1)
            } else {
                0.0
            };
            assert!(
                before < 0.1 * peak && after < 0.25 * peak,
                "{view} boundary {b}: steps {before:.2} {after:.2}, peak {peak:.2}"
            );
        }
        // Boundaries are at least 0.3 s apart.
        let min_gap = (0.3 * t.fps).floor() as usize;
        assert!(t.boundaries.windows(2).all(|w| w[1] - w[0] >= min_gap));
        // Each is the first frame at or after its phase start.
        for (ph, &b) in s.script.phases.iter().skip(1).zip(&t.boundaries) {
            assert!(s.time(b) >= ph.start - 1e-9 && s.time(b - 1) < ph.start);
        }
    }
}

#[test]
fn pauses_are_still_and_moves_reverse() {
    let s = SyntheticScene::new(&opts(&Exercise::ALL)).unwrap();
    let t = s.truth();
    let phases = &s.script.phases;
    let frame = |time: f64| s.frame_at_or_after(time).min(t.frames - 1);
    let mut checked = 0;
    for (i, ph) in phases.iter().enumerate() {
        let (a, b) = (frame(ph.start), frame(ph.start + ph.dur) - 1);
        match ph.act {
            Act::Hold { .. } => {
                for n in a..b {
                    assert!(max_step(t, n, n + 1) < 1e-9, "pause {i} frame {n} moves");
                }
            }
            Act::Move { out: true, .. } => {
                // The back move of the same rep comes two phases later.
                let back = &phases[i + 2];
                assert!(matches!(back.act, Act::Move { out: false, .. }));
                let (c, d) = (frame(back.start), frame(back.start + back.dur) - 1);
                // The joint that moves most: its direction flips.
                let (mut best, mut k_best) = (0.0, 0);
                for k in 0..15 {
                    let tr = track(t, k);
                    let m = dist2(tr[a].unwrap(), tr[b].unwrap());
                    if m > best {
                        (best, k_best) = (m, k);
                    }
                }
                let tr = track(t, k_best);
                let d1 = sub2(tr[b].unwrap(), tr[a].unwrap());
                let d2 = sub2(tr[d].unwrap(), tr[c].unwrap());
                let dot = d1[0] * d2[0] + d1[1] * d2[1];
                assert!(best > 5.0, "phase {i} barely moves ({best})");
                assert!(dot < -0.8 * best * best, "phase {i}: no reversal");
                checked += 1;
            }
            _ => {}
        }
    }
    assert_eq!(checked, 2 * Exercise::ALL.len());
}

fn sub2(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

#[test]
fn joints_are_null_outside_the_frame() {
    let o = SynthOptions {
        lead_in: 1.0,
        reps: 1,
        ..opts(&[Exercise::ArmRaise])
    };
    let s = SyntheticScene::new(&o).unwrap();
    let t = s.truth();
    let (w, h) = (f64::from(t.width), f64::from(t.height));
    // The empty room: nobody there.
    for n in 0..25 {
        assert!((0..15).all(|k| track(t, k)[n].is_none()), "frame {n}");
    }
    // The walk-in start is the first boundary; the person comes in partly.
    assert_eq!(t.boundaries[0], 25);
    let mut partial = 0;
    for n in 0..t.frames {
        let seen = (0..15).filter(|&k| track(t, k)[n].is_some()).count();
        if seen > 0 && seen < 15 {
            partial += 1;
        }
        for k in 0..15 {
            if let Some(p) = track(t, k)[n] {
                assert!(p[0] >= 0.0 && p[0] <= w - 1.0 && p[1] >= 0.0 && p[1] <= h - 1.0);
            }
        }
    }
    assert!(partial > 0, "never partly in the frame");
    assert!((0..15).all(|k| track(t, k)[t.frames - 1].is_some()));
}

#[test]
fn mask_covers_the_joints_and_only_the_patient() {
    let o = SynthOptions {
        people: 2,
        clutter: true,
        shake: 2.0,
        lead_in: 0.4,
        view: View::Side,
        ..opts(&[Exercise::Squat, Exercise::KneeRaise])
    };
    let s = SyntheticScene::new(&o).unwrap();
    let t = s.truth();
    let (w, h) = (t.width as usize, t.height as usize);
    let mut mask = vec![0u8; w * h];
    let mut area = Vec::new();
    for n in 0..t.frames {
        s.render_mask(n, &mut mask);
        assert!(mask.iter().all(|&m| m == 0 || m == 255));
        for name in JOINT_NAMES {
            if let Some(p) = t.joint(name).unwrap()[n] {
                let (x, y) = (p[0].round() as usize, p[1].round() as usize);
                assert_eq!(mask[y * w + x], 255, "frame {n} joint {name}");
            }
        }
        area.push(mask.iter().filter(|&&m| m == 255).count());
    }
    assert_eq!(area[0], 0, "mask before the walk-in");
    let last = *area.last().unwrap();
    // Standing person: a few percent of the frame, not the therapist too.
    assert!(last > w * h / 50 && last < w * h / 5, "{last}");
}

#[test]
fn the_figure_fills_most_of_the_height() {
    let s = SyntheticScene::new(&opts(&[Exercise::ArmRaise])).unwrap();
    let t = s.truth();
    let top = track(t, 0)[0].unwrap()[1];
    let ankle = track(t, 11)[0].unwrap()[1];
    let h = f64::from(t.height);
    let figure = (ankle - top) + motion::ANKLE_HEIGHT * s.camera.s;
    assert!((0.7 * h..0.85 * h).contains(&figure), "{figure}");
    // Front view: the person's left is on the image right.
    assert!(track(t, 3)[0].unwrap()[0] > track(t, 6)[0].unwrap()[0]);
}

#[test]
fn bad_options_are_errors() {
    let bad = |o: SynthOptions| SyntheticScene::new(&o).err().map(|e| e.input);
    let d = SynthOptions::default;
    assert_eq!(
        bad(SynthOptions { width: 321, ..d() }).as_deref(),
        Some("size")
    );
    assert_eq!(
        bad(SynthOptions { height: 239, ..d() }).as_deref(),
        Some("size")
    );
    assert_eq!(
        bad(SynthOptions { reps: 0, ..d() }).as_deref(),
        Some("reps")
    );
    assert_eq!(
        bad(SynthOptions { people: 3, ..d() }).as_deref(),
        Some("people")
    );
    assert_eq!(
        bad(SynthOptions {
            exercises: vec![],
            ..d()
        })
        .as_deref(),
        Some("exercise")
    );
    assert_eq!(
        bad(SynthOptions { noise: -1.0, ..d() }).as_deref(),
        Some("noise")
    );
    let e = "push-up".parse::<Exercise>().unwrap_err();
    assert_eq!(e.input, "exercise");
    assert!(e.to_string().contains("push-up") && e.to_string().contains("side-bend"));
    assert!(parse_exercises("squat,nope").is_err());
    assert!(parse_exercises("").is_err());
    assert_eq!(
        parse_exercises("squat, arm-raise").unwrap(),
        vec![Exercise::Squat, Exercise::ArmRaise]
    );
    for ex in Exercise::ALL {
        assert_eq!(ex.name().parse::<Exercise>().unwrap(), ex);
    }
    assert_eq!("side".parse::<View>().unwrap(), View::Side);
    assert!("top".parse::<View>().is_err());
}

#[test]
fn write_clip_writes_three_files() {
    let dir = std::env::temp_dir().join(format!("kinogram-synth-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (clip, truth, mask) = (dir.join("c.y4m"), dir.join("t.json"), dir.join("m.y4m"));
    let o = SynthOptions {
        reps: 1,
        width: 64,
        height: 48,
        ..SynthOptions::default()
    };
    write_clip(&o, &clip, &truth, Some(&mask)).unwrap();
    let t = Truth::load(&truth).unwrap();
    let want = SyntheticScene::new(&o).unwrap().truth().clone();
    assert_eq!((t.frames, &t.boundaries), (want.frames, &want.boundaries));
    for (name, track) in &want.joints {
        for (a, b) in track.iter().zip(&t.joints[name]) {
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!(dist2(a, b) < 1e-9, "{name}");
        }
    }
    let frame = 6 + 3 * 64 * 48;
    let v = std::fs::read(&clip).unwrap();
    let header = v.iter().position(|&b| b == b'\n').unwrap() + 1;
    assert_eq!(v.len(), header + t.frames * frame);
    let m = std::fs::read(&mask).unwrap();
    let mh = m.iter().position(|&b| b == b'\n').unwrap() + 1;
    assert!(m[..mh].ends_with(b"Cmono XCOLORRANGE=FULL\n"));
    assert_eq!(m.len(), mh + t.frames * (6 + 64 * 48));
    let err = write_clip(&o, &dir.join("no/such/dir.y4m"), &truth, None).unwrap_err();
    assert!(err.to_string().contains("dir.y4m"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Renders preview PNGs when `KINOGRAM_SYNTH_PREVIEW` names a folder, and
/// reports the render time per frame.
#[test]
fn preview_and_speed() {
    let o = SynthOptions {
        exercises: Exercise::ALL.to_vec(),
        reps: 1,
        people: 2,
        clutter: true,
        noise: 2.0,
        shake: 2.0,
        ..SynthOptions::default()
    };
    let s = SyntheticScene::new(&o).unwrap();
    let mut buf = FrameBuf::new(s.format());
    let start = std::time::Instant::now();
    for n in 0..s.frame_count() {
        s.render_frame(n, &mut buf).unwrap();
    }
    let per = start.elapsed().as_secs_f64() * 1000.0 / s.frame_count() as f64;
    eprintln!("synth: {:.2} ms per 320x240 frame", per);
    let Ok(dir) = std::env::var("KINOGRAM_SYNTH_PREVIEW") else {
        return;
    };
    let dir = Path::new(&dir);
    std::fs::create_dir_all(dir).unwrap();
    let views = [
        (View::Front, Exercise::ALL.to_vec()),
        (View::Side, vec![Exercise::Squat, Exercise::KneeRaise]),
    ];
    for (view, exercises) in views {
        let o = SynthOptions {
            view,
            exercises,
            ..o.clone()
        };
        let s = SyntheticScene::new(&o).unwrap();
        let t = s.truth();
        let mut buf = FrameBuf::new(s.format());
        // Frames in the middle of each hold at the top.
        for (i, ph) in s.script.phases.iter().enumerate() {
            if let Act::Hold { extent, ex, .. } = ph.act {
                if extent == 1.0 {
                    let n = s.frame_at_or_after(ph.start + 0.5 * ph.dur);
                    s.render_frame(n, &mut buf).unwrap();
                    let img =
                        image::RgbImage::from_raw(t.width, t.height, buf.rgb.clone()).unwrap();
                    img.save(dir.join(format!("{view}-{i:02}-{ex}.png")))
                        .unwrap();
                }
            }
        }
        s.render_frame(0, &mut buf).unwrap();
        let img = image::RgbImage::from_raw(t.width, t.height, buf.rgb.clone()).unwrap();
        img.save(dir.join(format!("{view}-rest.png"))).unwrap();
    }
    // A large frame to judge the figure.
    let big = SynthOptions {
        width: 640,
        height: 480,
        exercises: vec![Exercise::ArmRaise],
        ..o.clone()
    };
    let s = SyntheticScene::new(&big).unwrap();
    let mut buf = FrameBuf::new(s.format());
    let n = s.frame_at_or_after(s.script.phases[1].start + 0.5 * s.script.phases[1].dur);
    s.render_frame(n, &mut buf).unwrap();
    let img = image::RgbImage::from_raw(640, 480, buf.rgb.clone()).unwrap();
    img.save(dir.join("big.png")).unwrap();
    // The walk-in and the turn.
    let o = SynthOptions {
        lead_in: 0.5,
        ..o.clone()
    };
    let s = SyntheticScene::new(&o).unwrap();
    let mut buf = FrameBuf::new(s.format());
    for (i, ph) in s.script.phases.iter().take(3).enumerate() {
        for k in 1..4 {
            let n = s.frame_at_or_after(ph.start + f64::from(k) * 0.25 * ph.dur);
            s.render_frame(n, &mut buf).unwrap();
            let img = image::RgbImage::from_raw(o.width, o.height, buf.rgb.clone()).unwrap();
            img.save(dir.join(format!("walk-{i}-{k}.png"))).unwrap();
        }
    }
}
