//! `fusenav model summary`: parameters, batch-1 forward time and peak bytes
//! allocated per module, for every variant, on a real KITTI frame; with
//! `--out`, also as a report (the paper's memory study, Fig. 4).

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
    }
}

fn summary(args: &SummaryArgs, device: &Device) -> anyhow::Result<()> {
    let root = fusenav_kitti::fixtures::kitti_fixtures()
        .map_err(anyhow::Error::msg)?
        .join("raw/2011_09_26");
    let drive = root.join("2011_09_26_drive_unknown_sync");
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
        let config = FusionNetConfig::variant(v);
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
                motion_prior: None,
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
