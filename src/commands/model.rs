//! `fusenav model summary`: parameters, batch-1 forward time and peak bytes
//! allocated per module, for every variant, on a real KITTI frame; with
//! `--out`, also as a report (the paper's memory study, Fig. 4).
//! `fusenav model train-step`: the time of one optimiser step of the
//! training recipe on real KITTI frames, against which `bench/compare.sh`
//! sets the PyTorch twin's.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::prelude::Device;
use fusenav_core::Projection;
use fusenav_kitti::calib::{read_raw_calib, LEFT_COLOUR_CAMERA};
use fusenav_kitti::image::read_image;
use fusenav_kitti::velodyne::read_scan;
use fusenav_kitti::Scan;
use fusenav_model::summary::{summarize, ModelSummary};
use fusenav_model::{FrameInput, FusionNetConfig, NavBatch, NavSample, Variant};
use image::RgbImage;

#[derive(clap::Args, Debug)]
pub struct ModelArgs {
    #[command(subcommand)]
    command: ModelCommand,
}

#[derive(clap::Subcommand, Debug)]
enum ModelCommand {
    Summary(SummaryArgs),
    /// Time optimiser steps of the training recipe (forward with the
    /// history frames, losses, backward, clipping, Adam) on a batch of real
    /// KITTI frames; a JSON line last.
    TrainStep(TrainStepArgs),
}

#[derive(clap::Args, Debug)]
pub struct TrainStepArgs {
    /// The training config whose model, recipe and losses are timed.
    #[arg(long, default_value = "configs/train_full.toml")]
    config: PathBuf,
    /// Samples a batch (default: the config's).
    #[arg(long)]
    batch: Option<usize>,
    /// Timed steps, after two untimed ones.
    #[arg(long, default_value_t = 10)]
    repeats: usize,
    /// The batch in runs of this many consecutive samples, which share
    /// frames (default: the config's `consecutive_samples`).
    #[arg(long)]
    consecutive: Option<usize>,
    /// Threads of the backend's pool (default: the machine's cores).
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(clap::Args, Debug)]
pub struct SummaryArgs {
    /// Only this variant (default: all).
    #[arg(long, value_parser = super::one_of(&Variant::ALL, |v| v.name()))]
    variant: Option<Variant>,
    /// Timed forward passes per module.
    #[arg(long, default_value_t = 15)]
    repeats: usize,
    /// Also write the tables (memory.md), their figures (memory.json) and
    /// the full model's peak memory by module (memory.png, paper Fig. 4) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Threads of the timed steps, which run on a rayon pool of that
    /// size as in `fusenav run` (default: its --network-threads default).
    #[arg(long)]
    threads: Option<usize>,
}

pub fn run(args: ModelArgs) -> anyhow::Result<()> {
    match args.command {
        ModelCommand::Summary(args) => {
            let pool = fusenav_runtime::network_pool(
                args.threads
                    .unwrap_or_else(fusenav_runtime::default_network_threads),
            )?;
            let device = super::device("cpu")?;
            pool.install(|| summary(&args, &device))
        }
        ModelCommand::TrainStep(args) => {
            crate::keep_freed_memory();
            let threads = args
                .threads
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let pool = fusenav_runtime::network_pool(threads)?;
            pool.install(|| train_step(&args, threads))
        }
    }
}

/// The real fixture drive's folder.
fn fixture_drive() -> anyhow::Result<(PathBuf, PathBuf)> {
    let root = fusenav_kitti::fixtures::kitti_fixtures()
        .map_err(anyhow::Error::msg)?
        .join("raw/2011_09_26");
    let drive = root.join("2011_09_26_drive_unknown_sync");
    Ok((root, drive))
}

