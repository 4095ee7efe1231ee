//! A Table 1 row with a curriculum (`[[rows.stages]]`) on the smoke preset: each stage is a
//! run of its own that warm-starts from the one before, the row's run from the last stage,
//! and a second call reuses the finished cell.

use daml_core::WarmStartParts;
use table1::{RunOptions, Table1Config};

/// The smoke preset's pushing scene with one DAML temporal row: MIL with actions, then the
/// temporal loss on the robot demo's video passing its loss on, then the row on the human video.
fn config() -> Table1Config {
    let mut c = Table1Config::preset("smoke")
        .unwrap()
        .only_scenes(&["pushing".to_string()])
        .unwrap()
        .with_loss("temporal")
        .only_learner("daml")
        .unwrap();
    let stages: toml::Value = toml::from_str(
        r#"
stages = [
  { key = "mil", loss = "bc", train = { iterations = 2, sampler = { inner = "robot" } } },
  { key = "robot-video", passes = "policy_and_loss", train = { iterations = 2, sampler = { inner = "robot" } } },
]
"#,
    )
    .unwrap();
    c.rows[0].stages = stages["stages"].clone().try_into().unwrap();
    c
}

fn warm_start_of(run: &std::path::Path) -> serde_json::Value {
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("config.json")).unwrap()).unwrap();
    assert!(
        info["warm_start_sha256"].is_string(),
        "{}: no warm start recorded",
        run.display()
    );
    info["config"]["warm_start"].clone()
}

#[test]
fn a_row_trains_its_stages_in_order_and_starts_from_the_last() {
    let out = tempfile::tempdir().unwrap();
    let config = config();
    assert_eq!(config.rows.len(), 1);
    let options = RunOptions {
        out: out.path().to_path_buf(),
        progress: false,
        jobs: 1,
    };
    let table = table1::run(&config, &options).unwrap();
    let cell = table.cell("pushing", "daml-temporal").expect("the cell");
    assert_eq!(cell.status, "measured");
    let runs = out.path().join("runs");
    let (mil, video, row) = (
        runs.join("pushing__daml-temporal__mil"),
        runs.join("pushing__daml-temporal__robot-video"),
        runs.join("pushing__daml-temporal"),
    );
    for run in [&mil, &video, &row] {
        assert!(run.join("checkpoint.json").exists(), "{}", run.display());
    }
    // The first stage starts fresh; each later run names the run before it.
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(mil.join("config.json")).unwrap()).unwrap();
    assert!(info["config"].get("warm_start").is_none());
    assert_eq!(info["config"]["daml"]["loss"]["name"], "bc");
    let from_mil = warm_start_of(&video);
    assert!(
        from_mil["from"].as_str().unwrap().contains("__mil/"),
        "{from_mil}"
    );
    assert_eq!(from_mil["take"], serde_json::json!(WarmStartParts::Policy));
    let from_video = warm_start_of(&row);
    assert!(
        from_video["from"]
            .as_str()
            .unwrap()
            .contains("__robot-video/"),
        "{from_video}"
    );
    assert_eq!(
        from_video["take"],
        serde_json::json!(WarmStartParts::PolicyAndLoss)
    );
    // Only the row's run is evaluated.
    assert!(row.join("eval/summary.json").exists());
    assert!(!video.join("eval").exists());
    // A second call reuses the cell.
    let again = table1::run(&config, &options).unwrap();
    assert_eq!(again, table);
}
