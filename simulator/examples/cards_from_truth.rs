//! Cards of a clip folder with a `truth.json` (the shared real clips'
//! layout: `frames/` of JPEGs and `truth.json`), drawn from the truth's
//! joints and boundaries, to look at the depiction on real people before
//! association and trajectories run on them. The output stays on this
//! machine: those clips are not ours to publish, so no card of them is
//! committed.
//!
//! `cargo run --release -p kinogram-sim --example cards_from_truth -- CLIP_DIR OUT_DIR`

use std::path::PathBuf;

use kinogram_sim::cards::write_cards_from_truth;
use kinogram_sim::imagedir::ImageDirSource;
use kinogram_sim::run::parse_fps;
use kinogram_sim::truth::Truth;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let (Some(clip), Some(out)) = (args.next(), args.next()) else {
        anyhow::bail!("usage: cards_from_truth CLIP_DIR OUT_DIR");
    };
    let clip = PathBuf::from(clip);
    let truth = Truth::load(&clip.join("truth.json"))?;
    let fps = parse_fps(&format!("{}", truth.fps.round()))?;
    let mut src = ImageDirSource::open(&clip.join("frames"), fps)?;
    let n = write_cards_from_truth(&mut src, &truth, None, &PathBuf::from(&out), "time unknown")?;
    println!("{}: {n} files in {out}", clip.display());
    Ok(())
}
