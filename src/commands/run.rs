//! `fusenav run`: a sequence streamed through the network frame by frame,
//! as a robot would, with a JSON line a frame and a summary at the end.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::prelude::*;
use fusenav_data::targets::goal_at;
use fusenav_kitti::sequence::Sequence;
use fusenav_kitti::times::TimeCheck;
use fusenav_model::Network;
use fusenav_runtime::{NetworkInput, RunOptions, StreamingNetwork, DEFAULT_GOAL};

use super::video::{Scenes, Video};
use super::DeviceArg;

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    path: PathBuf,
    #[arg(long, default_value = "models/full")]
    model: PathBuf,
    /// Output folder (default runs/stream/<sequence>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Pace frames at their timestamps and drop those that come while busy.
    #[arg(long)]
    realtime: bool,
    /// Also write a PNG a frame here: the camera image with the points
    /// and paths, the predicted BEV grid, reliability and fusion weights.
    #[arg(long)]
    video: Option<PathBuf>,
    /// Also write a Rerun recording (builds with the `rerun` feature):
    /// the same overlays, the point cloud and the weights over time.
    #[arg(long)]
    rrd: Option<PathBuf>,
    /// Frames left out of the FPS and latency statistics.
    #[arg(long, default_value_t = 20)]
    warmup: usize,
    /// Threads of the network's step (default: one per core less the
    /// sensor thread's, at least 1).
    #[arg(long)]
    network_threads: Option<usize>,
    #[command(flatten)]
    device: DeviceArg,
}

pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let out = args.out.unwrap_or_else(|| default_out(&args.path));
    let options = RunOptions {
        realtime: args.realtime,
        warmup_frames: args.warmup,
        network_threads: args
            .network_threads
            .unwrap_or_else(fusenav_runtime::default_network_threads),
        ..RunOptions::default()
    };
    run_sequence(
        &args.path,
        &super::resolve(&args.model)?,
        &out,
        &options,
        args.video.as_deref(),
        args.rrd.as_deref(),
        &args.device.device()?,
    )
}

/// Peak resident memory of this process, from the kernel.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The first sequence at `path` (odometry or raw layout).
pub fn open_sequence(path: &Path) -> anyhow::Result<Sequence> {
    fusenav_kitti::sequence::discover_with(path, TimeCheck::Lenient)?
        .into_iter()
        .next()
        .with_context(|| format!("{}: no sequence", path.display()))
}

/// The runtime's two sides for `network` on `sequence`: the sensor thread's
/// preparation (goals from the sequence's poses where it has them) and the
/// streamed network.
pub fn network_stream(
    network: &Network,
    sequence: &Sequence,
    device: &Device,
) -> (NetworkInput, StreamingNetwork) {
    let goals = sequence
        .velo_poses()
        .map(|poses| (0..poses.len()).map(|t| goal_at(&poses, t)).collect());
    (
        NetworkInput::new(network, goals),
        StreamingNetwork::new(network, device),
    )
}

/// The median frames/s of `network` streamed over `sequence` as `fusenav
/// run` streams it (after `warmup` frames), without writing anything.
pub fn streamed_fps(
    network: &Network,
    sequence: &Sequence,
    warmup: usize,
    device: &Device,
) -> anyhow::Result<Option<f64>> {
    let (mut prep, mut policy) = network_stream(network, sequence, device);
    let options = RunOptions {
        warmup_frames: warmup,
        ..RunOptions::default()
    };
    let summary =
        fusenav_runtime::run(sequence, &mut prep, &mut policy, &options, &mut |_| Ok(()))?;
    Ok(summary.fps)
}

