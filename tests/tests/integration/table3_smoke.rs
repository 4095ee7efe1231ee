//! Table 3 on the smoke preset: sim-push robot demos, one meta-training run per row (the
//! LSTM and contextual baselines, MIL with the linear and the temporal loss, MIL with
//! actions), each evaluated conditioned on a robot demo (`domain = "robot"`) with its
//! controls, then a second call that reuses every finished cell.

use daml_pipeline::{Condition, EpisodeResult};
use table3::{RunOptions, Table3Config};

#[test]
fn smoke_preset_measures_every_row_conditioned_on_a_robot_demo() {
    let out = tempfile::tempdir().unwrap();
    let config = Table3Config::preset("smoke").unwrap();
    let options = RunOptions {
        out: out.path().to_path_buf(),
        progress: false,
        jobs: 1,
    };
    let table = table3::run(&config, &options).unwrap();
    assert_eq!(table.cells.len(), config.rows.len());
    for row in &config.rows {
        let c = table.cell("sim-push", &row.key).expect("missing cell");
        assert_eq!(c.status, "measured", "{}", row.key);
        for condition in ["adapted", "unadapted", "shuffled", "oracle"] {
            assert!(
                c.controls[condition].counts.episodes > 0,
                "{}: {condition}",
                row.key
            );
        }
        assert_eq!(
            c.paper_percent.is_some(),
            row.key != "daml-bc",
            "{}",
            row.key
        );
        let eval = c.eval.as_ref().unwrap();
        assert_eq!(eval.config.domain, daml_data::Domain::Robot);
        // Every conditioned episode was conditioned on a robot demo by the expert.
        let dir = out.path().join(c.run_dir.as_ref().unwrap()).join("eval");
        let episodes: Vec<EpisodeResult> =
            serde_json::from_slice(&std::fs::read(dir.join("episodes.json")).unwrap()).unwrap();
        for e in &episodes {
            let expected = if e.condition == Condition::Unadapted {
                "none"
            } else {
                "pr2"
            };
            assert_eq!(e.demonstrator, expected, "{}: {e:?}", row.key);
            assert_eq!(e.steps, 100, "sim-push episodes are 100 steps");
        }
    }
    let md = std::fs::read_to_string(out.path().join("table3.md")).unwrap();
    assert_eq!(md, table.markdown());
    assert!(md.contains("| method | sim-push |"), "{md}");
    assert!(md.contains("(paper 80.6%)"), "{md}");
    // A second call reuses every cell.
    let again = table3::run(&config, &options).unwrap();
    assert_eq!(again, table);
}
