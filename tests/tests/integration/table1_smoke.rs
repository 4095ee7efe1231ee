//! The whole pipeline on the smoke preset: data generation, meta-training and closed-loop
//! evaluation for every cell of Table 1 (DAML with both losses, contextual and DA-LSTM, each
//! with its controls), then a second call that reuses every finished cell.

use std::time::Instant;

use table1::{RunOptions, Table1Config, SCENES};

#[test]
fn smoke_preset_fills_every_cell_and_resumes() {
    let out = tempfile::tempdir().unwrap();
    let config = Table1Config::preset("smoke").unwrap();
    let options = RunOptions {
        out: out.path().to_path_buf(),
        progress: false,
        jobs: 1,
    };
    let table = table1::run(&config, &options).unwrap();
    assert_eq!(table.cells.len(), SCENES.len() * config.rows.len());
    for scene in SCENES {
        for row in &config.rows {
            let c = table.cell(scene, &row.key).expect("missing cell");
            // Every row is measured, the baselines included, with the same controls.
            assert_eq!(c.status, "measured", "{scene}/{}", row.key);
            for condition in ["adapted", "unadapted", "shuffled", "oracle"] {
                let k = &c.controls[condition];
                assert!(k.counts.episodes > 0, "{scene}/{}: {condition}", row.key);
            }
            let n = c.counts.expect("counts");
            assert!(n.episodes > 0);
            assert_eq!(
                n.episodes,
                n.success + n.misidentified_task + n.control_failure
            );
            let p = c.success_percent.unwrap();
            assert!((0.0..=100.0).contains(&p));
            let run = out.path().join(c.run_dir.as_ref().unwrap());
            for f in [
                "best.json",
                "learning_curve.png",
                "policy.safetensors",
                "eval/summary.json",
            ] {
                assert!(run.join(f).exists(), "{scene}/{}: {f} missing", row.key);
            }
            // The recorded rollout decodes as a demo file, beside its GIF.
            let mcap: Vec<_> = std::fs::read_dir(run.join("eval"))
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .collect();
            assert_eq!(mcap.len(), 1, "{scene}/{}", row.key);
            let demo = daml_data::read_demo_file(&mcap[0]).unwrap();
            assert!(demo.header.robot_demo && demo.header.frames > 0);
            assert!(mcap[0].with_extension("gif").exists());
            assert!(c.paper_percent.is_some());
        }
    }
    let md = std::fs::read_to_string(out.path().join("table1.md")).unwrap();
    assert_eq!(md, table.markdown());
    assert!(!md.contains("not yet implemented"), "{md}");
    assert!(out.path().join("table1.json").exists());
    // A second run reuses every finished cell.
    let clock = Instant::now();
    let again = table1::run(&config, &options).unwrap();
    assert_eq!(again, table);
    assert!(clock.elapsed().as_secs() < 30);
}