fn train_step(args: &TrainStepArgs, threads: usize) -> anyhow::Result<()> {
    use fusenav_train::batch::{Prepared, TargetData};
    use fusenav_train::step::{batch_gradients, optimise};

    let config = fusenav_train::TrainConfig::read(&super::resolve(&args.config)?)?;
    let batch_size = args.batch.unwrap_or(config.recipe.batch_size).max(1);
    let device = super::device("cpu")?.autodiff();
    let mut network = config.model.network(&device)?;
    let steps = network.steps();
    let (root, drive) = fixture_drive()?;
    let calib = read_raw_calib(&root)?;
    let run = args
        .consecutive
        .unwrap_or(config.recipe.consecutive_samples)
        .clamp(1, batch_size);
    // Frames 0..T + run - 1 of the drive make a run of windows; the batch
    // repeats it (the shapes, and so the work, are real samples').
    let frames = (0..steps + run - 1)
        .map(|k| {
            let image = read_image(&drive.join(format!("image_02/data/{k:010}.png")))?;
            let scan = read_scan(&drive.join(format!("velodyne_points/data/{k:010}.bin")))?;
            let size = fusenav_core::ImageSize::new(image.width(), image.height());
            let projection = calib.projection(LEFT_COLOUR_CAMERA, size);
            Ok(FrameInput::from_sensors(
                Some(&image),
                Some(&scan),
                &projection,
                &network.preprocess_config(),
            )?)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let sample = |j: usize| Prepared {
        input: NavSample {
            frames: frames[j..j + steps].to_vec(),
            goal: [30.0, 2.0],
            // Accelerating and turning in: every motion feature is read.
            motions: std::array::from_fn(|age| {
                let age = age as f32;
                Some([1.0 - 0.01 * age, 0.0, 0.0, 0.0, 0.0, 0.01 - 0.001 * age])
            }),
        },
        targets: TargetData {
            waypoints: std::array::from_fn(|i| [1.0 * (i + 1) as f32, 0.05 * i as f32]),
            command: 0,
            relative_pose: [1.0, 0.0, 0.0, 0.0, 0.0, 0.01],
            bev: (0..64 * 64).map(|c| (c % 7 == 0) as u8).collect(),
            health: [1.0, 1.0],
            light: Some(3),
        },
        follows_previous: j > 0,
    };
    let batch: Vec<Prepared> = (0..batch_size).map(|i| sample(i % run)).collect();
    let mut optim = fusenav_train::trainer::new_optimizer(&config);
    let mut times = Vec::with_capacity(args.repeats);
    for i in 0..args.repeats + 2 {
        let started = std::time::Instant::now();
        let (_, _, grads) = batch_gradients(
            &network,
            batch.clone(),
            &device,
            &[],
            &config.loss,
            config.recipe.trained_parameters,
        )?;
        network = optimise(network, &mut optim, config.recipe.learning_rate, grads);
        if i >= 2 {
            times.push(started.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let p90 = times[(times.len() * 9 / 10).min(times.len() - 1)];
    let samples_per_s = batch_size as f64 * 1e3 / median;
    println!(
        "{}: optimiser step at batch {batch_size} ({steps} frames a sample, runs of {run}), \
         {threads} threads: {median:.0} ms median, {p90:.0} ms p90 over {} steps; {samples_per_s:.2} samples/s",
        config.model.variant,
        times.len()
    );
    println!(
        "{}",
        serde_json::json!({
            "variant": config.model.variant,
            "batch": batch_size,
            "consecutive": run,
            "threads": threads,
            "step_ms_median": median,
            "step_ms_p90": p90,
            "samples_per_s": samples_per_s,
        })
    );
    Ok(())
}

fn summary(args: &SummaryArgs, device: &Device) -> anyhow::Result<()> {
    let (root, drive) = fixture_drive()?;
    let image = read_image(&drive.join("image_02/data/0000000000.png"))?;
    let scan = read_scan(&drive.join("velodyne_points/data/0000000000.bin"))?;
    let projection = read_raw_calib(&root)?.projection(
        LEFT_COLOUR_CAMERA,
        fusenav_core::ImageSize::new(image.width(), image.height()),
    );
    let variants = args.variant.map_or(Variant::ALL.to_vec(), |v| vec![v]);
    let summaries =
        summarize_variants(&variants, &image, &scan, &projection, args.repeats, device)?;
    for (_, section, _) in &summaries {
        println!("{section}");
    }
    if let Some(out) = &args.out {
        write_report(&summaries, out)?;
        println!("report: {}", out.join("memory.md").display());
    }
    Ok(())
}

/// Each variant's summary of one streaming step on the frame given by its
/// sensors, with the Markdown section that shows it.
pub fn summarize_variants(
    variants: &[Variant],
    image: &RgbImage,
    scan: &Scan,
    projection: &Projection,
    repeats: usize,
    device: &Device,
) -> anyhow::Result<Vec<(Variant, String, ModelSummary)>> {
    let mut summaries = Vec::new();
    for &v in variants {
        // As `fusenav train` builds it.
        let config = FusionNetConfig::variant(v)
            .with_motion_history(Some(fusenav_model::prior::MOTIONS))
            .with_accelerated_base(Some(true))
            .with_goal_arc_base(Some(true))
            .with_current_reliability();
        let started = std::time::Instant::now();
        let frame = FrameInput::from_sensors(
            Some(image),
            Some(scan),
            projection,
            &config.points.preprocess_config(),
        )?;
        let prepare_ms = started.elapsed().as_secs_f64() * 1e3;
        let batch = NavBatch::from_samples(
            &[NavSample {
                frames: vec![frame],
                goal: [30.0, 0.0],
                // One scan, nothing to register: the head's cost is the same.
                motions: Default::default(),
            }],
            device,
        )?;
        let model = config
            .init(device)
            .with_context(|| format!("building {}", v.name()))?;
        let table = summarize(&model, &batch, Some(&crate::ALLOCATOR), repeats);
        let section = format!(
            "## {} (frame input {prepare_ms:.1} ms)\n\n{}",
            v.name(),
            table.to_markdown()
        );
        summaries.push((v, section, table));
    }
    Ok(summaries)
}

/// `memory.md`, `memory.json` and `memory.png` (the peak bytes of the full
/// model's modules, or of the one variant summarised) in `out`.
pub fn write_report(
    summaries: &[(Variant, String, ModelSummary)],
    out: &Path,
) -> anyhow::Result<()> {
    let mut md = String::from("# Memory and time by module (batch 1, one streaming step)\n\n");
    for (_, section, _) in summaries {
        let _ = writeln!(md, "{section}");
    }
    md.push_str("![peak memory by module](memory.png)\n");
    super::write_file(out, "memory.md", md.as_bytes())?;
    let json: Vec<serde_json::Value> = summaries
        .iter()
        .map(|(v, _, table)| serde_json::json!({ "variant": v.name(), "summary": table }))
        .collect();
    super::write_file(out, "memory.json", &serde_json::to_vec_pretty(&json)?)?;
    let chosen = summaries
        .iter()
        .find(|(v, _, _)| *v == Variant::Full)
        .or(summaries.first());
    if let Some((v, _, table)) = chosen {
        let bars: Vec<(String, f64)> = table
            .modules
            .iter()
            .chain([&table.total])
            .filter_map(|m| Some((m.name.clone(), m.peak_bytes? as f64 / 1e6)))
            .collect();
        let title = format!("Peak allocated memory by module: {} (measured)", v.name());
        let chart =
            fusenav_eval::charts::bar_chart(&title, "MB", &bars).map_err(anyhow::Error::msg)?;
        let path = out.join("memory.png");
        fusenav_kitti::image::write_png(&path, &chart)?;
    }
    Ok(())
}
