//! The pose-landmark network (MediaPipe BlazePose GHUM lite, vendored in
//! `models/`) run by our own integer engine: the trained part detector of
//! DESIGN.md, feeding §2.2.1.
//!
//! - [`tflite`]: a bounds-checked reader of the TFLite flatbuffer, for
//!   exactly the nine operators the file uses.
//! - [`crop`]: the square person crop, resampled to 256×256 in integer
//!   arithmetic, and the map back to working pixels.
//! - [`worker`]: the part detector on a second core, overlapping the
//!   recorder's other per-frame stages.
//! - [`model`]: the quantised model format (`models/pose_landmark_lite.kgq`,
//!   compiled in as [`LITE_KGQ`]); [`engine`]: the integer interpreter.
//!
//! Choices. The float reference interpreter and the quantiser live outside
//! `pipeline/`, in `crate::nnref` (feature `nn-reference`, off by default;
//! the simulator's tests and examples turn it on). The board loads the
//! quantised model directly rather than quantising the TFLite file at
//! start-up: calibration needs float runs over real frames, which belong
//! off the board, and the loaded format is all integers. Only the operators
//! the 195 landmark values (`Identity`, 39 × x, y, z, visibility, presence
//! in crop pixels and logits) and the pose flag (`Identity_1`) need are
//! kept; the segmentation and heatmap decoders are pruned. Activations are
//! `i16` (not `i8`) because the regression heads resolve sub-pixel
//! positions. Weights are 12-bit per output channel (16-bit in the blocks
//! below 8×8 and the heads): the kernels widen every weight to `i16` for
//! their `i16 × i16` dot products anyway, so 12 bits cost no time over 8,
//! and 8-bit weights were what moved the landmarks (see below).
//!
//! Measured (machine under load average ≈ 9 on 2 cores, so times are
//! inflated; ratios come from one run of `LM_BASE=<main's landmark_time>
//! LM_CRITERION=1 bench/mediapipe_landmark.sh 30 5`):
//! - with the 12-bit weights, at load average ≈ 9 (`LM_BASE=<the 8-bit
//!   build> bench/mediapipe_landmark.sh 20 5`): 233 ms against MediaPipe
//!   lite's 106 ms, ratio 2.21 (the 8-bit build 2.07 in the same rounds;
//!   wall-clock medians at that load are mostly waiting for a core). Sum
//!   of per-operator bests of 15 (`LM_KGQ=<old .kgq> cargo bench --bench
//!   landmark` against the vendored model, same binary): 28.4 ms against
//!   27.6 ms for the 8-bit model before the weight-sum cap of
//!   `nnref::quantise::NARROW_ABS_SUM`, which brought the two slow
//!   576-input layers back to the 8-bit model's time. The speed gate
//!   (≤ 1.5×) is not met;
//! - with the lane-form requantisation of [`kernels`] (same bits on all
//!   768 frames of the shared clips and in every operator's output), at
//!   load average ≈ 7 (`LM_BASE=<main's landmark_time> LM_CRITERION=1
//!   bench/mediapipe_landmark.sh 30 5`): 94.9 ms against MediaPipe lite's
//!   55.3 ms, ratio 1.72, where the build before it took 118.5 ms (2.14×)
//!   in the same rounds; sum of per-operator bests 40.8 → 27.6 ms (1.48×;
//!   table in [`engine`]). The least loaded round gave 51.0 against
//!   31.3 ms (1.63). The speed gate (≤ 1.5×) is still not met;
//! - with the convolutions through `wide`'s `i16x8::dot` (`pmaddwd` on
//!   SSE2, `smull` + pairwise add on aarch64; same bits), two side-by-side
//!   runs of the same command: 41.5 ms against MediaPipe lite's 31.1 ms
//!   (**1.33×**, load ≈ 5.5; the build before it 57.2 ms, 1.84×) and
//!   73.4 against 56.2 ms (**1.31×**, load ≈ 7.2; before 96.6 ms, 1.72×).
//!   The speed gate (≤ 1.5×) is met;
//! - one inference 47.3 ms against MediaPipe lite's 28.0 ms in the same
//!   rounds: ratio 1.69 (gate 1.5, not met); the engine before the
//!   [`kernels`] were wired in took 131.9 ms in those rounds (4.70×), so
//!   2.8× faster, same output bits. Criterion median in that run 60.1 ms;
//!   per-op profile in [`engine`];
//! - side by side again after the full model was added (`bench/mediapipe_landmark.sh
//!   30 5`, load ≈ 1.3): 20.6 ms against MediaPipe lite's 16.3 ms, **1.26×**;
//! - the full network ([`Net::Full`]): arena 3,087,888 bytes, engine heap
//!   9,414,028 bytes, model file 5,954,634 bytes; int vs float over the
//!   768 frames, letterboxed, 0.861 px mean (worst frame 6.79), visibility
//!   agreement 98.76 %;
//! - arena 1,971,472 bytes; engine heap (arena + the kernels' packed,
//!   `i16` weights) 4.7 MB; model file 2,474,631 bytes (`cargo run
//!   --release -p kinogram-sim --example landmark_time FRAME 10` prints
//!   both);
//! - int vs float over the 768 frames of the shared clips, letterboxed:
//!   mean 0.405 px in 256-px crop space (worst frame 2.89), visibility
//!   agreement 99.61 % (jumping_jacks_a 0.25, taiji_hybrik 0.34,
//!   bicep_curl 0.44, jhmdb 0.92, davis 0.71 px; `cargo test --release -p
//!   kinogram-sim --test landmark_engine -- --ignored --nocapture`): the
//!   gate is 1.5 px / 98 %. With 8-bit weights it was 3.37 px and 96.5 %.
//!   Where that came from (`nn_int_error` example, every 16th frame):
//!   the float net with only its weights rounded to 8 bits per channel
//!   was already 3.32 px from float, the integer engine with the same
//!   weights 3.35 px, so neither the activations, the requantisation nor
//!   ADD / RESIZE added to it; rounding the weights to 9, 10 or 12 bits
//!   gives 1.97, 0.77 and 0.21 px, depthwise weights alone at 16 bits
//!   3.12 px, the full convs alone 1.14 px (the 1×1 convs are the
//!   sensitive ones). The 0.2 px left beyond the weights is activation
//!   rounding spread over the layers;
//! - float lite, letterboxed whole frame, PCK@0.2 vs the truth: 0.997
//!   jumping_jacks_a, 0.725 taiji_hybrik, 0.970 bicep_curl (agreement with
//!   MediaPipe heavy), 0.392 jhmdb_catch_goalkeeping (accuracy, human
//!   labels), 0.500 davis_dance-twirl.
pub mod crop;
pub mod engine;
pub mod kernels;
pub mod model;
pub mod tflite;
pub mod worker;

