//! End-to-end tests of Kinogram live in `tests/`; this crate has no library code.