/// Streams the sequence at `path` through the model at `model` into `out`.
fn run_sequence(
    path: &Path,
    model: &Path,
    out: &Path,
    options: &RunOptions,
    video: Option<&Path>,
    rrd: Option<&Path>,
    device: &Device,
) -> anyhow::Result<()> {
    #[cfg(not(feature = "rerun"))]
    if let Some(rrd) = rrd {
        anyhow::bail!(
            "{}: this fusenav is built without Rerun; build it with `cargo build --release --features rerun`, or write PNG frames with --video DIR",
            rrd.display()
        );
    }
    let network =
        Network::load(model, device).with_context(|| format!("loading {}", model.display()))?;
    let sequence = open_sequence(path)?;
    let (mut prep, mut policy) = network_stream(&network, &sequence, device);
    let frames_path = out.join("frames.jsonl");
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let partial = fusenav_core::atomic::partial_path(&frames_path);
    let mut lines = std::io::BufWriter::new(
        std::fs::File::create(&partial)
            .with_context(|| format!("creating {}", partial.display()))?,
    );
    let mut video = video.map(Video::new).transpose()?;
    #[cfg(feature = "rerun")]
    let mut recording = rrd.map(super::recording::Recording::new).transpose()?;
    // Each frame is re-read once for all the visual outputs asked for.
    let scenes = (video.is_some() || rrd.is_some()).then(|| Scenes::new(&sequence, DEFAULT_GOAL));
    let summary = fusenav_runtime::run(&sequence, &mut prep, &mut policy, options, &mut |frame| {
        for fault in &frame.faults {
            eprintln!("warning: {fault}");
        }
        if let Some(scene) = scenes.as_ref().map(|s| s.scene(frame)) {
            if let Some(video) = &mut video {
                video.frame(frame, &scene).map_err(std::io::Error::other)?;
            }
            #[cfg(feature = "rerun")]
            if let Some(recording) = &mut recording {
                recording
                    .frame(frame, &scene)
                    .map_err(std::io::Error::other)?;
            }
        }
        serde_json::to_writer(&mut lines, frame).map_err(std::io::Error::other)?;
        lines.write_all(b"\n")
    })?;
    lines.flush()?;
    drop(lines);
    #[cfg(feature = "rerun")]
    if let Some(recording) = recording {
        recording.finish()?;
    }
    std::fs::rename(&partial, &frames_path)?;
    if let Some(calib) = sequence.calibration(0) {
        let tr = calib.cam0_from_velo();
        let cam0: Vec<_> = summary
            .trajectory
            .iter()
            .map(|p| fusenav_core::se3::cam0_pose_from_velo_pose(p, &tr))
            .collect();
        fusenav_kitti::poses::write_poses(&out.join("trajectory.txt"), &cam0)?;
    }
    let mut json = serde_json::to_value(&summary)?;
    json["peak_rss_mb"] = serde_json::json!(peak_rss_mb());
    fusenav_core::atomic::write(
        &out.join("summary.json"),
        &serde_json::to_vec_pretty(&json)?,
    )?;
    let fps = summary.fps.map_or_else(
        || {
            format!(
                "FPS not measured (the first {} decisions are warm-up)",
                options.warmup_frames
            )
        },
        |fps| format!("{fps:.1} FPS (median)"),
    );
    println!(
        "{} frames: {} ok, {} degraded, {} skipped, {} dropped, {} faults; {fps}, {:.1} s",
        summary.frames,
        summary.ok,
        summary.degraded,
        summary.skipped,
        summary.dropped,
        summary.faults,
        summary.wall_secs
    );
    // Latencies are of the frames after the warm-up, as the FPS: none, no table.
    if summary.fps.is_some() {
        for (stage, p) in [
            ("read", &summary.read),
            ("preprocess", &summary.preprocess),
            ("model", &summary.model),
            ("total", &summary.total),
        ] {
            println!(
                "  {stage:<10} p50 {:6.1} ms  p99 {:6.1} ms",
                p.p50_ms, p.p99_ms
            );
        }
    }
    println!(
        "  peak RSS {:.0} MB; output in {}",
        peak_rss_mb().unwrap_or(0.0),
        out.display()
    );
    Ok(())
}

fn default_out(path: &Path) -> PathBuf {
    PathBuf::from("runs/stream").join(path.file_name().unwrap_or_default())
}
