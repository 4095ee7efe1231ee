//! The integration tests of daml-nn on `NdArray<f64>`, in one test binary beside
//! `tests/integration/main.rs` (those on `NdArray<f32>`): burn 0.21 keeps one default float
//! dtype per device per process (burn-backend's device settings registry, set by the first
//! backend that touches the device), and `NdArray<f32>` and `NdArray<f64>` share
//! `NdArrayDevice::Cpu`, so the two kinds of test cannot share a process. Each file here is
//! a module, so a test is named `<file>::<test>`; one file's tests run with
//! `cargo test -p daml-nn --test f64 frame_stats::`.

mod frame_stats;
mod patch_fallback;
