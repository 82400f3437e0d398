use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use anyhow::Context;
use fusenav_synth::{SynthConfig, TrajectorySource};
use indicatif::{ProgressBar, ProgressStyle};

/// Reads a generator config and settles where its KITTI trajectories come
/// from: `--kitti-odometry`, else the config's folder, else
/// `$FUSENAV_KITTI/odometry`. With `procedural_fallback`, sequences that
/// would drive a KITTI trajectory become procedural when none is found.
pub fn load_config(
    path: &Path,
    kitti_odometry: Option<PathBuf>,
    procedural_fallback: bool,
) -> anyhow::Result<SynthConfig> {
    let mut config = SynthConfig::read(path)?;
    let has_poses = |dir: &Path| dir.join("poses").is_dir();
    let found = kitti_odometry
        .or_else(|| config.kitti_odometry.clone().filter(|d| has_poses(d)))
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

pub fn run(config: &Path, out: &Path, kitti_odometry: Option<PathBuf>) -> anyhow::Result<()> {
    let config = load_config(config, kitti_odometry, false)?;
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
