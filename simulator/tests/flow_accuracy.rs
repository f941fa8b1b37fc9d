//! Accuracy gates of the optical flow on the shared pairs with analytic
//! ground truth (`../shared/data/flow`, read in place, never copied):
//! mean end-point error over valid pixels. Skipped when the data is absent.
//! Run in release: `cargo test --release -p kinogram-sim --test flow_accuracy -- --nocapture`.

use std::path::PathBuf;

use kinogram::pipeline::flow::FlowParams;
use kinogram_sim::flowcmd::{dense_flow, load_luma, load_pair, read_flo};

fn data() -> PathBuf {
    kinogram_sim::shared_dir().join("data/flow")
}

/// `(all, foreground, background)` mean EPE; foreground = valid pixels with
/// non-zero true flow.
fn epe(name: &str) -> Option<(f64, f64, f64)> {
    let dir = data();
    if !dir.is_dir() {
        return None;
    }
    let p = |s: &str| dir.join(format!("{name}_{s}"));
    let (a, b) = load_pair(&p("a.png"), &p("b.png")).expect("pair loads");
    let (gw, gh, gt) = read_flo(&p("gt.flo")).expect("ground truth loads");
    let (vw, vh, valid) = load_luma(&p("valid.png")).expect("mask loads");
    assert_eq!((gw, gh, vw, vh), (a.0, a.1, a.0, a.1));
    let est = dense_flow(&a, &b, FlowParams::default());
    let mut sums = [(0.0f64, 0usize); 3];
    for k in 0..gw * gh {
        if valid[k] == 0 {
            continue;
        }
        let (u, v) = est[k].to_f32();
        let (tu, tv) = gt[k];
        let e = f64::from(u - tu).hypot(f64::from(v - tv));
        let part = if tu != 0.0 || tv != 0.0 { 1 } else { 2 };
        for s in [0, part] {
            sums[s].0 += e;
            sums[s].1 += 1;
        }
    }
    let mean = |s: (f64, usize)| if s.1 == 0 { 0.0 } else { s.0 / s.1 as f64 };
    Some((mean(sums[0]), mean(sums[1]), mean(sums[2])))
}

fn gate(name: &str, max: f64) {
    let Some((all, _, _)) = epe(name) else {
        eprintln!("{} absent", data().display());
        eprintln!(": skipping {name}");
        return;
    };
    println!("{name}: mean EPE {all:.3} px (gate {max})");
    assert!(all <= max, "{name}: mean EPE {all:.3} > {max}");
}

#[test]
fn translate_small() {
    gate("translate_small", 0.26);
}

#[test]
fn translate_large() {
    gate("translate_large", 0.11);
}

#[test]
fn affine() {
    gate("affine", 0.39);
}

#[test]
fn layer() {
    let Some((all, fg, bg)) = epe("layer") else {
        eprintln!("{} absent", data().display());
        eprintln!(": skipping layer");
        return;
    };
    println!("layer: mean EPE {all:.3} px, foreground {fg:.3} (gate 0.31), background {bg:.3} (gate 0.11)");
    assert!(fg <= 0.31, "layer foreground EPE {fg:.3} > 0.31");
    assert!(bg <= 0.11, "layer background EPE {bg:.3} > 0.11");
}

#[test]
fn data_is_where_the_test_expects_it_or_skipped() {
    // Documents the skip: nothing to assert without the data.
    let _ = data().is_dir();
}
