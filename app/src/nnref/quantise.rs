//! Quantiser (placeholder module body filled below).
