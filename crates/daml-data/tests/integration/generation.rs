//! The generation driver, the manifest and its verification.

use crate::common;

use daml_data::generate::{demo_file, demo_seed, DemoSource};
use daml_data::{
    generate, read_demo_file, DataError, Domain, GenerateConfig, Manifest, Split, TaskLimits,
};

#[test]
fn generates_every_task_split_and_domain_with_a_verified_manifest() {
    let source = common::small_source(false);
    let dir = tempfile::tempdir().unwrap();
    let report = generate(&source, &common::quiet(2), dir.path()).unwrap();
    // 8 tasks x (robot + 2 human domains) x 2 demos.
    assert_eq!(report.written, 48, "{:?}", report.failures);
    assert!(report.failures.is_empty());
    assert_eq!(report.skipped, 0);
    assert!(report.frames_written >= 48 * 20);
    let m = Manifest::read(dir.path()).unwrap();
    assert_eq!(m.demos.len(), 48);
    assert_eq!(m.tasks.len(), 8);
    let count = |split| m.tasks.iter().filter(|t| t.split == split).count();
    assert_eq!(
        (
            count(Split::Train),
            count(Split::Validation),
            count(Split::HeldOut)
        ),
        (4, 2, 2)
    );
    for domain in Domain::ALL {
        assert_eq!(m.demos.iter().filter(|d| d.domain == domain).count(), 16);
    }
    let v = m.verify(dir.path());
    assert!(v.is_ok(), "{:?}", v.problems);
    assert_eq!(v.ok, 48);
    // Every file holds the demo its manifest entry names.
    for d in &m.demos {
        let s = read_demo_file(&dir.path().join(&d.file)).unwrap();
        assert_eq!(
            (
                s.header.meta.task_id.as_str(),
                s.header.meta.domain.as_str(),
                s.header.demo_index
            ),
            (d.task_id.as_str(), d.domain.as_str(), d.index)
        );
        assert_eq!(s.header.meta.seed, d.seed);
        assert_eq!(d.seed, demo_seed(5, &d.task_id, d.domain, d.index));
    }
    // No temporary file is left behind.
    let leftovers: Vec<_> = walk(dir.path())
        .into_iter()
        .filter(|p| p.to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let summary = m.summary().to_string();
    assert!(
        summary.contains("train: 4 tasks") && summary.contains("human-other-room"),
        "{summary}"
    );
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn generation_is_deterministic_and_limits_tasks() {
    let source = common::small_source(true);
    let config = GenerateConfig {
        tasks: TaskLimits {
            train: Some(1),
            validation: Some(1),
            held_out: Some(0),
        },
        ..common::quiet(1)
    };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    generate(&source, &config, a.path()).unwrap();
    generate(&source, &config, b.path()).unwrap();
    let (ma, mb) = (
        Manifest::read(a.path()).unwrap(),
        Manifest::read(b.path()).unwrap(),
    );
    assert_eq!(ma, mb, "same source and seed: same files, same hashes");
    assert_eq!(ma.tasks.len(), 2);
    assert_eq!(ma.demos.len(), 6);
    assert!(ma.demos.iter().all(|d| d.depth));
}

#[test]
fn resume_skips_valid_files_and_regenerates_broken_ones() {
    let source = common::small_source(false);
    let dir = tempfile::tempdir().unwrap();
    let config = common::quiet(1);
    let first = generate(&source, &config, dir.path()).unwrap();
    assert_eq!(first.written, 24);
    let m = Manifest::read(dir.path()).unwrap();

    // Nothing to do the second time.
    let again = generate(&source, &config, dir.path()).unwrap();
    assert_eq!((again.written, again.skipped), (0, 24));
    assert_eq!(Manifest::read(dir.path()).unwrap(), m);

    // A truncated file and a deleted file (and no manifest, as after a crash) are redone.
    let victim = dir.path().join(&m.demos[3].file);
    let bytes = std::fs::read(&victim).unwrap();
    std::fs::write(&victim, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::remove_file(dir.path().join(&m.demos[7].file)).unwrap();
    std::fs::remove_file(Manifest::path(dir.path())).unwrap();
    let third = generate(&source, &config, dir.path()).unwrap();
    assert_eq!((third.written, third.skipped), (2, 22));
    assert_eq!(
        Manifest::read(dir.path()).unwrap(),
        m,
        "regenerated files are identical"
    );
}

#[test]
fn failures_are_reported_and_never_replace_good_files() {
    let source = common::small_source(false);
    let dir = tempfile::tempdir().unwrap();
    let config = common::quiet(1);
    let task = source.tasks(Split::Train).unwrap()[0].id.clone();
    // Failing and NaN-producing jobs: reported, nothing written for them, the rest written.
    let faulty = common::Faulty {
        inner: &source,
        fail: vec![(task.clone(), Domain::Robot, 0)],
        nan: vec![(task.clone(), Domain::HumanSameView, 0)],
    };
    let report = generate(&faulty, &config, dir.path()).unwrap();
    assert_eq!(report.written, 22);
    assert_eq!(report.failures.len(), 2);
    let msgs: Vec<String> = report.failures.iter().map(|e| e.to_string()).collect();
    assert!(
        msgs.iter().any(|m| m.contains("injected failure")),
        "{msgs:?}"
    );
    assert!(msgs.iter().any(|m| m.contains("non-finite")), "{msgs:?}");
    assert!(!dir.path().join(demo_file(&task, Domain::Robot, 0)).exists());
    assert!(!dir
        .path()
        .join(demo_file(&task, Domain::HumanSameView, 0))
        .exists());
    assert_eq!(Manifest::read(dir.path()).unwrap().demos.len(), 22);

    // A good file and a failing source: the good file stays (it is skipped, never re-recorded).
    let good = dir.path().join(demo_file(&task, Domain::HumanOtherRoom, 0));
    let before = std::fs::read(&good).unwrap();
    let faulty = common::Faulty {
        inner: &source,
        fail: vec![(task.clone(), Domain::HumanOtherRoom, 0)],
        nan: vec![],
    };
    let report = generate(&faulty, &config, dir.path()).unwrap();
    assert_eq!(std::fs::read(&good).unwrap(), before);
    assert_eq!(report.written, 2, "the two missing demos are recorded now");

    // A corrupted file whose re-recording fails: left as it was, error reported.
    let mut broken = before.clone();
    broken.truncate(100);
    std::fs::write(&good, &broken).unwrap();
    let report = generate(&faulty, &config, dir.path()).unwrap();
    assert_eq!(report.failures.len(), 1);
    assert_eq!(std::fs::read(&good).unwrap(), broken);
}

#[test]
fn valid_files_from_other_settings_are_not_overwritten() {
    let source = common::small_source(false);
    let dir = tempfile::tempdir().unwrap();
    generate(&source, &common::quiet(1), dir.path()).unwrap();
    let other_seed = GenerateConfig {
        seed: 6,
        ..common::quiet(1)
    };
    let err = generate(&source, &other_seed, dir.path()).unwrap_err();
    assert!(matches!(err, DataError::Conflict { .. }), "{err}");
    // Without the manifest the per-file check catches it.
    std::fs::remove_file(Manifest::path(dir.path())).unwrap();
    let m_before: Vec<_> = walk(dir.path())
        .into_iter()
        .map(|p| (p.clone(), std::fs::read(&p).unwrap()))
        .collect();
    let report = generate(&source, &other_seed, dir.path()).unwrap();
    assert_eq!(report.failures.len(), 24);
    assert!(report
        .failures
        .iter()
        .all(|e| matches!(e, DataError::Conflict { .. })));
    for (p, bytes) in m_before {
        assert_eq!(std::fs::read(&p).unwrap(), bytes, "{} changed", p.display());
    }
}

#[test]
fn verify_detects_changed_truncated_and_missing_files() {
    let source = common::small_source(false);
    let dir = tempfile::tempdir().unwrap();
    let config = GenerateConfig {
        tasks: TaskLimits {
            train: Some(2),
            validation: Some(0),
            held_out: Some(0),
        },
        ..common::quiet(1)
    };
    generate(&source, &config, dir.path()).unwrap();
    let m = Manifest::read(dir.path()).unwrap();
    assert_eq!(m.demos.len(), 6);
    // Changed (same size), truncated, missing.
    let p0 = dir.path().join(&m.demos[0].file);
    let mut b = std::fs::read(&p0).unwrap();
    let mid = b.len() / 2;
    b[mid] ^= 1;
    std::fs::write(&p0, &b).unwrap();
    let p1 = dir.path().join(&m.demos[1].file);
    let b = std::fs::read(&p1).unwrap();
    std::fs::write(&p1, &b[..b.len() - 10]).unwrap();
    let p2 = dir.path().join(&m.demos[2].file);
    std::fs::remove_file(&p2).unwrap();
    let v = m.verify(dir.path());
    assert_eq!(v.ok, 3);
    assert_eq!(v.problems.len(), 3);
    let find = |p: &std::path::Path| {
        v.problems
            .iter()
            .find(|e| e.to_string().contains(&*p.to_string_lossy()))
            .unwrap()
    };
    assert!(matches!(find(&p0), DataError::HashMismatch { .. }));
    assert!(matches!(find(&p1), DataError::SizeMismatch { .. }));
    assert!(matches!(find(&p2), DataError::Io { .. }));
}

#[test]
fn bad_manifests_are_named_errors() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(Manifest::path(dir.path()), "{ not json").unwrap();
    let err = Manifest::read(dir.path()).unwrap_err();
    assert!(
        matches!(err, DataError::Manifest { .. }) && err.to_string().contains("manifest.json"),
        "{err}"
    );

    let source = common::small_source(false);
    let config = GenerateConfig {
        tasks: TaskLimits {
            train: Some(1),
            validation: Some(0),
            held_out: Some(0),
        },
        ..common::quiet(1)
    };
    let dir = tempfile::tempdir().unwrap();
    generate(&source, &config, dir.path()).unwrap();
    let text = std::fs::read_to_string(Manifest::path(dir.path())).unwrap();
    for (from, to, expect) in [
        ("\"demos/", "\"../demos/", "not a plain relative path"),
        (
            "\"format\": \"daml-dataset/1\"",
            "\"format\": \"other\"",
            "format",
        ),
        (
            "\"seed\": 5,",
            "\"seed\": 5, \"extra\": 1,",
            "unknown field",
        ),
    ] {
        assert!(text.contains(from));
        std::fs::write(Manifest::path(dir.path()), text.replacen(from, to, 1)).unwrap();
        let err = Manifest::read(dir.path()).unwrap_err();
        assert!(err.to_string().contains(expect), "{from}: {err}");
    }
}
