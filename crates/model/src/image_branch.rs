//! The image branch: a lightweight residual CNN (features at strides 4, 8
//! and 16), a lightweight Transformer over the stride-16 features for
//! long-range context, and learned weights fusing the CNN levels and the
//! Transformer output.

use burn::module::Param;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::transformer::{
    TransformerEncoder, TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

use crate::blocks::{ConvNorm, ConvNormConfig, ResidualBlock, ResidualBlockConfig};
use crate::input::{IMAGE_HEIGHT, IMAGE_WIDTH};

/// Strides of the CNN levels, relative to the input image.
pub const LEVEL_STRIDES: [usize; 3] = [4, 8, 16];

#[derive(Config, Debug)]
pub struct ImageBranchConfig {
    #[config(default = 16)]
    pub stem_channels: usize,
    /// Channels of the levels at strides 4, 8, 16.
    #[config(default = "[24, 48, 64]")]
    pub level_channels: [usize; 3],
    /// Width of every output level (and of the Transformer).
    #[config(default = 64)]
    pub feature_dim: usize,
    /// Ablation (a): without it, only the CNN levels are fused.
    #[config(default = true)]
    pub transformer: bool,
    #[config(default = 2)]
    pub transformer_heads: usize,
    #[config(default = 1)]
    pub transformer_layers: usize,
    #[config(default = 128)]
    pub transformer_ff: usize,
    #[config(default = 0.1)]
    pub dropout: f64,
}

/// What the image branch gives the fusion: every level projected to
/// `feature_dim`, the stride of each, and their learned fusion weights.
#[derive(Clone, Debug)]
pub struct ImageFeatures {
    /// `[N, D, H / s, W / s]` for each stride `s` of `strides`.
    pub levels: Vec<Tensor<4>>,
    pub strides: Vec<usize>,
    /// `[L]`: softmax of the learned level logits.
    pub level_weights: Tensor<1>,
    /// `[N, D]`: the weighted mean of the levels' average pools.
    pub global: Tensor<2>,
}

#[derive(Module, Debug)]
pub struct ImageBranch {
    stem: ConvNorm,
    stages: Vec<ResidualBlock>,
    laterals: Vec<Conv2d>,
    transformer: Option<ImageTransformer>,
    /// One logit per fused source (CNN levels, then the Transformer).
    level_logits: Param<Tensor<1>>,
}

#[derive(Module, Debug)]
pub struct ImageTransformer {
    input: Conv2d,
    position: Param<Tensor<3>>,
    encoder: TransformerEncoder,
}

impl ImageBranchConfig {
    pub fn init(&self, device: &Device) -> ImageBranch {
        let mut channels_in = self.stem_channels;
        let stages = self
            .level_channels
            .iter()
            .map(|&c| {
                let block = ResidualBlockConfig::new(channels_in, c)
                    .with_stride(2)
                    .init(device);
                channels_in = c;
                block
            })
            .collect();
        let lateral = |c: usize| Conv2dConfig::new([c, self.feature_dim], [1, 1]).init(device);
        let deepest = self.level_channels[2];
        let tokens = (IMAGE_HEIGHT / 16) * (IMAGE_WIDTH / 16);
        let transformer = self.transformer.then(|| ImageTransformer {
            input: lateral(deepest),
            position: Param::from_tensor(Tensor::random(
                [1, tokens, self.feature_dim],
                burn::tensor::Distribution::Normal(0.0, 0.02),
                device,
            )),
            encoder: TransformerEncoderConfig::new(
                self.feature_dim,
                self.transformer_ff,
                self.transformer_heads,
                self.transformer_layers,
            )
            .with_dropout(self.dropout)
            .with_norm_first(true)
            .init(device),
        });
        let sources = LEVEL_STRIDES.len() + usize::from(self.transformer);
        ImageBranch {
            stem: ConvNormConfig::new(3, self.stem_channels)
                .with_stride(2)
                .init(device),
            stages,
            laterals: self.level_channels.iter().map(|&c| lateral(c)).collect(),
            transformer,
            level_logits: Param::from_tensor(Tensor::zeros([sources], device)),
        }
    }
}

impl ImageBranch {
    /// # Shapes
    /// `images [N, 3, 128, 416]` (normalised) -> levels `[N, D, 32, 104]`,
    /// `[N, D, 16, 52]`, `[N, D, 8, 26]` (and the Transformer's `[N, D, 8, 26]`)
    pub fn forward(&self, images: Tensor<4>) -> ImageFeatures {
        let mut x = relu(self.stem.forward(images)); // [N, C0, 64, 208]
        let mut levels = Vec::with_capacity(4);
        let mut deepest = None;
        for (stage, lateral) in self.stages.iter().zip(&self.laterals) {
            x = stage.forward(x);
            levels.push(lateral.forward(x.clone()));
            deepest = Some(x.clone());
        }
        let mut strides = LEVEL_STRIDES.to_vec();
        if let (Some(transformer), Some(deepest)) = (&self.transformer, deepest) {
            levels.push(transformer.forward(deepest));
            strides.push(16);
        }
        let level_weights = softmax(self.level_logits.val(), 0);
        let global = levels
            .iter()
            .enumerate()
            .map(|(i, level)| {
                let [n, d, h, w] = level.dims();
                let pooled = level
                    .clone()
                    .reshape([n, d, h * w])
                    .mean_dim(2)
                    .reshape([n, d]);
                pooled * level_weights.clone().narrow(0, i, 1).unsqueeze::<2>()
            })
            .reduce(|a, b| a + b)
            .unwrap_or_else(|| Tensor::zeros([1, 1], &level_weights.device()));
        ImageFeatures {
            levels,
            strides,
            level_weights,
            global,
        }
    }
}

impl ImageTransformer {
    /// # Shapes
    /// `[N, C, h, w] -> [N, D, h, w]`
    fn forward(&self, deepest: Tensor<4>) -> Tensor<4> {
        let x = self.input.forward(deepest);
        let [n, d, h, w] = x.dims();
        let tokens = x.reshape([n, d, h * w]).swap_dims(1, 2) + self.position.val(); // [N, h*w, D]
        let out = self.encoder.forward(TransformerEncoderInput::new(tokens));
        out.swap_dims(1, 2).reshape([n, d, h, w])
    }
}
