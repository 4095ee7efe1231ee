//! Helpers shared by the integration tests.
#![allow(dead_code)]

use daml_core::TaskInfo;
use daml_data::generate::DemoSource;
use daml_data::{Demo, Domain, GenerateConfig, RandomSource, RandomSourceConfig, Split};

/// A small synthetic source: 16x12 images, 4/2/2 tasks, short demos.
pub fn small_source(depth: bool) -> RandomSource {
    RandomSource::new(RandomSourceConfig {
        tasks: [4, 2, 2],
        height: 12,
        width: 16,
        depth,
        min_frames: 20,
        max_frames: 45,
        human_domains: vec![Domain::HumanSameView, Domain::HumanOtherRoom],
        ..Default::default()
    })
    .unwrap()
}

/// Quiet generation settings.
pub fn quiet(demos_per_task: u32) -> GenerateConfig {
    GenerateConfig {
        demos_per_task,
        progress: false,
        seed: 5,
        ..Default::default()
    }
}

/// A robot demo and a human demo of the first training task.
pub fn two_demos(depth: bool) -> (Demo, Demo) {
    let s = small_source(depth);
    let task = s.tasks(Split::Train).unwrap().remove(0);
    (
        s.record(&task, Domain::Robot, 0, 11).unwrap(),
        s.record(&task, Domain::HumanOtherRoom, 1, 12).unwrap(),
    )
}

/// Wraps a source and fails (or corrupts) chosen jobs.
pub struct Faulty<'a> {
    pub inner: &'a RandomSource,
    /// Jobs `(task index in its split, domain, demo index)` that fail with an error.
    pub fail: Vec<(String, Domain, u32)>,
    /// Jobs whose demo gets a NaN in its frames.
    pub nan: Vec<(String, Domain, u32)>,
}

impl DemoSource for Faulty<'_> {
    fn scene(&self) -> &str {
        self.inner.scene()
    }
    fn robot(&self) -> &str {
        self.inner.robot()
    }
    fn generator(&self) -> String {
        self.inner.generator()
    }
    fn tasks(&self, split: Split) -> daml_data::Result<Vec<TaskInfo>> {
        self.inner.tasks(split)
    }
    fn default_human_domains(&self) -> Vec<Domain> {
        self.inner.default_human_domains()
    }
    fn record(
        &self,
        task: &TaskInfo,
        domain: Domain,
        demo_index: u32,
        seed: u64,
    ) -> daml_data::Result<Demo> {
        let key = (task.id.clone(), domain, demo_index);
        if self.fail.contains(&key) {
            return Err(daml_data::DataError::Source {
                source_name: "faulty".into(),
                task: task.id.clone(),
                domain: domain.to_string(),
                index: demo_index,
                reason: "injected failure".into(),
            });
        }
        let mut demo = self.inner.record(task, domain, demo_index, seed)?;
        if self.nan.contains(&key) {
            match &mut demo {
                Demo::Human(d) => d.frames.data[3] = f32::NAN,
                Demo::Robot(d) => d.frames.data[3] = f32::NAN,
            }
        }
        Ok(demo)
    }
}
