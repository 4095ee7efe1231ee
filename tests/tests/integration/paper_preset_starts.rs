//! Every cell of the `paper` preset starts: its dataset has what its policy needs (a contact
//! pose for pushing and pick-and-place, a final pose, the gripper, depth), and one
//! meta-training step runs. Tiny datasets and batches keep it fast; the network, image size
//! and heads are the paper's.

use std::sync::Arc;

use daml_core::MetaLearner;
use daml_data::{Dataset, DatasetOptions, MetaBatchSampler, Split};
use daml_learners::{fit_policy, Daml};
use daml_pipeline::{dataset_shapes, CpuBackend};
use table1::{ensure_dataset, Table1Config};

#[test]
fn every_paper_cell_gets_its_data_and_takes_a_step() {
    let config = Table1Config::preset("paper").unwrap();
    let out = tempfile::tempdir().unwrap();
    for plan in config
        .plan("paper")
        .unwrap()
        .iter()
        .filter(|p| p.implemented)
    {
        let mut data = plan.data.clone();
        data.demos_per_task = 1;
        data.train_tasks = Some(1);
        data.validation_tasks = Some(0);
        data.held_out_tasks = Some(0);
        let dir = ensure_dataset(out.path(), &plan.scene, &data, false).unwrap();
        let dataset = Arc::new(Dataset::open(&dir, &DatasetOptions::default()).unwrap());
        let mut train = plan.train.clone();
        let shapes = dataset_shapes(&dataset).unwrap();
        fit_policy(&mut train.daml.policy, &shapes)
            .unwrap_or_else(|e| panic!("{} / {}: {e}", plan.scene, plan.row.key));
        train.sampler.tasks_per_batch = 1;
        train.sampler.frames = 2;
        train.daml.inner_steps = 1;
        let sampler = MetaBatchSampler::new(dataset, train.sampler.clone()).unwrap();
        let batch = sampler.sample(Split::Train, 0).unwrap();
        let mut learner = Daml::<CpuBackend>::new(train.daml.clone(), &Default::default()).unwrap();
        let stats = learner.meta_train_step(&batch).unwrap();
        assert!(
            stats.meta_loss.is_finite(),
            "{} / {}",
            plan.scene,
            plan.row.key
        );
    }
}
