//! The cross-crate integration tests, in one test binary: `cargo test` compiles and links
//! the burn-generic code they instantiate once for the package instead of once per file.
//! Each file here is a module, so a test is named `<file>::<test>`; one file's tests run
//! with `cargo test -p daml-integration-tests --test integration table1_smoke::`.

mod curriculum_table1;
mod eval_controls;
mod every_preset_starts;
mod experiment_configs;
mod loss_conformance;
mod parallel_cells;
mod rollout_validation;
mod sawyer_smoke;
mod table1_smoke;
mod table2_smoke;
mod table3_smoke;
mod training_runs;
mod user_learner_table1;
mod user_loss_table1;
