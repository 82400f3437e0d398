//! `fusenav run`: a sequence streamed through the network frame by frame,
//! as a robot would, with a JSON line a frame and a summary at the end.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::prelude::*;
use fusenav_core::se3;
use fusenav_data::targets::goal_at;
use fusenav_data::FrameData;
use fusenav_kitti::times::TimeCheck;
use fusenav_model::batch::PriorTensors;
use fusenav_model::{FrameInput, FrameTensors, NavBatch, NavSample, StreamState};
use fusenav_points::{PreprocessConfig, ScanOdometry};
use fusenav_runtime::{run, Decision, Policy, Preprocess, RunOptions};
use fusenav_train::predictor::predictions;
use fusenav_train::Network;

use super::video::{Scenes, Video};

/// The goal the planner gives when the sequence has no poses: 30 m straight ahead.
const DEFAULT_GOAL: [f32; 2] = [30.0, 0.0];

struct NetworkInput {
    preprocess: PreprocessConfig,
    /// Goals from the sequence's poses, where it has them.
    goals: Option<Vec<[f32; 2]>>,
    /// Registers each scan onto the last one seen: the motion prior.
    odometry: ScanOdometry,
}

/// What the policy reads of a frame: the network input, the goal and the
/// motion prior.
type StreamInput = (FrameInput, [f32; 2], Option<[f32; 6]>);

impl NetworkInput {
    /// The frame's scan registered onto the last one seen; over a gap of
    /// dropped or scanless frames, the mean motion of one frame.
    fn motion_prior(&mut self, frame: &FrameData) -> Option<[f32; 6]> {
        let scan = frame.scan.present()?;
        let motion = self.odometry.next(frame.index, &scan.points)?;
        Some(se3::relative_pose_vector(&motion))
    }
}

impl Preprocess for NetworkInput {
    type Input = StreamInput;

    fn prepare(&mut self, frame: &FrameData) -> Result<Self::Input, String> {
        let projection = frame
            .projection
            .ok_or("no calibration to project the points with")?;
        let input = FrameInput::from_sensors(
            frame.image.present(),
            frame.scan.present(),
            &projection,
            &self.preprocess,
        )
        .map_err(|e| e.to_string())?;
        let goal = self
            .goals
            .as_ref()
            .and_then(|g| g.get(frame.index).copied())
            .unwrap_or(DEFAULT_GOAL);
        Ok((input, goal, self.motion_prior(frame)))
    }
}

struct StreamingNetwork {
    network: Network,
    state: Option<StreamState>,
    device: Device,
}

impl Policy for StreamingNetwork {
    type Input = StreamInput;

    fn step(&mut self, (frame, goal, motion_prior): Self::Input) -> Result<Decision, String> {
        let output = match &self.network {
            Network::Fusion { model, .. } => {
                let frames = FrameTensors::from_frames(&[&frame], &self.device)
                    .map_err(|e| e.to_string())?;
                let goal = Tensor::from_data(TensorData::new(goal.to_vec(), [1, 2]), &self.device);
                let prior = PriorTensors::new(&[motion_prior], &self.device);
                let (output, state) =
                    model.step(&frames, goal, &prior, self.state.take().unwrap_or_default());
                self.state = Some(state);
                output
            }
            network => {
                let batch = NavBatch::from_samples(
                    &[NavSample {
                        frames: vec![frame],
                        goal,
                        motion_prior,
                    }],
                    &self.device,
                )
                .map_err(|e| e.to_string())?;
                network.forward(&batch)
            }
        };
        let p = predictions(output)
            .pop()
            .ok_or("the network returned no prediction")?;
        Ok(Decision {
            waypoints: p.waypoints,
            command: p.command,
            relative_pose: p.relative_pose,
            reliability: p.reliability.unwrap_or_default(),
            fusion_weights: p.fusion_weights.unwrap_or_default(),
            bev: p.bev,
        })
    }
}

/// Peak resident memory of this process, from the kernel.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

pub fn run_sequence(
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
    let network = Network::valid(
        &Network::load(model, device).with_context(|| format!("loading {}", model.display()))?,
    );
    let sequence = fusenav_kitti::sequence::discover_with(path, TimeCheck::Lenient)?
        .into_iter()
        .next()
        .with_context(|| format!("{}: no sequence", path.display()))?;
    let goals = sequence
        .velo_poses()
        .map(|poses| (0..poses.len()).map(|t| goal_at(&poses, t)).collect());
    let preprocess = network.preprocess_config();
    let mut prep = NetworkInput {
        odometry: ScanOdometry::new(preprocess.registration.clone()),
        preprocess,
        goals,
    };
    let mut policy = StreamingNetwork {
        network,
        state: None,
        device: device.clone(),
    };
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
    let summary = run(&sequence, &mut prep, &mut policy, options, &mut |frame| {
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
    println!(
        "  peak RSS {:.0} MB; output in {}",
        peak_rss_mb().unwrap_or(0.0),
        out.display()
    );
    Ok(())
}

pub fn default_out(path: &Path) -> PathBuf {
    PathBuf::from("runs/stream").join(path.file_name().unwrap_or_default())
}
