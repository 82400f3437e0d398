//! One inference path: what `fusenav eval` scores for a frame is what
//! `fusenav run` decides for it, on a generated sequence, with the shipped
//! model (same frame preparation, motion prior and temporal window), and
//! what it decides for runs of consecutive samples read and encoded
//! together is what it decides for each sample alone.

use std::path::Path;
use std::sync::Arc;

use burn::prelude::*;
use fusenav_data::targets::goal_at;
use fusenav_data::{Predictor, SampleData, SampleSet};
use fusenav_eval::{evaluate, Decision, EvalOptions};
use fusenav_kitti::dataset::{CustomSplit, DatasetConfig, Part, Split};
use fusenav_model::{Network, NetworkPredictor};
use fusenav_runtime::{run, NetworkInput, RunOptions, StreamingNetwork};
use fusenav_synth::{SequenceConfig, SynthConfig, TrajectorySource};

fn generate(root: &Path, frames: usize) {
    let mut config = SynthConfig::default();
    config.camera.scale = 0.35;
    config.lidar.beams = 32;
    config.lidar.azimuth_steps = 720;
    config.sequences = vec![SequenceConfig {
        id: "00".into(),
        source: TrajectorySource::Procedural,
        frames,
        ..SequenceConfig::default()
    }];
    fusenav_synth::generate(&config, root, &mut |_| std::ops::ControlFlow::Continue(())).unwrap();
}

/// The network deciding each sample alone (the predictor's default for runs).
struct SampleBySample(NetworkPredictor);

impl Predictor for SampleBySample {
    fn name(&self) -> String {
        self.0.name()
    }

    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Decision>, String> {
        self.0.predict(samples)
    }
}

#[test]
fn eval_and_run_decide_the_same_for_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    generate(dir.path(), 56);
    let device = Device::flex();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/full");
    let network = Network::load(&model, &device).expect("the shipped model models/full");

    let dataset = DatasetConfig {
        root: dir.path().to_path_buf(),
        split: Split::Custom(CustomSplit {
            train: vec![],
            val: vec![],
            test: vec!["00".into()],
        }),
        window: Default::default(),
    };
    let set = Arc::new(SampleSet::open(&dataset, Part::Test).unwrap());
    let mut predictor = NetworkPredictor::new(&network, &device, 8);
    let options = EvalOptions {
        consecutive: 4,
        ..EvalOptions::default()
    };
    let evaluated = evaluate(set.clone(), &mut predictor, &options, &mut |_, _| {}).unwrap();
    assert!(
        evaluated.frames.len() >= 30,
        "{} frames",
        evaluated.frames.len()
    );
    let mut alone = SampleBySample(NetworkPredictor::new(&network, &device, 8));
    let each_alone = evaluate(set, &mut alone, &options, &mut |_, _| {}).unwrap();
    assert_eq!(each_alone.frames.len(), evaluated.frames.len());
    for (a, b) in each_alone.frames.iter().zip(&evaluated.frames) {
        assert_eq!((&a.sequence, a.frame), (&b.sequence, b.frame));
        assert_eq!(a.prediction.command, b.prediction.command);
        for (x, y) in a
            .prediction
            .waypoints
            .iter()
            .flatten()
            .chain(&a.prediction.relative_pose)
            .zip(
                b.prediction
                    .waypoints
                    .iter()
                    .flatten()
                    .chain(&b.prediction.relative_pose),
            )
        {
            assert!(
                (x - y).abs() < 1e-5,
                "frame {}: {x} alone, {y} in a run",
                a.frame
            );
        }
        assert_eq!(a.extrapolable, b.extrapolable);
    }

    let sequence = fusenav_kitti::sequence::discover(&dir.path().join("sequences/00"))
        .unwrap()
        .remove(0);
    let poses = sequence.velo_poses().expect("generated poses");
    let goals = (0..poses.len()).map(|t| goal_at(&poses, t)).collect();
    let mut streamed = Vec::new();
    run(
        &sequence,
        &mut NetworkInput::new(&network, Some(goals)),
        &mut StreamingNetwork::new(&network, &device),
        &RunOptions {
            warmup_frames: 0,
            ..RunOptions::default()
        },
        &mut |frame| {
            streamed.push(frame.decision.clone());
            Ok(())
        },
    )
    .unwrap();

    let mut worst: f32 = 0.0;
    for frame in &evaluated.frames {
        let ran = streamed[frame.frame]
            .as_ref()
            .unwrap_or_else(|| panic!("run decided nothing for frame {}", frame.frame));
        let scored = &frame.prediction;
        for (a, b) in ran
            .waypoints
            .iter()
            .flatten()
            .zip(scored.waypoints.iter().flatten())
        {
            let diff = (a - b).abs();
            // NaN fails the comparison.
            assert!(
                diff < 1e-4,
                "frame {}: waypoints {a} against {b}",
                frame.frame
            );
            worst = worst.max(diff);
        }
        assert_eq!(ran.command, scored.command, "frame {}", frame.frame);
        for (a, b) in ran.relative_pose.iter().zip(&scored.relative_pose) {
            assert!(
                (a - b).abs() < 1e-5,
                "frame {}: pose {a} against {b}",
                frame.frame
            );
        }
    }
    eprintln!(
        "{} frames, largest waypoint difference {worst:e} m",
        evaluated.frames.len()
    );
}
