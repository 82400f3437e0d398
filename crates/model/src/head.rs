//! The navigation decision head: from the fused features of the current
//! frame (the fast path), the temporal context, the goal and the motion
//! prior, it predicts the waypoints, the command, the relative pose, and
//! decodes the BEV feature map into the environment grid. The waypoints come
//! from TransFuser's autoregressive GRU, which reads the goal at every step.
//!
//! With a motion prior (LiDAR registration of the last two scans), the
//! waypoints are its constant-velocity extrapolation plus a learned
//! correction, and the relative pose is the prior: the network learns where
//! the driver deviates from keeping speed and heading, not the metric motion
//! itself, which global features of one frame cannot resolve to centimetres.

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::interpolate::{Interpolate2d, Interpolate2dConfig};
use burn::nn::{Gru, GruConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::relu;
use fusenav_core::nav::{BEV, BEV_CLASSES, COMMANDS, POSE_DOF, WAYPOINTS};

use crate::blocks::{ConvNorm, ConvNormConfig, Mlp, MlpConfig};
use crate::prior::{
    pose_on_prior, prior_features, prior_width, waypoints_on_prior, PriorTensors, WaypointBase,
};

/// Goals are about 30 m away (docs/targets.md): this scales them to about 1.
pub(crate) const GOAL_SCALE_M: f64 = 30.0;
/// Width of the prior's embedding in the trunk input.
const PRIOR_EMBEDDING: usize = 32;

#[derive(Config, Debug)]
pub struct HeadConfig {
    #[config(default = 128)]
    pub hidden: usize,
    #[config(default = 32)]
    pub bev_channels: usize,
}

#[derive(Module, Debug)]
pub struct DecisionHead {
    /// None when the head takes no motion prior.
    prior: Option<Linear>,
    trunk: Mlp,
    waypoints: WaypointDecoder,
    command: Linear,
    pose: Linear,
    bev_context: Linear,
    bev_decoder: BevDecoder,
    /// What the waypoints build on where there is a prior.
    #[module(skip)]
    base: WaypointBase,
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
    /// `dim`: width of the fused features; `context_dim`: of the temporal
    /// context, if any; `motions`: how many of the motions
    /// ([`crate::prior::MOTIONS`]) it reads, if it reads the motion prior;
    /// `base`: what its waypoints build on where there is a prior.
    pub fn init(
        &self,
        dim: usize,
        context_dim: Option<usize>,
        motions: Option<usize>,
        base: WaypointBase,
        device: &Device,
    ) -> DecisionHead {
        let prior_dim = if motions.is_some() {
            PRIOR_EMBEDDING
        } else {
            0
        };
        let input = dim + context_dim.unwrap_or(0) + 2 + prior_dim;
        let linear = |o: usize| LinearConfig::new(self.hidden, o).init(device);
        DecisionHead {
            prior: motions.map(|m| LinearConfig::new(prior_width(m), PRIOR_EMBEDDING).init(device)),
            trunk: MlpConfig::new(vec![input, self.hidden, self.hidden]).init(device),
            waypoints: WaypointDecoder::new(self.hidden, device),
            command: linear(COMMANDS),
            pose: linear(POSE_DOF),
            bev_context: linear(dim),
            bev_decoder: BevDecoderConfig::new(dim, self.bev_channels).init(device),
            base,
        }
    }
}

impl DecisionHead {
    /// `prior` is read only by a head built to take it.
    ///
    /// # Shapes
    /// `fused [B, D]`, `context [B, Dc]`, `goal [B, 2]`, `bev [B, D, 16, 16]` -> [`HeadOutput`]
    pub fn forward(
        &self,
        fused: Tensor<2>,
        context: Option<Tensor<2>>,
        goal: Tensor<2>,
        prior: &PriorTensors,
        bev: Tensor<4>,
    ) -> HeadOutput {
        let [b, _] = fused.dims();
        let goal = goal / GOAL_SCALE_M;
        let mut inputs = vec![fused];
        inputs.extend(context);
        inputs.push(goal.clone());
        let prior = self.prior.as_ref().map(|embed| {
            // The embedding reads as many motions as it was built for.
            let [width, _] = embed.weight.dims();
            inputs.push(relu(embed.forward(prior_features(prior, width))));
            prior
        });
        let trunk = self.trunk.forward(Tensor::cat(inputs, 1)); // [B, hidden]
        let steps = self.waypoints.forward(trunk.clone(), goal);
        let [_, d, _, _] = bev.dims();
        let context_map = self
            .bev_context
            .forward(trunk.clone())
            .reshape([b, d, 1, 1]);
        HeadOutput {
            waypoints: waypoints_on_prior(steps, prior, self.base),
            command_logits: self.command.forward(trunk.clone()),
            relative_pose: pose_on_prior(self.pose.forward(trunk), prior),
            bev_logits: self.bev_decoder.forward(bev + context_map),
        }
    }
}

/// TransFuser's autoregressive waypoint decoder: the GRU state starts at the
/// head's features, each step reads the offsets so far and the goal and
/// adds one.
#[derive(Module, Debug)]
pub struct WaypointDecoder {
    gru: Gru,
    step: Linear,
}

impl WaypointDecoder {
    pub fn new(hidden: usize, device: &Device) -> Self {
        Self {
            gru: GruConfig::new(4, hidden, true).init(device),
            step: LinearConfig::new(hidden, 2).init(device),
        }
    }

    /// # Shapes
    /// `features [B, H]`, `goal [B, 2]` (scaled) -> per-step offsets `[B, 10, 2]`
    pub fn forward(&self, features: Tensor<2>, goal: Tensor<2>) -> Tensor<3> {
        let [b, _] = features.dims();
        let mut state = features;
        let mut position = Tensor::zeros([b, 2], &state.device());
        let mut steps = Vec::with_capacity(WAYPOINTS);
        for _ in 0..WAYPOINTS {
            let input = Tensor::cat(vec![position.clone(), goal.clone()], 1).unsqueeze_dim(1); // [B, 1, 4]
            state = self.gru.forward(input, Some(state)).squeeze_dim(1);
            let step = self.step.forward(state.clone());
            position = position + step.clone();
            steps.push(step);
        }
        Tensor::stack(steps, 1)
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
            up_half: interpolate(BEV.cells / 2),
            up_full: interpolate(BEV.cells),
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
