//! A tiny generated dataset (procedural drives, small images and scans) and
//! a quick training config over it.

#![allow(dead_code)]

use std::path::Path;

use fusenav_kitti::dataset::{CustomSplit, DatasetConfig, Split};
use fusenav_synth::{SequenceConfig, SynthConfig, TrajectorySource};
use fusenav_train::config::{ModelChoice, ModelKind, Recipe};
use fusenav_train::TrainConfig;

/// Three procedural sequences of 27 frames: 00 and 01 train (4 samples
/// each), 02 validates.
pub fn tiny_dataset(root: &Path) {
    let mut config = SynthConfig::default();
    config.camera.scale = 0.25;
    config.lidar.beams = 16;
    config.lidar.azimuth_steps = 256;
    config.sequences = ["00", "01", "02"]
        .iter()
        .map(|id| SequenceConfig {
            id: id.to_string(),
            source: TrajectorySource::Procedural,
            frames: 27,
            ..SequenceConfig::default()
        })
        .collect();
    fusenav_synth::generate(&config, root, &mut |_| std::ops::ControlFlow::Continue(())).unwrap();
}

pub fn tiny_config(root: &Path) -> TrainConfig {
    TrainConfig {
        model: ModelChoice {
            kind: ModelKind::Fusion,
            variant: "full".into(),
            motion_prior: true,
            motion_history: fusenav_model::prior::MOTIONS,
            accelerated_base: true,
            goal_arc_base: true,
            light_head: true,
        },
        dataset: DatasetConfig {
            root: root.to_path_buf(),
            split: Split::Custom(CustomSplit {
                train: vec!["00".into(), "01".into()],
                val: vec!["02".into()],
                test: vec![],
            }),
            window: Default::default(),
        },
        recipe: Recipe {
            batch_size: 2,
            max_epochs: 2,
            warmup_steps: 2,
            workers: 1,
            ..Recipe::default()
        },
        loss: Default::default(),
        augment: Default::default(),
    }
}
