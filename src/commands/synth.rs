use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use anyhow::Context;
use fusenav_synth::{SynthConfig, TrajectorySource};
use indicatif::{ProgressBar, ProgressStyle};

/// The generator config of `fusenav synth` and of the demo.
pub const DEFAULT_CONFIG: &str = "configs/synth_default.toml";

#[derive(clap::Args, Debug)]
pub struct SynthArgs {
    /// Generator config (TOML).
    #[arg(long, default_value = DEFAULT_CONFIG)]
    config: PathBuf,
    /// Odometry root to write: OUT/sequences/NN, OUT/poses/NN.txt.
    #[arg(long, default_value = "data/synth")]
    out: PathBuf,
    /// KITTI odometry root with the real trajectories (poses/, sequences/NN/times.txt).
    #[arg(long)]
    kitti_odometry: Option<PathBuf>,
}

/// Reads a generator config (found as [`super::resolve`] finds inputs) and
/// settles where its KITTI trajectories come from: `--kitti-odometry`, else
/// the config's folder (relative to the working directory, else to the
/// repository), else `$FUSENAV_KITTI/odometry`. With `procedural_fallback`,
/// sequences that would drive a KITTI trajectory become procedural when none
/// is found.
pub fn load_config(
    path: &Path,
    kitti_odometry: Option<PathBuf>,
    procedural_fallback: bool,
) -> anyhow::Result<SynthConfig> {
    let path = &super::resolve(path)?;
    let mut config = SynthConfig::read(path)?;
    let has_poses = |dir: &Path| dir.join("poses").is_dir();
    let kitti_odometry = kitti_odometry
        .map(|dir| super::resolve(&dir).context("finding --kitti-odometry"))
        .transpose()?;
    let found = kitti_odometry
        .or_else(|| {
            let dir = super::resolve(config.kitti_odometry.as_deref()?).ok()?;
            has_poses(&dir).then_some(dir)
        })
        .or_else(|| {
            fusenav_kitti::fixtures::kitti_fixtures()
                .ok()
                .map(|k| k.join("odometry"))
        })
        .filter(|d| has_poses(d));
    let needs_kitti = config
        .sequences
        .iter()
        .any(|s| s.source == TrajectorySource::Kitti);
    match found {
        Some(dir) => config.kitti_odometry = Some(dir),
        None if needs_kitti && procedural_fallback => {
            eprintln!(
                "note: no KITTI odometry poses found (looked at the config's kitti_odometry and $FUSENAV_KITTI); \
                 generating procedural trajectories instead"
            );
            for sequence in &mut config.sequences {
                sequence.source = TrajectorySource::Procedural;
            }
        }
        None if needs_kitti => anyhow::bail!(
            "{}: its sequences drive real KITTI trajectories, but no KITTI odometry folder with poses/ was found; \
             pass --kitti-odometry DIR (the folder holding poses/ and sequences/NN/times.txt)",
            path.display()
        ),
        None => {}
    }
    Ok(config)
}

/// Generates (or resumes) the dataset of `config` under `out`, with a progress bar.
pub fn generate(config: &SynthConfig, out: &Path) -> anyhow::Result<fusenav_synth::Summary> {
    let bar = ProgressBar::new(config.total_frames() as u64).with_style(
        ProgressStyle::with_template(
            "synth {msg:>6} {bar:40} {pos}/{len} frames {elapsed} (eta {eta})",
        )
        .expect("valid template"),
    );
    let summary = fusenav_synth::generate(config, out, &mut |p| {
        bar.set_message(p.sequence.to_string());
        bar.set_position(p.done as u64);
        ControlFlow::Continue(())
    })
    .with_context(|| format!("generating into {}", out.display()))?;
    bar.finish_and_clear();
    Ok(summary)
}

pub fn run(args: SynthArgs) -> anyhow::Result<()> {
    let config = load_config(&args.config, args.kitti_odometry, false)?;
    let out = &args.out;
    let summary = generate(&config, out)?;
    println!(
        "{}: {} sequences, {} frames written ({} already there), {:.1} MB, {:.2} frames/s",
        out.display(),
        summary.sequences,
        summary.frames_written,
        summary.frames_resumed,
        summary.bytes_written as f64 / 1e6,
        summary.frames_per_second()
    );
    Ok(())
}
