//! What every navigation model returns, so that training and evaluation
//! treat the fusion network and its peers alike.

use burn::prelude::*;

use crate::batch::NavBatch;
use crate::fusion::FusedFrame;
use crate::head::HeadOutput;

#[derive(Clone, Debug)]
pub struct NavOutput {
    /// `[B, 10, 2]` ego (x, y) metres of frames t + 2k, k = 1..10.
    pub waypoints: Tensor<3>,
    /// `[B, 4]` over {straight, left, right, stop}.
    pub command_logits: Tensor<2>,
    /// `[B, 6]` dT_t = T_{t-1}^-1 T_t: translation (m), rotation vector (rad).
    pub relative_pose: Tensor<2>,
    /// `[B, 3, 64, 64]` over {free, static, dynamic}; cell convention of `fusenav_points::bev`.
    pub bev_logits: Tensor<4>,
    /// `[B, 2]` (camera, LiDAR) reliability scores of frame t.
    pub reliability: Tensor<2>,
    /// `[B, 2]` the logits of the reliability scores, where they are learned.
    pub reliability_logits: Option<Tensor<2>>,
    /// `[B, 2]` (camera, LiDAR) fusion weights of frame t.
    pub fusion_weights: Tensor<2>,
    /// `[B, 4]` over [`crate::light_head::LIGHT_CLASS_NAMES`], where the
    /// network has a light head.
    pub light_logits: Option<Tensor<2>>,
}

impl NavOutput {
    /// The head's predictions beside the frame's reliability and fusion
    /// weights.
    pub fn new(
        head: HeadOutput,
        reliability: Tensor<2>,
        reliability_logits: Option<Tensor<2>>,
        fusion_weights: Tensor<2>,
    ) -> Self {
        Self {
            waypoints: head.waypoints,
            command_logits: head.command_logits,
            relative_pose: head.relative_pose,
            bev_logits: head.bev_logits,
            reliability,
            reliability_logits,
            fusion_weights,
            light_logits: None,
        }
    }

    /// The head's predictions for frame t, beside what the fusion found in it.
    pub fn of_frame(head: HeadOutput, frame: FusedFrame) -> Self {
        Self {
            light_logits: frame.light_logits,
            ..Self::new(
                head,
                frame.reliability,
                frame.reliability_logits,
                frame.fusion_weights,
            )
        }
    }
}

/// A model that maps a batch of `T`-frame samples to predictions for the
/// last frame of each.
pub trait NavModel {
    fn predict(&self, batch: &NavBatch) -> NavOutput;
}
