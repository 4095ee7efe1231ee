//! Table 2 on the smoke preset: other-room data, one meta-training run, its evaluation on the
//! seen and the two novel backgrounds (three cells of one run), then a second call that
//! reuses every finished cell.

use table2::{RunOptions, Table2Config, COLUMNS};

#[test]
fn smoke_preset_trains_once_and_evaluates_every_background() {
    let out = tempfile::tempdir().unwrap();
    let config = Table2Config::preset("smoke").unwrap();
    let options = RunOptions {
        out: out.path().to_path_buf(),
        progress: false,
        jobs: 1,
    };
    let table = table2::run(&config, &options).unwrap();
    assert_eq!(table.cells.len(), COLUMNS.len() * config.rows.len());
    let runs = std::fs::read_dir(out.path().join("runs")).unwrap().count();
    assert_eq!(runs, config.rows.len(), "one training run per row");
    for row in &config.rows {
        for (column, background) in COLUMNS.iter().zip(["seen", "novel-1", "novel-2"]) {
            let c = table.cell(column, &row.key).expect("missing cell");
            assert_eq!(c.status, "measured", "{column}/{}", row.key);
            assert_eq!(c.run_dir.as_deref(), Some("runs/pushing__daml-temporal"));
            for condition in ["adapted", "unadapted", "shuffled", "oracle"] {
                assert!(
                    c.controls[condition].counts.episodes > 0,
                    "{column}: {condition}"
                );
            }
            let eval = c.eval.as_ref().unwrap();
            assert_eq!(
                serde_json::to_value(eval.config.background).unwrap(),
                background
            );
            let dir = out
                .path()
                .join(c.run_dir.as_ref().unwrap())
                .join(format!("eval-{column}"));
            assert!(dir.join("summary.json").exists(), "{column}");
            assert!(c.paper_percent.is_some());
        }
    }
    let md = std::fs::read_to_string(out.path().join("table2.md")).unwrap();
    assert_eq!(md, table.markdown());
    assert!(
        md.contains("| method | seen bg | novel bg 1 | novel bg 2 |"),
        "{md}"
    );
    assert!(
        md.contains("(paper: 1 task identification, 5 control)"),
        "{md}"
    );
    // A second call reuses every cell.
    let again = table2::run(&config, &options).unwrap();
    assert_eq!(again, table);
}
