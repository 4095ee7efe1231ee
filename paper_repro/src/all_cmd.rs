//! `paper_repro all`: every table of the paper, one after another, from one preset name.
//!
//! Each table runs exactly as its own command would (`paper_repro table1 --preset P --out
//! OUT/table1`, ...), so its caches are shared with those commands and a killed `all`
//! continues where it stopped. Every table's preset is resolved and planned before the
//! first one starts, so a preset one table lacks is an error before hours of training, not
//! after. The tables' markdown is gathered in `OUT/all.md` (written atomically when the
//! last one is done).
//!
//! Adding a table is one line in [`TABLES`]. That every table ships the presets `all` is
//! run with (`smoke`, `cpu`, `paper`) is tested in `daml-integration-tests`
//! (`every_preset_starts.rs`).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use daml_runner::{Experiment, ExperimentConfig};

use crate::run_cmd::{table_markdown, TableArgs};
use paper_repro::backend::BackendKind;

/// Arguments of `paper_repro all`.
#[derive(Debug, Args)]
pub struct AllArgs {
    /// Preset of every table: smoke (tiny sizes, a few minutes in all), cpu (the CPU
    /// reproduction, hours), paper (the paper's sizes).
    #[arg(long, default_value = "cpu")]
    preset: String,
    /// Output folder (default out/all-<preset>); table T goes to OUT/T, and an earlier run
    /// there is continued.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Backend: ndarray (CPU) or wgpu (GPU; needs a build with `--features wgpu`).
    #[arg(long, value_enum, default_value = "ndarray")]
    backend: BackendKind,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Cells of a table run at the same time, each on one thread (as `table1 --jobs`).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..))]
    jobs: u16,
}

/// One table of `all`: its id, a check that the preset resolves and plans, and the run.
struct TableEntry {
    id: &'static str,
    name: &'static str,
    check: fn(&str) -> anyhow::Result<()>,
    run: fn(TableArgs) -> anyhow::Result<String>,
}

impl TableEntry {
    const fn of<E: Experiment>() -> TableEntry {
        TableEntry {
            id: E::ID,
            name: E::NAME,
            check: check_preset::<E>,
            run: table_markdown::<E>,
        }
    }
}

/// Every table of the paper, in the paper's order.
const TABLES: &[TableEntry] = &[
    TableEntry::of::<table1::Table1Experiment>(),
    TableEntry::of::<table2::Table2Experiment>(),
    TableEntry::of::<sawyer::SawyerExperiment>(),
    TableEntry::of::<table3::Table3Experiment>(),
];

fn check_preset<E: Experiment>(preset: &str) -> anyhow::Result<()> {
    let config = ExperimentConfig::<E>::preset(preset)?;
    config.plan(preset)?;
    Ok(())
}

/// Runs `paper_repro all`.
pub fn run_all(a: AllArgs) -> anyhow::Result<()> {
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/all-{}", a.preset)));
    for t in TABLES {
        (t.check)(&a.preset).with_context(|| format!("{}: preset '{}'", t.id, a.preset))?;
    }
    let mut summary = format!(
        "# Every table of the paper, preset `{}`\n\nEach table's folder under {} has its JSON, curves and rollouts.\n",
        a.preset,
        out.display()
    );
    for (i, t) in TABLES.iter().enumerate() {
        eprintln!("== {} ({} of {})", t.name, i + 1, TABLES.len());
        let args = TableArgs::for_all(&a.preset, out.join(t.id), a.backend, a.quiet, a.jobs);
        let markdown = (t.run)(args).with_context(|| format!("{} (preset {})", t.id, a.preset))?;
        summary.push_str(&format!("\n## {}\n\n{markdown}\n", t.name));
    }
    write_summary(&out.join("all.md"), &summary)?;
    paper_repro::outln!("all tables: {}", out.join("all.md").display());
    Ok(())
}

fn write_summary(path: &Path, text: &str) -> anyhow::Result<()> {
    daml_data::hash::write_atomic(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}
