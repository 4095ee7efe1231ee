//! The object library: deterministic by id, fixed disjoint splits of the paper's sizes.

use std::collections::HashSet;

use daml_sim::*;

#[test]
fn splits_are_disjoint_and_sized_like_the_paper() {
    let mut seen = HashSet::new();
    for set in ObjectSet::ALL {
        for split in Split::ALL {
            for id in set.ids(split) {
                assert!(seen.insert(id), "id {id} in two splits");
                assert_eq!(ObjectSet::of(id), Some(set));
                assert_eq!(set.split_of(id), Some(split));
            }
        }
    }
    let test = |s: ObjectSet| s.ids(Split::Test).len();
    assert_eq!(
        (
            test(ObjectSet::Placing),
            test(ObjectSet::Pushing),
            test(ObjectSet::PickPlace),
            test(ObjectSet::SawyerPlacing)
        ),
        (15, 12, 15, 18)
    );
    assert_eq!(ObjectSet::SimPush.ids(Split::Train).len(), 105);
    assert_eq!(ObjectSet::SimPush.ids(Split::Test).len(), 11);
    assert_eq!(ObjectSet::Pushing.ids(Split::Validation).len(), 8);
    let train: HashSet<u32> = daml_sim::objects::sim_push_texture_ids(Split::Train)
        .into_iter()
        .collect();
    assert!(daml_sim::objects::sim_push_texture_ids(Split::Test)
        .iter()
        .all(|t| !train.contains(t)));
}

#[test]
fn objects_are_deterministic_and_varied() {
    assert_eq!(object_spec(17), object_spec(17));
    assert_eq!(container_spec(1003), container_spec(1003));
    let masses: HashSet<u64> = (0..50)
        .map(|i| (object_spec(i).mass * 1e6) as u64)
        .collect();
    assert!(masses.len() > 45);
    let kinds = (0..50)
        .filter(|i| matches!(object_spec(*i).shape, ObjectShape::Box { .. }))
        .count();
    assert!(kinds > 10 && kinds < 40, "{kinds} boxes of 50");
    for id in ObjectSet::Placing.ids(Split::Train) {
        // Held objects fit between the open PR2 fingers (about 12 cm).
        assert!(object_spec(id).shape.footprint_radius() < 0.045);
    }
}

#[test]
fn tasks_draw_from_their_split_only_and_demonstrator_pools_are_disjoint() {
    for seed in 0..30 {
        let t = sample_task(SceneKind::Placing, ObjectSet::Placing, Split::Test, seed).unwrap();
        for id in t.object_ids() {
            assert_eq!(ObjectSet::Placing.split_of(id), Some(Split::Test));
        }
        assert_eq!(t.distractors.len(), 2);
    }
    let train: HashSet<u32> = demonstrator_pool(Split::Train).into_iter().collect();
    assert!(demonstrator_pool(Split::Test)
        .iter()
        .all(|d| !train.contains(d)));
    assert_ne!(demonstrator(0).arm, demonstrator(1).arm);
    for b in NOVEL_BACKGROUNDS {
        assert!(!TRAIN_BACKGROUNDS.contains(&b));
    }
}
