//! Table 1 rows with a curriculum (`[[rows.stages]]`) on the smoke preset: each stage is a
//! run of its own that warm-starts from the one before, the row's run from the last stage, a
//! stage two rows share is trained once (here with two jobs at a time), and a second call
//! reuses the finished cells.

use std::path::{Path, PathBuf};

use daml_core::WarmStartParts;
use table1::{RunOptions, Table1Config};

/// The smoke preset's pushing scene with its two DAML rows (temporal and linear), each
/// with the same curriculum: MIL with actions (the same run for both rows), then the row's
/// loss on the robot demo's video passing that loss on, then the row on the human video.
fn config() -> Table1Config {
    let mut c = Table1Config::preset("smoke")
        .unwrap()
        .only_scenes(&["pushing".to_string()])
        .unwrap();
    c.rows.retain(|r| r.learner == "daml");
    let stages: toml::Value = toml::from_str(
        r#"
stages = [
  { key = "mil", loss = "bc", train = { iterations = 2, sampler = { inner = "robot" } } },
  { key = "robot-video", passes = "policy_and_loss", train = { iterations = 2, sampler = { inner = "robot" } } },
  { key = "placing-only", scenes = ["placing"], train = { iterations = 2 } },
]
"#,
    )
    .unwrap();
    for row in &mut c.rows {
        row.stages = stages["stages"].clone().try_into().unwrap();
    }
    c
}

fn config_json(run: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(run.join("config.json")).unwrap()).unwrap()
}

/// The warm start a run's config records (and that its source's hash was recorded).
fn warm_start_of(run: &Path) -> serde_json::Value {
    let info = config_json(run);
    assert!(
        info["warm_start_sha256"].is_string(),
        "{}: no warm start recorded",
        run.display()
    );
    info["config"]["warm_start"].clone()
}

/// The run folders under `runs` whose names start with `prefix`, sorted.
fn runs_named(runs: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(runs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with(prefix))
        .collect();
    found.sort();
    found
}

/// The run folder a warm start names.
fn source_of(warm: &serde_json::Value) -> PathBuf {
    Path::new(warm["from"].as_str().unwrap())
        .parent()
        .unwrap()
        .to_path_buf()
}

#[test]
fn rows_train_their_stages_in_order_share_a_common_stage_and_start_from_the_last() {
    let out = tempfile::tempdir().unwrap();
    let config = config();
    assert_eq!(config.rows.len(), 2);
    let options = RunOptions {
        out: out.path().to_path_buf(),
        progress: false,
        jobs: 2,
    };
    let table = table1::run(&config, &options).unwrap();
    let runs = out.path().join("runs");
    // One MIL stage for both rows; a robot-video stage per row (their losses differ); the
    // placing-only stage is not part of a pushing cell's curriculum.
    let mil = runs_named(&runs, "pushing__mil-");
    assert_eq!(mil.len(), 1, "{mil:?}");
    let mil = &mil[0];
    let videos = runs_named(&runs, "pushing__robot-video-");
    assert_eq!(videos.len(), 2, "{videos:?}");
    assert!(runs_named(&runs, "pushing__placing-only-").is_empty());
    let info = config_json(mil);
    assert!(info["config"].get("warm_start").is_none());
    assert_eq!(info["config"]["daml"]["loss"]["name"], "bc");
    for loss in ["temporal", "linear"] {
        let cell = table
            .cell("pushing", &format!("daml-{loss}"))
            .expect("the cell");
        assert_eq!(cell.status, "measured");
        let row = runs.join(format!("pushing__daml-{loss}"));
        let from_video = warm_start_of(&row);
        assert_eq!(
            from_video["take"],
            serde_json::json!(WarmStartParts::PolicyAndLoss)
        );
        let video = source_of(&from_video);
        assert!(videos.contains(&video), "{}", video.display());
        assert_eq!(config_json(&video)["config"]["daml"]["loss"]["name"], loss);
        let from_mil = warm_start_of(&video);
        assert_eq!(&source_of(&from_mil), mil);
        assert_eq!(from_mil["take"], serde_json::json!(WarmStartParts::Policy));
        // Only the row's run is evaluated.
        assert!(row.join("eval/summary.json").exists());
        assert!(!video.join("eval").exists());
    }
    assert!(!mil.join("eval").exists());
    // A second call reuses the cells.
    let again = table1::run(&config, &options).unwrap();
    assert_eq!(again, table);
}