/// The vendored lite model, `models/pose_landmark_lite.tflite` (2,819,824
/// bytes). Compiled in so the board needs no file system to find it and a
/// build can never run with a mismatched file; its sha256 is checked by a
/// test.
pub const LITE_TFLITE: &[u8] = include_bytes!("../../../../models/pose_landmark_lite.tflite");

/// The quantised lite model, `models/pose_landmark_lite.kgq`, made from
/// [`LITE_TFLITE`] by `cargo run --release -p kinogram-sim --example
/// quantise_landmark` (see [`model`]). Compiled in like the float file.
pub const LITE_KGQ: &[u8] = include_bytes!("../../../../models/pose_landmark_lite.kgq");

/// The vendored full model, `models/pose_landmark_full.tflite` (6,440,512
/// bytes): the same topology as lite with more channels; compiled in for
/// the same reasons.
pub const FULL_TFLITE: &[u8] = include_bytes!("../../../../models/pose_landmark_full.tflite");

/// The quantised full model, `models/pose_landmark_full.kgq` (`cargo run
/// --release -p kinogram-sim --example quantise_landmark -- --model full`).
pub const FULL_KGQ: &[u8] = include_bytes!("../../../../models/pose_landmark_full.kgq");

/// Which of the vendored landmark networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Net {
    /// BlazePose GHUM lite: the default, about half the time of full.
    #[default]
    Lite,
    /// BlazePose GHUM full.
    Full,
}

