//! `RunOptions::jobs`: the smoke preset's pushing cells run two at a time give bitwise the
//! results of a run one cell after another (same success counts, controls and exported
//! policies), in table order.

use table1::{RunOptions, Table1Config};

#[test]
fn two_jobs_give_the_sequential_results() {
    let config = Table1Config::preset("smoke")
        .unwrap()
        .only_scenes(&["pushing".to_string()])
        .unwrap();
    let run = |jobs: usize| {
        let out = tempfile::tempdir().unwrap();
        let options = RunOptions {
            out: out.path().to_path_buf(),
            progress: false,
            jobs,
        };
        (table1::run(&config, &options).unwrap(), out)
    };
    let (one, one_dir) = run(1);
    let (two, two_dir) = run(2);
    assert_eq!(one.cells.len(), config.rows.len());
    assert!(
        one.cells.len() >= 2,
        "at least two cells to run side by side"
    );
    let order = |t: &table1::Table1| t.cells.iter().map(|c| c.row.clone()).collect::<Vec<_>>();
    assert_eq!(order(&one), order(&two));
    for (a, b) in one.cells.iter().zip(&two.cells) {
        assert_eq!(a.status, "measured", "{}", a.row);
        assert_eq!(
            (a.counts, &a.controls),
            (b.counts, &b.controls),
            "{}",
            a.row
        );
        assert_eq!(a.fingerprint, b.fingerprint);
        let policy = |dir: &std::path::Path, c: &table1::CellResult| {
            std::fs::read(
                dir.join(c.run_dir.as_ref().unwrap())
                    .join("policy.safetensors"),
            )
            .unwrap()
        };
        assert_eq!(
            policy(one_dir.path(), a),
            policy(two_dir.path(), b),
            "{}: the exported policies differ",
            a.row
        );
    }
    assert_eq!(one.markdown(), two.markdown());
}
