//! The pose-landmark network (MediaPipe BlazePose GHUM lite, vendored in
//! `models/`) run by our own integer engine: the trained part detector of
//! DESIGN.md, feeding §2.2.1.
//!
//! - [`tflite`]: a bounds-checked reader of the TFLite flatbuffer, for
//!   exactly the nine operators the file uses.
//! - [`crop`]: the square person crop, resampled to 256×256 in integer
//!   arithmetic, and the map back to working pixels.
//!
//! The float reference interpreter that the integer engine is measured
//! against lives outside `pipeline/`, in `crate::nnref` (feature
//! `nn-reference`).
pub mod crop;
pub mod engine;
pub mod model;
pub mod tflite;

/// The vendored lite model, `models/pose_landmark_lite.tflite` (2,819,824
/// bytes). Compiled in so the board needs no file system to find it and a
/// build can never run with a mismatched file; its sha256 is checked by a
/// test.
pub const LITE_TFLITE: &[u8] = include_bytes!("../../../../models/pose_landmark_lite.tflite");

/// The quantised lite model, `models/pose_landmark_lite.kgq`, made from
/// [`LITE_TFLITE`] by `cargo run --release -p kinogram-sim --example
/// quantise_landmark` (see [`model`]). Compiled in like the float file.
pub const LITE_KGQ: &[u8] = include_bytes!("../../../../models/pose_landmark_lite.kgq");

/// The integer engine of the vendored lite model.
pub fn lite_engine() -> Result<engine::Engine, LoadError> {
    let m = model::QModel::from_bytes("models/pose_landmark_lite.kgq", LITE_KGQ)?;
    Ok(engine::Engine::new(m)?)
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
}

/// sha256 of [`LITE_TFLITE`], as given in `models/README.md`.
pub const LITE_SHA256: &str = "f17bfbecadb61c3be1baa8b8d851cc6619c870a87167b32848ad20db306b9d61";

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