impl Net {
    /// The vendored float TFLite file and its name.
    pub fn tflite(self) -> (&'static str, &'static [u8]) {
        match self {
            Self::Lite => ("models/pose_landmark_lite.tflite", LITE_TFLITE),
            Self::Full => ("models/pose_landmark_full.tflite", FULL_TFLITE),
        }
    }

    /// The quantised model and its name.
    pub fn kgq(self) -> (&'static str, &'static [u8]) {
        match self {
            Self::Lite => ("models/pose_landmark_lite.kgq", LITE_KGQ),
            Self::Full => ("models/pose_landmark_full.kgq", FULL_KGQ),
        }
    }

    /// Length of the quantised model in bytes, as given in
    /// `models/README.md`.
    pub fn kgq_len(self) -> usize {
        match self {
            Self::Lite => 2_474_631,
            Self::Full => 5_954_634,
        }
    }

    /// sha256 of the quantised model, as given in `models/README.md`.
    pub fn kgq_sha256(self) -> &'static str {
        match self {
            Self::Lite => "d431abc766b9f0eba3ddaa050c60831e99bdefbd036d7dbd8b52151b3b772530",
            Self::Full => "9e899c2f04e2bbce59476ee48e473e0d8a761c6c18c842095f51247713e4c1c3",
        }
    }

    /// The integer engine of this network, its bytes checked against
    /// [`Net::kgq_len`] and [`Net::kgq_sha256`] first.
    pub fn engine(self) -> Result<engine::Engine, LoadError> {
        let (name, bytes) = self.kgq();
        checked_engine(name, bytes, self.kgq_len(), self.kgq_sha256())
    }
}

/// The integer engine of the quantised model `bytes` (from `file`), which
/// must be `len` bytes long and hash to `sha256` (lower-case hex): a
/// flipped weight passes every structural check, so the checksum is what
/// catches it; a cut file is named with the offset where it ends.
pub fn checked_engine(
    file: &str,
    bytes: &[u8],
    len: usize,
    sha256: &str,
) -> Result<engine::Engine, LoadError> {
    use sha2::{Digest, Sha256};
    use std::fmt::Write as _;
    if bytes.len() != len {
        return Err(LoadError::Length {
            file: file.to_string(),
            len: bytes.len(),
            expected: len,
        });
    }
    let mut found = String::with_capacity(64);
    for b in Sha256::digest(bytes) {
        let _ = write!(found, "{b:02x}");
    }
    if found != sha256 {
        return Err(LoadError::Checksum {
            file: file.to_string(),
            found,
            expected: sha256.to_string(),
        });
    }
    let m = model::QModel::from_bytes(file, bytes)?;
    Ok(engine::Engine::new(m)?)
}

/// The integer engine of the vendored lite model.
pub fn lite_engine() -> Result<engine::Engine, LoadError> {
    Net::Lite.engine()
}

