//! The pose-landmark network (issue 5): our own integer inference engine for
//! MediaPipe's BlazePose GHUM landmark model. [`kernels`] holds the integer
//! arithmetic of every op the model uses.

pub mod kernels;
