//! A TransFuser-style peer (Chitta et al., 2022), sized like the fusion
//! network: an image CNN and a LiDAR BEV CNN (points rasterised into a
//! height histogram), fused by a Transformer over pooled tokens of both at
//! several scales, and a GRU decoding the waypoints. Single-frame: it reads
//! the last frame of each sample. Its reliability output is the presence
//! flags and its fusion weights are fixed, as it has no such mechanism.

use burn::module::Param;
use burn::nn::interpolate::{Interpolate2d, Interpolate2dConfig};
use burn::nn::transformer::{
    TransformerEncoder, TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;
use burn::tensor::module::adaptive_avg_pool2d;
use fusenav_core::nav::{COMMANDS, POSE_DOF};
use fusenav_points::BEV_HISTOGRAM_CHANNELS;

use crate::batch::NavBatch;
use crate::blocks::{ConvNorm, ConvNormConfig, ResidualBlock, ResidualBlockConfig};
use crate::config::motions_read;
use crate::head::{BevDecoder, BevDecoderConfig, HeadOutput, WaypointDecoder, GOAL_SCALE_M};
use crate::input::{IMAGE_HEIGHT, IMAGE_WIDTH};
use crate::output::{NavModel, NavOutput};
use crate::prior::{pose_on_prior, prior_features, prior_width, waypoints_on_prior, WaypointBase};

/// Tokens each stream is pooled to before a fusion Transformer.
const IMAGE_ANCHORS: [usize; 2] = [4, 13];
const BEV_ANCHORS: [usize; 2] = [4, 4];

#[derive(Config, Debug)]
pub struct TransFuserConfig {
    /// Channels of both streams after each stage (strides 4, 8, 16 of the
    /// image; 2, 4, 8 of the 64 x 64 BEV grid).
    #[config(default = "[24, 48, 64]")]
    pub channels: [usize; 3],
    /// Stages (0-based) after which the streams are fused.
    #[config(default = "vec![1, 2]")]
    pub fused_stages: Vec<usize>,
    #[config(default = 2)]
    pub heads: usize,
    #[config(default = 128)]
    pub hidden: usize,
    #[config(default = 32)]
    pub bev_channels: usize,
    /// How many motions the join reads ([`FusionNetConfig::motion_history`]).
    ///
    /// [`FusionNetConfig::motion_history`]: crate::FusionNetConfig::motion_history
    pub motion_history: Option<usize>,
    /// Whether the waypoints build on the accelerated extrapolation of the
    /// motions ([`crate::prior::accelerated_positions`]) rather than on
    /// constant velocity; None (constant velocity) in checkpoints written
    /// before this field.
    pub accelerated_base: Option<bool>,
    /// As [`FusionNetConfig::goal_arc_base`].
    ///
    /// [`FusionNetConfig::goal_arc_base`]: crate::FusionNetConfig::goal_arc_base
    pub goal_arc_base: Option<bool>,
}

#[derive(Module, Debug)]
pub struct TransFuser {
    image_stem: ConvNorm,
    image_stages: Vec<ResidualBlock>,
    bev_stages: Vec<ResidualBlock>,
    /// One per stage; None where the stage is not fused.
    fusers: Vec<Option<ScaleFusion>>,
    join: Linear,
    waypoints: WaypointDecoder,
    command: Linear,
    pose: Linear,
    bev_decoder: BevDecoder,
    #[module(skip)]
    base: WaypointBase,
}

/// A Transformer over the pooled tokens of both streams at one scale; its
/// output is upsampled back and added to each stream.
#[derive(Module, Debug)]
pub struct ScaleFusion {
    position: Param<Tensor<3>>,
    encoder: TransformerEncoder,
    image_up: Interpolate2d,
    bev_up: Interpolate2d,
}

impl TransFuserConfig {
    pub fn init(&self, device: &Device) -> TransFuser {
        let stages = |first: usize| {
            let mut c_in = first;
            self.channels
                .iter()
                .map(|&c| {
                    let block = ResidualBlockConfig::new(c_in, c)
                        .with_stride(2)
                        .init(device);
                    c_in = c;
                    block
                })
                .collect::<Vec<_>>()
        };
        let tokens = IMAGE_ANCHORS[0] * IMAGE_ANCHORS[1] + BEV_ANCHORS[0] * BEV_ANCHORS[1];
        let fusers = self
            .channels
            .iter()
            .enumerate()
            .map(|(stage, &c)| {
                let image_size = [IMAGE_HEIGHT / (4 << stage), IMAGE_WIDTH / (4 << stage)];
                let bev_size = 64 / (2 << stage);
                self.fused_stages.contains(&stage).then(|| ScaleFusion {
                    position: Param::from_tensor(Tensor::random(
                        [1, tokens, c],
                        burn::tensor::Distribution::Normal(0.0, 0.02),
                        device,
                    )),
                    encoder: TransformerEncoderConfig::new(c, 2 * c, self.heads, 1)
                        .with_norm_first(true)
                        .init(device),
                    image_up: Interpolate2dConfig::new()
                        .with_output_size(Some(image_size))
                        .init(),
                    bev_up: Interpolate2dConfig::new()
                        .with_output_size(Some([bev_size, bev_size]))
                        .init(),
                })
            })
            .collect();
        let last = self.channels[2];
        TransFuser {
            image_stem: ConvNormConfig::new(3, 16).with_stride(2).init(device),
            image_stages: stages(16),
            bev_stages: stages(BEV_HISTOGRAM_CHANNELS),
            fusers,
            join: LinearConfig::new(
                2 * last + prior_width(motions_read(self.motion_history)),
                self.hidden,
            )
            .init(device),
            waypoints: WaypointDecoder::new(self.hidden, device),
            command: LinearConfig::new(self.hidden, COMMANDS).init(device),
            pose: LinearConfig::new(self.hidden, POSE_DOF).init(device),
            bev_decoder: BevDecoderConfig::new(last, self.bev_channels).init(device),
            base: WaypointBase::from_flags(self.accelerated_base, self.goal_arc_base),
        }
    }

    /// Checks what `init` would otherwise panic on.
    pub fn validate(&self) -> Result<(), crate::ModelError> {
        use crate::config::{check_motion_history, check_sizes, MAX_WIDTH};
        check_sizes(
            &[
                ("channels[0]", self.channels[0]),
                ("channels[1]", self.channels[1]),
                ("channels[2]", self.channels[2]),
                ("heads", self.heads),
                ("hidden", self.hidden),
                // The BEV decoder's refining layer is half as wide.
                ("bev_channels / 2", self.bev_channels / 2),
            ],
            MAX_WIDTH,
        )?;
        check_motion_history(self.motion_history)?;
        if self.channels.iter().any(|c| c % self.heads != 0)
            || self.fused_stages.iter().any(|&s| s > 2)
        {
            return Err(crate::ModelError::Config(
                "TransFuser: channels must divide by heads, fused stages be 0..=2".into(),
            ));
        }
        Ok(())
    }
}

impl TransFuser {
    /// # Shapes
    /// `B` samples of `T` frames (the last is read) -> [`NavOutput`] of `B`
    pub fn forward(&self, batch: &NavBatch) -> NavOutput {
        let frames = batch.step(batch.steps - 1);
        let mut image = relu(self.image_stem.forward(frames.images.clone())); // [B, 16, 64, 208]
        let mut bev = frames.bev_histogram.clone(); // [B, 2, 64, 64]
        for ((image_stage, bev_stage), fuser) in self
            .image_stages
            .iter()
            .zip(&self.bev_stages)
            .zip(&self.fusers)
        {
            image = image_stage.forward(image);
            bev = bev_stage.forward(bev);
            if let Some(fuser) = fuser {
                (image, bev) = fuser.forward(image, bev);
            }
        }
        let pool = |x: Tensor<4>| {
            let [b, c, _, _] = x.dims();
            adaptive_avg_pool2d(x, [1, 1]).reshape([b, c])
        };
        let (image, bev_pooled) = (pool(image), pool(bev.clone()));
        // The join reads as many motions as it was built for.
        let [join_width, _] = self.join.weight.dims();
        let [_, c] = image.dims();
        let motions = prior_features(&batch.prior, join_width - 2 * c);
        let fused = relu(
            self.join
                .forward(Tensor::cat(vec![image, bev_pooled, motions], 1)),
        ); // [B, hidden]
           // The offsets correct the motion prior's extrapolation as in the
           // fusion network's head (TransFuser reads the measured speed instead).
        let steps = self
            .waypoints
            .forward(fused.clone(), batch.goal.clone() / GOAL_SCALE_M);
        let head = HeadOutput {
            waypoints: waypoints_on_prior(steps, Some(&batch.prior), self.base),
            command_logits: self.command.forward(fused.clone()),
            relative_pose: pose_on_prior(self.pose.forward(fused), Some(&batch.prior)),
            bev_logits: self.bev_decoder.forward(bev),
        };
        let presence = Tensor::stack::<2>(vec![frames.image_present, frames.lidar_present], 1);
        let weights = presence.clone() / presence.clone().sum_dim(1).clamp_min(1.0);
        NavOutput::new(head, presence, None, weights)
    }
}

impl ScaleFusion {
    /// # Shapes
    /// `image [B, C, h, w]`, `bev [B, C, g, g]` -> the same shapes
    fn forward(&self, image: Tensor<4>, bev: Tensor<4>) -> (Tensor<4>, Tensor<4>) {
        let tokens = |x: Tensor<4>, size: [usize; 2]| {
            let [b, c, _, _] = x.dims();
            adaptive_avg_pool2d(x, size)
                .reshape([b, c, size[0] * size[1]])
                .swap_dims(1, 2)
        };
        let [b, c, _, _] = image.dims();
        let n_image = IMAGE_ANCHORS[0] * IMAGE_ANCHORS[1];
        let n_bev = BEV_ANCHORS[0] * BEV_ANCHORS[1];
        let joint = Tensor::cat(
            vec![
                tokens(image.clone(), IMAGE_ANCHORS),
                tokens(bev.clone(), BEV_ANCHORS),
            ],
            1,
        ) + self.position.val();
        let out = self.encoder.forward(TransformerEncoderInput::new(joint)); // [B, n_image + n_bev, C]
        let back = |from: usize, to: usize, size: [usize; 2]| {
            out.clone()
                .slice([0..b, from..to, 0..c])
                .swap_dims(1, 2)
                .reshape([b, c, size[0], size[1]])
        };
        (
            image + self.image_up.forward(back(0, n_image, IMAGE_ANCHORS)),
            bev + self
                .bev_up
                .forward(back(n_image, n_image + n_bev, BEV_ANCHORS)),
        )
    }
}

impl NavModel for TransFuser {
    fn predict(&self, batch: &NavBatch) -> NavOutput {
        self.forward(batch)
    }
}