/// Why a quantised model did not load.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LoadError {
    /// The bytes are not a quantised model.
    #[error(transparent)]
    Format(#[from] model::QModelError),
    /// The model is inconsistent.
    #[error(transparent)]
    Engine(#[from] engine::EngineError),
    /// The file is cut short (or runs on).
    #[error("{file}: {len} bytes where the model has {expected}: it ends at byte offset {len}")]
    Length {
        /// The model file.
        file: String,
        /// Its length.
        len: usize,
        /// The model's length.
        expected: usize,
    },
    /// The bytes are not the model they claim to be.
    #[error("{file}: sha256 {found} does not match the expected {expected}")]
    Checksum {
        /// The model file.
        file: String,
        /// sha256 of the bytes.
        found: String,
        /// sha256 the model must have.
        expected: String,
    },
}

/// sha256 of [`LITE_TFLITE`], as given in `models/README.md`.
pub const LITE_SHA256: &str = "f17bfbecadb61c3be1baa8b8d851cc6619c870a87167b32848ad20db306b9d61";

/// sha256 of [`FULL_TFLITE`], as given in `models/README.md` (the same file
/// ships in the `mediapipe==0.10.21` wheel).
pub const FULL_SHA256: &str = "e9a5c5cb17f736fafd4c2ec1da3b3d331d6edbe8a0d32395855aeb2cdfd64b9f";

#[cfg(test)]
mod tests {
    use super::tflite::{Graph, OpKind};
    use super::*;
    use sha2::{Digest, Sha256};

    fn hex(b: &[u8]) -> String {
        b.iter().map(|v| format!("{v:02x}")).collect()
    }

    #[test]
    fn vendored_model_matches_its_sha256() {
        assert_eq!(LITE_TFLITE.len(), 2_819_824);
        assert_eq!(hex(&Sha256::digest(LITE_TFLITE)), LITE_SHA256);
        assert_eq!(FULL_TFLITE.len(), 6_440_512);
        assert_eq!(hex(&Sha256::digest(FULL_TFLITE)), FULL_SHA256);
    }

    #[test]
    fn reader_finds_the_landmark_graph() {
        let g = Graph::parse("lite", LITE_TFLITE).expect("parse");
        let lm = g.tensor_named("Identity").expect("landmarks");
        assert_eq!(g.tensors[lm].shape, [1, 195]);
        let flag = g.tensor_named("Identity_1").expect("pose flag");
        assert_eq!(g.tensors[flag].shape, [1, 1]);
        assert_eq!(g.tensors[g.inputs[0]].shape, [1, 256, 256, 3]);
        let ops = g.ops_for(&[lm, flag]);
        assert!(ops.len() < g.ops.len(), "the decoders are pruned");
        let convs = ops
            .iter()
            .filter(|&&i| matches!(g.ops[i].kind, OpKind::Conv2d { .. }))
            .count();
        assert!(convs > 30);
    }

    #[test]
    fn quantised_model_loads_and_rejects_damage() {
        let e = lite_engine().expect("vendored quantised model");
        assert!(e.arena_bytes() > 256 * 256 * 3 * 2);
        for cut in [0, 10, LITE_KGQ.len() / 2, LITE_KGQ.len() - 1] {
            let r = model::QModel::from_bytes("m.kgq", &LITE_KGQ[..cut]);
            assert!(r.is_err(), "cut at {cut}");
            assert!(r.expect_err("cut").to_string().contains("m.kgq"));
        }
        let mut m = model::QModel::from_bytes("m", LITE_KGQ).expect("model");
        if let Some(model::QOp::Conv(c)) = m.ops.first_mut() {
            c.bias.pop();
        }
        assert!(engine::Engine::new(m).is_err());
    }

    #[test]
    fn engine_is_deterministic_and_flat_frames_have_no_person() {
        let mut e = lite_engine().expect("model");
        let mut rgb = vec![0u8; 256 * 256 * 3];
        for (i, v) in rgb.iter_mut().enumerate() {
            *v = u8::try_from(i * 31 % 253).expect("< 253");
        }
        e.run(&rgb);
        let a: Vec<i32> = e.landmarks().to_vec();
        e.run(&rgb);
        assert_eq!(a, e.landmarks());
        e.run(&vec![128u8; 256 * 256 * 3]);
        assert!(engine::sigmoid_q15(e.pose_flag()) < 16384);
    }

    /// FNV-1a of the landmark and pose-flag outputs on a fixed
    /// pseudo-random crop.
    fn output_hash(e: &engine::Engine) -> u64 {
        let mut h = 0xcbf2_9ce4_8422_2325_u64;
        for v in e.landmarks().iter().chain([e.pose_flag()].iter()) {
            for b in v.to_le_bytes() {
                h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
        }
        h
    }

    /// The pseudo-random crop of the `landmark` bench.
    pub(crate) fn noise_crop() -> Vec<u8> {
        let mut rgb = vec![0u8; 256 * 256 * 3];
        let mut s = 0x9e37_79b9_u32;
        for v in &mut rgb {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            *v = s.to_le_bytes()[0];
        }
        rgb
    }

    #[test]
    fn engine_output_is_pinned() {
        // The engine is all integer: the same bits on every platform and
        // build profile. This hash was taken on x86-64; CI on another
        // architecture (or a kernel change that alters a rounding) fails
        // here. Regenerating the model changes it.
        for (net, golden) in [(Net::Lite, GOLDEN), (Net::Full, GOLDEN_FULL)] {
            let mut e = net.engine().expect("model");
            e.run(&noise_crop());
            assert_eq!(output_hash(&e), golden, "{net:?} {:?}", &e.landmarks()[..6]);
        }
    }

    /// Taken with the 12-bit-weight model (`models/README.md` sha256).
    const GOLDEN: u64 = 13_087_665_578_951_118_383;
    /// Taken with the full model of `models/README.md`.
    const GOLDEN_FULL: u64 = 10_384_908_202_949_510_522;

    #[test]
    fn a_model_with_the_wrong_sha256_is_refused() {
        let mut bytes = LITE_KGQ.to_vec();
        let at = bytes.len() / 2;
        bytes[at] ^= 1;
        // The flipped byte lies in the weights: the structure still loads.
        assert!(model::QModel::from_bytes("m.kgq", &bytes).is_ok());
        let (len, sha) = (Net::Lite.kgq_len(), Net::Lite.kgq_sha256());
        let e = checked_engine("m.kgq", &bytes, len, sha).expect_err("sha256");
        let msg = e.to_string();
        assert!(msg.contains("m.kgq") && msg.contains("sha256"), "{msg}");
        assert!(checked_engine("m.kgq", LITE_KGQ, len, sha).is_ok());
    }

    #[test]
    fn a_cut_model_names_file_and_offset() {
        let (len, sha) = (Net::Lite.kgq_len(), Net::Lite.kgq_sha256());
        let e = checked_engine("m.kgq", &LITE_KGQ[..1000], len, sha).expect_err("cut");
        let msg = e.to_string();
        assert!(
            msg.contains("m.kgq") && msg.contains("byte offset 1000"),
            "{msg}"
        );
        for net in [Net::Lite, Net::Full] {
            assert_eq!(net.kgq().1.len(), net.kgq_len(), "{net:?}");
        }
    }

    #[test]
    fn truncated_model_names_file_and_offset() {
        for cut in [
            0,
            7,
            100,
            5_000,
            LITE_TFLITE.len() / 2,
            LITE_TFLITE.len() - 1,
        ] {
            let e = Graph::parse("lite.tflite", &LITE_TFLITE[..cut]).expect_err("truncated");
            let msg = e.to_string();
            assert!(msg.contains("lite.tflite"), "{msg}");
            assert!(msg.contains("byte offset"), "{msg}");
        }
    }

    #[test]
    fn flipped_bytes_never_panic() {
        // Flip bytes all over the header, vtables and offsets: every result
        // is either a graph or an error, never a panic.
        let mut bytes = LITE_TFLITE.to_vec();
        let mut errors = 0;
        let mut seed = 0x2545_f491_u32;
        for _ in 0..400 {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            // Most of the structure sits in the first and last few kB.
            let span = if seed & 1 == 0 { 4096 } else { bytes.len() };
            let at = (seed as usize >> 1) % span;
            let at = if seed & 2 == 0 {
                at
            } else {
                bytes.len() - 1 - at
            };
            let old = bytes[at];
            bytes[at] ^= 0xff;
            if Graph::parse("lite.tflite", &bytes).is_err() {
                errors += 1;
            }
            bytes[at] = old;
        }
        assert!(errors > 0, "some flips must be detected");
        let mut bad = LITE_TFLITE.to_vec();
        bad[4] = b'X';
        let e = Graph::parse("x.tflite", &bad).expect_err("identifier");
        assert_eq!(e.offset, 4);
    }
}
