//! The losses of the recipe: L1 on waypoints, cross-entropy on the command,
//! weighted L1 on the relative pose's translation and rotation, and
//! class-weighted cross-entropy on the BEV cells, and L1 of the reliability
//! scores towards each sensor's known health.

use burn::nn::loss::CrossEntropyLossConfig;
use burn::prelude::*;
use fusenav_model::NavOutput;

use crate::batch::TargetTensors;
use crate::config::LossWeights;

pub const LOSS_PARTS: usize = 6;

pub const LOSS_NAMES: [&str; LOSS_PARTS] = [
    "waypoints",
    "command",
    "pose_translation",
    "pose_rotation",
    "bev",
    "reliability",
];

/// The weighted sum, and each unweighted part.
pub struct Losses {
    pub total: Tensor<1>,
    pub parts: [Tensor<1>; LOSS_PARTS],
}

pub fn losses(output: &NavOutput, targets: &TargetTensors, weights: &LossWeights) -> Losses {
    let device = output.waypoints.device();
    let waypoints = (output.waypoints.clone() - targets.waypoints.clone())
        .abs()
        .mean();
    let command = CrossEntropyLossConfig::new()
        .init(&device)
        .forward(output.command_logits.clone(), targets.command.clone());
    let [b, _] = output.relative_pose.dims();
    let pose_error = (output.relative_pose.clone() - targets.relative_pose.clone()).abs();
    let translation = pose_error.clone().slice([0..b, 0..3]).mean();
    let rotation = pose_error.slice([0..b, 3..6]).mean();
    let [_, classes, rows, cols] = output.bev_logits.dims();
    // [B, C, H, W] -> [B * H * W, C], cells in row-major order like the targets.
    let bev_logits = output
        .bev_logits
        .clone()
        .permute([0, 2, 3, 1])
        .reshape([b * rows * cols, classes]);
    let bev = CrossEntropyLossConfig::new()
        .with_weights(Some(weights.bev_class_weights.to_vec()))
        .init(&device)
        .forward(bev_logits, targets.bev.clone());
    let reliability = (output.reliability.clone() - targets.health.clone())
        .abs()
        .mean();
    let total = waypoints.clone() * weights.waypoints
        + command.clone() * weights.command
        + translation.clone() * weights.pose_translation
        + rotation.clone() * weights.pose_rotation
        + bev.clone() * weights.bev
        + reliability.clone() * weights.reliability;
    Losses {
        total,
        parts: [waypoints, command, translation, rotation, bev, reliability],
    }
}

/// The value of a one-element tensor; NaN if it cannot be read.
pub fn scalar(t: Tensor<1>) -> f32 {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .unwrap_or(f32::NAN)
}
