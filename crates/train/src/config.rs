//! The training config (TOML): the model, the dataset, the recipe, the loss
//! weights and the augmentations. Every field but the dataset root has the
//! paper's default.

use std::path::Path;

use fusenav_data::augment::AugmentConfig;
use fusenav_kitti::dataset::DatasetConfig;
pub use fusenav_model::ModelKind;
use serde::{Deserialize, Serialize};

use crate::error::TrainError;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub model: ModelChoice,
    pub dataset: DatasetConfig,
    #[serde(default)]
    pub recipe: Recipe,
    #[serde(default)]
    pub loss: LossWeights,
    #[serde(default)]
    pub augment: AugmentConfig,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelChoice {
    pub kind: ModelKind,
    /// For `fusion`: full, no-transformer, plain-pointnet, fixed-fusion,
    /// no-temporal, camera-only, lidar-only.
    #[serde(default = "default_variant")]
    pub variant: String,
    /// For `fusion`: whether the head reads the LiDAR motion prior.
    #[serde(default = "default_motion_prior")]
    pub motion_prior: bool,
    /// How many motions the network reads: the prior, then the changes of
    /// motion into it (1..=8; `fusenav_model::prior::MOTIONS`).
    #[serde(default = "default_motion_history")]
    pub motion_history: usize,
    /// Whether the waypoints build on the accelerated extrapolation of the
    /// motions (`fusenav_model::FusionNetConfig::accelerated_base`).
    #[serde(default = "default_accelerated_base")]
    pub accelerated_base: bool,
    /// Whether that base follows the arc to the goal point rather than the
    /// motions' turn (`fusenav_model::FusionNetConfig::goal_arc_base`).
    #[serde(default = "default_goal_arc_base")]
    pub goal_arc_base: bool,
    /// For `fusion` with a camera: whether the network reads the next
    /// traffic light's state with a light head taught from the data's
    /// labels (`fusenav_model::light_head`); one initialised from a saved
    /// network without a head gains one.
    #[serde(default)]
    pub light_head: bool,
}

impl ModelChoice {
    /// A freshly initialised network of this choice.
    pub fn network(
        &self,
        device: &burn::prelude::Device,
    ) -> Result<fusenav_model::Network, fusenav_model::ModelError> {
        fusenav_model::Network::new(
            self.kind,
            &self.variant,
            self.motion_prior,
            self.motion_history,
            self.waypoint_base(),
            device,
        )
    }

    /// What the network's waypoints build on.
    pub fn waypoint_base(&self) -> fusenav_model::prior::WaypointBase {
        fusenav_model::prior::WaypointBase::from_flags(
            Some(self.accelerated_base),
            Some(self.goal_arc_base),
        )
    }
}

fn default_variant() -> String {
    "full".into()
}

fn default_motion_prior() -> bool {
    true
}

fn default_accelerated_base() -> bool {
    true
}

fn default_goal_arc_base() -> bool {
    true
}

