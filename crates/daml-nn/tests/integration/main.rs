//! The integration tests of daml-nn, in one test binary: `cargo test` compiles and links
//! the burn-generic code they instantiate once for the package instead of once per file.
//! Each file here is a module, so a test is named `<file>::<test>`; one file's tests run
//! with `cargo test -p daml-nn --test integration feature_gate::`.
//!
//! The tests on `NdArray<f64>` are the other test binary, `tests/f64/main.rs`: burn 0.21
//! keeps one default float dtype per device per process (burn-backend's device settings
//! registry, set by the first backend that touches the device), and `NdArray<f32>` and
//! `NdArray<f64>` share `NdArrayDevice::Cpu`, so the two kinds of test cannot share a
//! process.

mod aux_poses;
mod feature_gate;
mod frozen_in_inner_step;
mod given_poses;
mod pose_attention;
mod pose_template;
mod support;
