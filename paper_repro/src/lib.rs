//! The parts of the `paper_repro` binary that are not commands: the backend a command runs
//! on (`--backend`, [`backend`]), the one-line error printout ([`error_message`]) and the
//! printing on stdout ([`outln!`], [`output`]).
//!
//! They are a library so that their unit tests compile on their own. The binary has no test
//! harness (`test = false` in Cargo.toml): it would compile every command, and with them the
//! whole training stack, a second time. The commands are tested through the crates they call
//! (`daml-integration-tests` runs every table's smoke preset; CI runs `paper_repro all
//! --preset smoke`).

pub mod backend;
mod error;
pub mod output;

pub use error::error_message;