fn default_motion_history() -> usize {
    fusenav_model::prior::MOTIONS
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Recipe {
    pub batch_size: usize,
    pub learning_rate: f64,
    /// The cosine schedule ends here.
    pub min_learning_rate: f64,
    /// Linear warm-up from a tenth of the rate, in optimiser steps.
    pub warmup_steps: usize,
    pub max_epochs: usize,
    /// Stop after this many epochs without a better validation loss.
    pub patience: usize,
    /// Clip the gradient's global L2 norm to this.
    pub grad_clip_norm: f32,
    pub weight_decay: f32,
    pub seed: u64,
    /// Threads that load and preprocess samples while the step runs.
    pub workers: usize,
    /// A wall-clock budget: no new epoch starts after it.
    pub time_budget_minutes: Option<f64>,
    /// Within an epoch, checkpoint the run at most this many minutes
    /// apart, so that a stopped run loses at most that much (0: after
    /// every step).
    pub checkpoint_minutes: f64,
    /// Shuffle blocks of this many consecutive samples, some at a time
    /// (1: a plain shuffle): a dataset larger than the page cache is then
    /// read from disk about once an epoch rather than a dozen times.
    pub shuffle_block: usize,
    /// Batches take runs of this many consecutive samples of a drive (1:
    /// single samples), augmented alike: their windows share all frames
    /// but one, and each frame is encoded once a step, not `T` times.
    pub consecutive_samples: usize,
    /// Use at most this many training / validation samples (quick runs).
    pub max_train_samples: Option<usize>,
    pub max_val_samples: Option<usize>,
    /// Which parameters the optimiser moves: `all`, or `reliability`, the
    /// reliability scorers alone, the branches frozen in validation mode (a
    /// calibration of a trained network towards the known health; set the
    /// other loss weights to 0 so that the validation loss is the same).
    pub trained_parameters: TrainedParameters,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrainedParameters {
    #[default]
    All,
    Reliability,
}

impl Default for Recipe {
    fn default() -> Self {
        Self {
            batch_size: 16,
            learning_rate: 1e-3,
            min_learning_rate: 1e-5,
            warmup_steps: 100,
            max_epochs: 100,
            patience: 10,
            grad_clip_norm: 10.0,
            weight_decay: 1e-4,
            seed: 2024,
            workers: 2,
            time_budget_minutes: None,
            checkpoint_minutes: 5.0,
            shuffle_block: 1,
            consecutive_samples: 1,
            max_train_samples: None,
            max_val_samples: None,
            trained_parameters: TrainedParameters::All,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LossWeights {
    /// L1 on the waypoints, metres.
    pub waypoints: f32,
    /// The weight of the lateral (y) coordinate in that L1, the forward
    /// one's being 1: a plan off the lane by a little meets the cyclist
    /// beside it, one off by as much along the road does not.
    pub waypoints_lateral: f32,
    /// How much more a sample's waypoint L1 weighs per m/s of speed change
    /// its plan asks for (up to 3 m/s): the starts and stops that a model
    /// copying its present speed misses (0: every sample alike).
    pub waypoints_speed_change: f32,
    /// Cross-entropy on the command.
    pub command: f32,
    /// L1 on the relative pose's translation (m) and rotation (rad).
    pub pose_translation: f32,
    pub pose_rotation: f32,
    /// Cross-entropy on the BEV cells, with per-class weights (free, static, dynamic).
    pub bev: f32,
    pub bev_class_weights: [f32; 3],
    /// The divergence of the reliability scores from each sensor's known
    /// health (1, or lower under a training corruption): the navigation
    /// losses alone leave the scores where a degraded sensor is still present.
    pub reliability: f32,
    /// Cross-entropy on the next light's state (none, green, amber, red),
    /// with per-class weights, where the network has a light head.
    pub light: f32,
    pub light_class_weights: [f32; fusenav_model::light_head::LIGHT_CLASSES],
}

impl Default for LossWeights {
    fn default() -> Self {
        Self {
            waypoints: 1.0,
            waypoints_lateral: 1.0,
            waypoints_speed_change: 0.0,
            command: 0.5,
            pose_translation: 2.0,
            pose_rotation: 20.0,
            bev: 0.5,
            bev_class_weights: [1.0, 3.0, 6.0],
            reliability: 0.5,
            light: 0.5,
            // Amber is the rarest (6 % of the default data's frames) and
            // the state the expert's decision turns on.
            light_class_weights: [1.0, 1.0, 2.0, 1.0],
        }
    }
}

impl TrainConfig {
    pub fn from_toml(path: &Path, text: &str) -> Result<Self, TrainError> {
        toml::from_str(text).map_err(|e| TrainError::Config {
            path: path.to_path_buf(),
            what: e.to_string(),
        })
    }

    pub fn read(path: &Path) -> Result<Self, TrainError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrainError::Config {
            path: path.to_path_buf(),
            what: e.to_string(),
        })?;
        Self::from_toml(path, &text)
    }
}
