//! Times the integer landmark engine on one frame (letterboxed whole to
//! 256×256), N inferences after one warm-up; prints `median_ms: X`. Used by
//! `bench/mediapipe_landmark.sh`.
//!
//! `cargo run --release -p kinogram-sim --example landmark_time FRAME N`

use std::time::Instant;

use kinogram::pipeline::image::Plane;
use kinogram::pipeline::nn::crop::{Crop, CROP};
use kinogram::pipeline::nn::lite_engine;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or_else(|| anyhow::anyhow!("usage: landmark_time FRAME N"))?;
    let n: usize = args.next().unwrap_or_else(|| "50".into()).parse()?;
    let img = image::open(&path)?.to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut plane = Plane::new(w, h, 3);
    plane.data_mut().copy_from_slice(img.as_raw());
    let mut engine = lite_engine()?;
    let mut rgb = vec![0u8; CROP * CROP * 3];
    Crop::letterbox(w, h).sample_mut(&plane, &mut rgb);
    engine.run(&rgb);
    let mut times = Vec::with_capacity(n);
    for _ in 0..n.max(1) {
        let t = Instant::now();
        engine.run(&rgb);
        times.push(t.elapsed().as_secs_f64() * 1000.0);
    }
    times.sort_by(f64::total_cmp);
    println!("median_ms: {:.3}", times[times.len() / 2]);
    eprintln!(
        "arena {} bytes, engine heap {} bytes",
        engine.arena_bytes(),
        engine.heap_bytes()
    );
    Ok(())
}
