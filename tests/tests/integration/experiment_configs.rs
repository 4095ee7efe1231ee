//! The experiment configs kept in `docs/experiments/` still load: Table 1 preset files
//! (those with a `preset =` or an `extends =` line) parse and plan, through the reader
//! `paper_repro table1 --config` uses (which resolves `extends`), TrainConfig files parse
//! with the same reader `paper_repro train --config` uses. A config that no longer loads would make the
//! README's history commands fail.

use std::path::{Path, PathBuf};

use daml_pipeline::TrainConfig;
use table1::Table1Config;

fn configs() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/experiments");
    let mut out = Vec::new();
    let mut stack = vec![dir];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "toml") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn every_kept_experiment_config_loads() {
    let files = configs();
    assert!(files.len() >= 5, "found only {files:?}");
    for path in files {
        let text = std::fs::read_to_string(&path).unwrap();
        let origin = path.display().to_string();
        let preset_file = text.lines().any(|l| {
            let l = l.trim_start();
            l.starts_with("preset =") || l.starts_with("extends =")
        });
        if preset_file {
            if let Err(e) = Table1Config::from_file(&path) {
                panic!("{origin}: {e:#}");
            }
        } else if let Err(e) = daml_core::read_toml_config::<TrainConfig>(&path) {
            panic!("{origin}: {e}");
        }
    }
}
