//! The integration tests of daml-sim, in one test binary: `cargo test` compiles and links
//! the burn-generic code they instantiate once for the package instead of once per file.
//! Each file here is a module, so a test is named `<file>::<test>`; one file's tests run
//! with `cargo test -p daml-sim --test integration scenes::`.

mod common;

mod conformance;
mod objects;
mod pose_control;
mod scenes;
