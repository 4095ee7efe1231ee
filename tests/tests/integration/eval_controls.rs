//! The evaluation's controls on a tiny pushing run: every condition is evaluated on every
//! task and trial from the same placements, and switching the controls off leaves the adapted
//! episodes unchanged.

use std::collections::{BTreeMap, BTreeSet};

use daml_pipeline::{evaluate, Condition, EpisodeResult, EvalSummary};
use table1::{RunOptions, Table1Config, PRESETS};

#[test]
fn smoke_eval_writes_every_condition_with_paired_seeds() {
    let (tasks, trials) = (2usize, 2u32);
    // The smoke preset with two tasks of two trials each.
    let smoke = PRESETS.iter().find(|p| p.0 == "smoke").unwrap().1;
    assert!(smoke.contains("trials = 1\nmax_tasks = 1\n"));
    let text = smoke.replace(
        "trials = 1\nmax_tasks = 1\n",
        &format!("trials = {trials}\nmax_tasks = {tasks}\n"),
    );
    let mut config = Table1Config::parse(&text, "smoke, 2 x 2")
        .unwrap()
        .only_scenes(&["pushing".to_string()])
        .unwrap();
    config.rows.retain(|r| r.key == "daml-temporal");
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
    let read = |f: &str| std::fs::read(run.join("eval").join(f)).unwrap();
    let summary: EvalSummary = serde_json::from_slice(&read("summary.json")).unwrap();
    let episodes: Vec<EpisodeResult> = serde_json::from_slice(&read("episodes.json")).unwrap();

    // Four conditions, each over every task and trial.
    assert_eq!(summary.tasks, tasks);
    let names: Vec<&str> = summary.controls.keys().map(String::as_str).collect();
    assert_eq!(names, ["adapted", "oracle", "shuffled", "unadapted"]);
    let per = tasks * trials as usize;
    for (name, c) in &summary.controls {
        assert_eq!(c.counts.episodes, per, "{name}");
        let n = c.counts;
        assert_eq!(
            n.episodes,
            n.success + n.misidentified_task + n.control_failure
        );
        assert!(
            c.chosen_target <= c.chosen && c.chosen <= per,
            "{name}: {c:?}"
        );
        let listed = episodes
            .iter()
            .filter(|e| e.condition.name() == name)
            .collect::<Vec<_>>();
        assert_eq!(listed.len(), per, "{name}");
        assert_eq!(
            listed.iter().filter(|e| e.chosen.is_some()).count(),
            c.chosen
        );
    }
    assert_eq!(episodes.len(), 4 * per);
    // The main number is the adapted condition's, in the summary and in the table cell.
    assert_eq!(summary.counts, summary.controls["adapted"].counts);
    assert_eq!(cell.counts, Some(summary.counts));
    assert_eq!(cell.controls, summary.controls);
    assert!(
        table.markdown().contains("shuffled"),
        "{}",
        table.markdown()
    );

    // Paired trials: one seed per (task, trial), shared by the four conditions, and so
    // one start of the target.
    let mut seeds: BTreeMap<(String, u32), BTreeSet<u64>> = BTreeMap::new();
    let mut conditions: BTreeMap<(String, u32), BTreeSet<Condition>> = BTreeMap::new();
    let mut starts: BTreeMap<(String, u32), BTreeSet<String>> = BTreeMap::new();
    for e in &episodes {
        let key = (e.task_id.clone(), e.trial);
        let start = e
            .target_start
            .unwrap_or_else(|| panic!("no target start: {e:?}"));
        starts
            .entry(key.clone())
            .or_default()
            .insert(format!("{start:?}"));
        seeds.entry(key.clone()).or_default().insert(e.seed);
        conditions.entry(key).or_default().insert(e.condition);
        assert_eq!(e.target_index, 0);
        assert_eq!(e.chosen.is_some(), e.chosen_id.is_some(), "{e:?}");
        assert!(
            e.gif.is_none() || e.condition == Condition::Adapted,
            "{e:?}"
        );
    }
    assert_eq!(seeds.len(), per);
    assert!(seeds.values().all(|s| s.len() == 1), "{seeds:?}");
    assert!(conditions.values().all(|c| c.len() == 4), "{conditions:?}");
    assert!(starts.values().all(|s| s.len() == 1), "{starts:?}");
    let trial_seeds: BTreeSet<u64> = seeds.values().flatten().copied().collect();
    assert_eq!(trial_seeds.len(), per, "trials must differ in placement");

    // Without the controls only the adapted condition runs, with the same episodes.
    let mut eval = cell.eval.as_ref().unwrap().config.clone();
    eval.controls = false;
    eval.gifs = 0;
    // `eval` with these parameters also left out of the inner step, into `out/dir`.
    let eval_frozen = |frozen: Vec<String>, dir: &str| {
        let config = daml_pipeline::EvalConfig {
            frozen_in_inner_step: frozen,
            ..eval.clone()
        };
        evaluate(
            &run,
            &config,
            Some(&out.path().join(dir)),
            false,
            &daml_pipeline::builtin_learners::<daml_pipeline::CpuBackend>(),
            &daml_losses::builtin_losses::<daml_pipeline::CpuBackend>(),
            &Default::default(),
        )
    };
    let alone_dir = out.path().join("eval-alone");
    let alone = eval_frozen(Vec::new(), "eval-alone").unwrap();
    assert_eq!(alone.controls.keys().collect::<Vec<_>>(), ["adapted"]);
    assert_eq!(alone.counts, summary.counts);
    let alone_episodes: Vec<EpisodeResult> =
        serde_json::from_slice(&std::fs::read(alone_dir.join("episodes.json")).unwrap()).unwrap();
    let strip = |e: &EpisodeResult| EpisodeResult {
        gif: None,
        ..e.clone()
    };
    let adapted: Vec<EpisodeResult> = episodes
        .iter()
        .filter(|e| e.condition == Condition::Adapted)
        .map(strip)
        .collect();
    assert_eq!(alone_episodes, adapted);

    // With every parameter left out of the inner step, the adapted policy is theta: its
    // episodes are the unadapted condition's, bit for bit.
    let ckpt: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("best.json")).unwrap()).unwrap();
    let policy: daml_nn::PolicyConfig =
        serde_json::from_value(ckpt["config"]["daml"]["policy"].clone()).unwrap();
    let adapted_names: Vec<String> = daml_nn::ConvPolicy::new(policy)
        .unwrap()
        .specs()
        .iter()
        .filter(|s| s.adapt)
        .map(|s| s.name.clone())
        .collect();
    assert!(adapted_names.len() > 2, "{adapted_names:?}");
    eval_frozen(adapted_names, "eval-frozen").unwrap();
    let frozen_episodes: Vec<EpisodeResult> = serde_json::from_slice(
        &std::fs::read(out.path().join("eval-frozen/episodes.json")).unwrap(),
    )
    .unwrap();
    let as_unadapted = |e: &EpisodeResult| EpisodeResult {
        condition: Condition::Unadapted,
        demonstrator: "none".into(),
        ..strip(e)
    };
    let unadapted: Vec<EpisodeResult> = episodes
        .iter()
        .filter(|e| e.condition == Condition::Unadapted)
        .map(strip)
        .collect();
    let frozen_adapted: Vec<EpisodeResult> = frozen_episodes.iter().map(as_unadapted).collect();
    assert_eq!(frozen_adapted, unadapted);
    // A name that is no parameter of the policy is refused, naming it.
    let e = eval_frozen(vec!["fc.99".into()], "eval-bad")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("frozen_in_inner_step") && e.contains("fc.99"),
        "{e}"
    );
    assert!(!out.path().join("eval-bad").exists());
}
