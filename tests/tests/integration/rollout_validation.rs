//! Closed-loop validation during meta-training (`TrainConfig::rollouts`) on a tiny pushing
//! run: the rollouts run at the iterations they are due, over every validation object and
//! trial, `select_by = "rollouts"` keeps the model with the best closed-loop success and
//! `select_by = "rollout_margin"` the one with the best success above its shuffled control.

use daml_pipeline::{read_checkpoint, BestModel, MetricRecord, RolloutScore, TrainConfig};
use table1::{RunOptions, Table1Config, PRESETS};

/// The smoke preset's pushing DAML temporal cell, with `extra` added to its `[train]` table.
fn smoke_pushing(extra: &str) -> Table1Config {
    let smoke = PRESETS.iter().find(|p| p.0 == "smoke").unwrap().1;
    let train = "[train]\niterations = 3\nval_every = 2\n";
    assert!(smoke.contains(train));
    let text = smoke.replace(
        train,
        &format!("[train]\niterations = 5\nval_every = 2\n{extra}"),
    );
    let mut config = Table1Config::parse(&text, "smoke with closed-loop validation")
        .unwrap()
        .only_scenes(&["pushing".to_string()])
        .unwrap();
    config.rows.retain(|r| r.key == "daml-temporal");
    config
}

/// Trains the tiny pushing cell with closed-loop validation and model selection `rule`;
/// returns the closed-loop scores by iteration and the selected model.
fn select_with(rule: &str) -> (Vec<(u64, RolloutScore)>, BestModel) {
    let (tasks, trials) = (2usize, 1u32);
    let config = smoke_pushing(&format!(
        "select_by = \"{rule}\"\nrollouts = {{ every = 4, trials = {trials}, max_tasks = {tasks} }}\n"
    ));
    let out = tempfile::tempdir().unwrap();
    let table = table1::run(
        &config,
        &RunOptions {
            out: out.path().to_path_buf(),
            progress: false,
            jobs: 1,
        },
    )
    .unwrap();
    let cell = table.cell("pushing", "daml-temporal").unwrap();
    let run = out.path().join(cell.run_dir.as_ref().unwrap());
    let records: Vec<MetricRecord> = std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let validated: Vec<(u64, bool)> = records
        .iter()
        .filter(|r| r.split == "validation")
        .map(|r| (r.iteration, r.rollouts.is_some()))
        .collect();
    // Validation at 0, 2, 4 and the last iteration (5); closed loop at 4 (every) and 5 (last).
    assert_eq!(
        validated,
        [(0, false), (2, false), (4, true), (5, true)],
        "{records:?}"
    );
    let scores: Vec<(u64, RolloutScore)> = records
        .iter()
        .filter_map(|r| r.rollouts.map(|s| (r.iteration, s)))
        .inspect(|(_, s)| {
            assert_eq!(s.episodes, tasks * trials as usize, "{s:?}");
            for rate in [s.success_rate, s.shuffled_success_rate] {
                assert!((0.0..=1.0).contains(&rate), "{s:?}");
            }
        })
        .collect();
    let best = read_checkpoint(&run.join("best.json")).unwrap();
    let selected = best.best.unwrap();
    assert_eq!(best.iteration, selected.iteration);
    assert!(run.join("identification_curve.png").exists());
    (scores, selected)
}

/// The selected model's closed-loop score, as validation logged it.
fn score_of(scores: &[(u64, RolloutScore)], selected: &BestModel) -> RolloutScore {
    let found = scores.iter().find(|(it, _)| *it == selected.iteration);
    found
        .unwrap_or_else(|| panic!("{selected:?} not validated in closed loop: {scores:?}"))
        .1
}

#[test]
fn rollouts_are_validated_when_due_and_select_the_model() {
    let (scores, selected) = select_with("rollouts");
    // The selected model was validated in closed loop and scored the best there.
    let top = scores
        .iter()
        .map(|s| s.1.success_rate)
        .fold(f64::MIN, f64::max);
    assert_eq!(selected.rollout_success, Some(top), "{scores:?}");
    assert_eq!(score_of(&scores, &selected).success_rate, top, "{scores:?}");
}

#[test]
fn the_rollout_margin_selects_the_best_success_above_the_shuffled_control() {
    let (scores, selected) = select_with("rollout_margin");
    let margin = |s: &RolloutScore| s.success_rate - s.shuffled_success_rate;
    let top = scores.iter().map(|s| margin(&s.1)).fold(f64::MIN, f64::max);
    let score = score_of(&scores, &selected);
    assert_eq!(margin(&score), top, "{scores:?}");
    // Both rates are kept with the selected model.
    assert_eq!(selected.rollout_success, Some(score.success_rate));
    assert_eq!(
        selected.rollout_shuffled_success,
        Some(score.shuffled_success_rate)
    );
    assert_eq!(selected.rollout_margin(), Some(top));
}

#[test]
fn bad_rollout_settings_are_refused_with_the_field_named() {
    let parse = |text: &str| -> TrainConfig { toml::from_str(text).unwrap() };
    let err = |c: TrainConfig| c.validate().unwrap_err().to_string();
    let no_rollouts = parse("select_by = \"rollouts\"\n");
    assert!(err(no_rollouts).contains("rollouts.every"));
    let off_grid = parse("val_every = 100\nrollouts = { every = 150 }\n");
    assert!(err(off_grid).contains("multiple of val_every"));
    let no_trials = parse("rollouts = { every = 100, trials = 0 }\n");
    assert!(err(no_trials).contains("rollouts.trials"));
    assert!(toml::from_str::<TrainConfig>("rollouts = { every = 100, trails = 2 }\n").is_err());
    // Off by default, and then left out of the serialised config (cache keys unchanged).
    let default = TrainConfig::default();
    assert!(!serde_json::to_string(&default)
        .unwrap()
        .contains("rollouts"));
}
