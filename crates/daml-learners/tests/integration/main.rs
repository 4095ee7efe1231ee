//! The integration tests of daml-learners, in one test binary: `cargo test` compiles and links
//! the burn-generic code they instantiate once for the package instead of once per file.
//! Each file here is a module, so a test is named `<file>::<test>`; one file's tests run
//! with `cargo test -p daml-learners --test integration conformance::`.
//!
//! `gradcheck.rs` (on `NdArray<f64>`) is a test binary of its own: burn 0.21 keeps one
//! default float dtype per device per process (burn-backend's device settings registry,
//! set by the first backend that touches the device), and `NdArray<f32>` and
//! `NdArray<f64>` share `NdArrayDevice::Cpu`, so in one process with these `NdArray<f32>`
//! tests its tensors come back as `F32` (or theirs as `F64`).

mod support;

mod concurrent_backward;
mod config_errors;
mod conformance;
mod registry;
mod robot_demo;
mod synthetic;
mod which_object;
