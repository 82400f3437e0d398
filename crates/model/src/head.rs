//! The navigation decision head: from the fused features of the current
//! frame (the fast path), the temporal context and the goal, it predicts the
//! waypoints, the command, the relative pose, and decodes the BEV feature
//! map into the environment grid.

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::interpolate::{Interpolate2d, Interpolate2dConfig};
use burn::nn::{Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::relu;
use fusenav_points::BEV_GRID;

use crate::blocks::{ConvNorm, ConvNormConfig, Mlp, MlpConfig};

pub const WAYPOINTS: usize = 10;
/// {straight, left, right, stop}.
pub const COMMANDS: usize = 4;
/// Translation (3) and rotation vector (3).
pub const POSE_DOF: usize = 6;
/// {free, static obstacle, dynamic obstacle}.
pub const BEV_CLASSES: usize = 3;
/// Goals are about 30 m away (SPEC 2): this scales them to about 1.
const GOAL_SCALE_M: f64 = 30.0;
/// Waypoints are 0.2 s apart: a step of 2 m is 36 km/h.
const WAYPOINT_STEP_M: f64 = 2.0;

#[derive(Config, Debug)]
pub struct HeadConfig {
    #[config(default = 128)]
    pub hidden: usize,
    #[config(default = 32)]
    pub bev_channels: usize,
}

#[derive(Module, Debug)]
pub struct DecisionHead {
    trunk: Mlp,
    waypoints: Linear,
    command: Linear,
    pose: Linear,
    bev_context: Linear,
    bev_decoder: BevDecoder,
}

#[derive(Module, Debug)]
pub struct BevDecoder {
    reduce: ConvNorm,
    refine: ConvNorm,
    classify: Conv2d,
    up_half: Interpolate2d,
    up_full: Interpolate2d,
}

/// The head's predictions for `B` samples.
#[derive(Clone, Debug)]
pub struct HeadOutput {
    /// `[B, 10, 2]` ego metres.
    pub waypoints: Tensor<3>,
    /// `[B, 4]`.
    pub command_logits: Tensor<2>,
    /// `[B, 6]` translation (m), rotation vector (rad).
    pub relative_pose: Tensor<2>,
    /// `[B, 3, 64, 64]`.
    pub bev_logits: Tensor<4>,
}

impl HeadConfig {
    /// `dim`: width of the fused features; `context_dim`: of the temporal context, if any.
    pub fn init(&self, dim: usize, context_dim: Option<usize>, device: &Device) -> DecisionHead {
        let input = dim + context_dim.unwrap_or(0) + 2;
        let linear = |o: usize| LinearConfig::new(self.hidden, o).init(device);
        DecisionHead {
            trunk: MlpConfig::new(vec![input, self.hidden, self.hidden]).init(device),
            waypoints: linear(2 * WAYPOINTS),
            command: linear(COMMANDS),
            pose: linear(POSE_DOF),
            bev_context: linear(dim),
            bev_decoder: BevDecoderConfig::new(dim, self.bev_channels).init(device),
        }
    }
}

impl DecisionHead {
    /// # Shapes
    /// `fused [B, D]`, `context [B, Dc]`, `goal [B, 2]`, `bev [B, D, 16, 16]` -> [`HeadOutput`]
    pub fn forward(
        &self,
        fused: Tensor<2>,
        context: Option<Tensor<2>>,
        goal: Tensor<2>,
        bev: Tensor<4>,
    ) -> HeadOutput {
        let [b, _] = fused.dims();
        let mut inputs = vec![fused];
        inputs.extend(context);
        inputs.push(goal / GOAL_SCALE_M);
        let trunk = self.trunk.forward(Tensor::cat(inputs, 1)); // [B, hidden]
        let steps = self
            .waypoints
            .forward(trunk.clone())
            .reshape([b, WAYPOINTS, 2])
            * WAYPOINT_STEP_M;
        let [_, d, _, _] = bev.dims();
        let context_map = self
            .bev_context
            .forward(trunk.clone())
            .reshape([b, d, 1, 1]);
        HeadOutput {
            waypoints: steps.cumsum(1),
            command_logits: self.command.forward(trunk.clone()),
            relative_pose: self.pose.forward(trunk),
            bev_logits: self.bev_decoder.forward(bev + context_map),
        }
    }
}

/// Decodes a coarse BEV feature map into the 64 x 64 class logits.
#[derive(Config, Debug)]
pub struct BevDecoderConfig {
    pub channels_in: usize,
    pub channels: usize,
}

impl BevDecoderConfig {
    pub fn init(&self, device: &Device) -> BevDecoder {
        let interpolate = |size: usize| {
            Interpolate2dConfig::new()
                .with_output_size(Some([size, size]))
                .init()
        };
        BevDecoder {
            reduce: ConvNormConfig::new(self.channels_in, self.channels)
                .with_kernel(1)
                .init(device),
            refine: ConvNormConfig::new(self.channels, self.channels / 2).init(device),
            classify: Conv2dConfig::new([self.channels / 2, BEV_CLASSES], [3, 3])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device),
            up_half: interpolate(BEV_GRID.cells / 2),
            up_full: interpolate(BEV_GRID.cells),
        }
    }
}

impl BevDecoder {
    /// # Shapes
    /// `[B, C, h, w] -> [B, 3, 64, 64]`
    pub fn forward(&self, bev: Tensor<4>) -> Tensor<4> {
        let x = self.up_half.forward(relu(self.reduce.forward(bev))); // [B, C, 32, 32]
        let x = self.up_full.forward(relu(self.refine.forward(x))); // [B, C / 2, 64, 64]
        self.classify.forward(x)
    }
}
