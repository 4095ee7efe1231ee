//! Throughput of the data pipeline with the synthetic [`RandomSource`]: generation (record,
//! quantise, encode, self-check, hash, atomic write), loading (read, verify, decode into the
//! cache) and meta-batch sampling (frame selection, `f32` conversion, augmentation,
//! normalisation).
//!
//! `cargo run -p daml-data --example throughput -- [TASKS] [DEMOS_PER_TASK] [BATCHES]`

use std::sync::Arc;
use std::time::Instant;

use daml_data::generate::DemoSource;
use daml_data::{
    generate, Dataset, DatasetOptions, Domain, GenerateConfig, MetaBatchSampler, RandomSource,
    RandomSourceConfig, SamplerConfig, Split,
};
use rayon::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let tasks = args.first().copied().unwrap_or(12);
    let demos = args.get(1).copied().unwrap_or(4) as u32;
    let batches = args.get(2).copied().unwrap_or(20) as u64;
    // The paper's pushing setting: 100x90 RGB, 10 tasks per meta-batch, 40 frames.
    let source = RandomSource::new(RandomSourceConfig {
        scene: "pushing".into(),
        tasks: [tasks, 1, 1],
        width: 100,
        height: 90,
        human_domains: vec![Domain::HumanSameView],
        ..Default::default()
    })?;
    let dir = tempfile::tempdir()?;
    println!("threads: {}", rayon::current_num_threads());

    // The source alone, for reference.
    let task_list = source.tasks(Split::Train)?;
    let t0 = Instant::now();
    let frames: usize = task_list
        .par_iter()
        .flat_map(|t| (0..demos).into_par_iter().map(move |i| (t, i)))
        .map(|(t, i)| {
            source
                .record(t, Domain::Robot, i, i as u64)
                .map(|d| d.len())
                .unwrap_or(0)
        })
        .sum();
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "source only (synthetic rendering): {frames} frames in {dt:.2} s = {:.0} frames/s",
        frames as f64 / dt
    );

    let config = GenerateConfig {
        demos_per_task: demos,
        progress: false,
        ..Default::default()
    };
    let report = generate(&source, &config, dir.path())?;
    let bytes = report.bytes_written as f64 / (1024.0 * 1024.0);
    println!(
        "generate (source + encode + write): {} demos, {} frames, {bytes:.1} MiB in {:.2} s = {:.0} frames/s",
        report.written,
        report.frames_written,
        report.elapsed.as_secs_f64(),
        report.frames_per_second()
    );

    let t0 = Instant::now();
    let ds = Arc::new(Dataset::open(dir.path(), &DatasetOptions::default())?);
    let dt = t0.elapsed().as_secs_f64();
    let total_frames: usize = ds.manifest().demos.iter().map(|d| d.frames).sum();
    println!(
        "open (read + sha256 + decode into cache): {total_frames} frames in {dt:.2} s = {:.0} frames/s, cache {:.1} MiB",
        total_frames as f64 / dt,
        ds.cached_bytes() as f64 / (1024.0 * 1024.0)
    );

    for (what, augmentation) in [
        ("augmented", Some(Default::default())),
        ("not augmented", None),
    ] {
        let config = SamplerConfig {
            tasks_per_batch: 10.min(tasks),
            augmentation,
            ..Default::default()
        };
        let sampler = MetaBatchSampler::new(ds.clone(), config)?;
        let t0 = Instant::now();
        let mut frames = 0usize;
        for b in 0..batches {
            let batch = sampler.sample(Split::Train, b)?;
            frames += batch
                .tasks
                .iter()
                .map(|t| t.human.frames.t + t.robot.frames.t)
                .sum::<usize>();
        }
        let dt = t0.elapsed().as_secs_f64();
        println!(
            "sample (10 tasks x (40 human + 40 robot) frames, {what}): {batches} batches in {dt:.2} s = {:.1} batches/s, {:.0} frames/s",
            batches as f64 / dt,
            frames as f64 / dt
        );
    }
    Ok(())
}
