//! The Sawyer experiment on the smoke preset: kinesthetic Sawyer data, one meta-training run
//! with the HSV augmentation and the final-pose head, its evaluation of the pose actions under
//! the appendix's protocol with the controls, then a second call that reuses the cell.

use daml_data::Manifest;
use sawyer::{RunOptions, SawyerConfig};

#[test]
fn smoke_preset_trains_and_evaluates_the_sawyer_cell() {
    let out = tempfile::tempdir().unwrap();
    let config = SawyerConfig::preset("smoke").unwrap();
    let options = RunOptions {
        out: out.path().to_path_buf(),
        progress: false,
        jobs: 1,
    };
    let table = sawyer::run(&config, &options).unwrap();
    assert_eq!(table.cells.len(), config.rows.len());
    let c = table
        .cell("placing", "daml-temporal")
        .expect("missing cell");
    assert_eq!(c.status, "measured");
    assert_eq!(c.run_dir.as_deref(), Some("runs/placing__daml-temporal"));
    assert_eq!(c.paper_percent, Some(77.8));
    for condition in ["adapted", "unadapted", "shuffled", "oracle"] {
        assert!(c.controls[condition].counts.episodes > 0, "{condition}");
    }
    let eval = c.eval.as_ref().unwrap();
    assert_eq!(eval.robot, "sawyer");
    assert_eq!(eval.scene, "placing");
    // The dataset is the Sawyer's: kinesthetic robot demos with 9-D pose actions.
    let data = std::fs::read_dir(out.path().join("data"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let manifest = Manifest::read(&data).unwrap();
    assert_eq!(manifest.robot, "sawyer");
    // Every episode of the protocol ran to the end of the placing episode (40 steps), and
    // the episodes' actions were twists the world took.
    let episodes: Vec<serde_json::Value> = serde_json::from_slice(
        &std::fs::read(
            out.path()
                .join("runs/placing__daml-temporal/eval/episodes.json"),
        )
        .unwrap(),
    )
    .unwrap();
    assert!(!episodes.is_empty());
    assert!(episodes.iter().all(|e| e["steps"] == 40), "{episodes:?}");
    let md = std::fs::read_to_string(out.path().join("sawyer.md")).unwrap();
    assert_eq!(md, table.markdown());
    assert!(md.contains("77.8"), "{md}");
    // A second call reuses the cell.
    let again = sawyer::run(&config, &options).unwrap();
    assert_eq!(again, table);
}
