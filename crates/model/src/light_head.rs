//! The traffic-light head: reads the state of the next light ahead from the
//! camera's features. A light's state is camera-only information (the LiDAR
//! sees the pole and the housing), and a lamp is a few pixels of the
//! network's image: the global average pool that feeds the fusion dilutes it
//! a thousandfold, and the image features sampled at the LiDAR points reach
//! the lamp only where a point centre falls on its housing. So a detector
//! scans one image level, max-pools it (a lamp anywhere in view fires it),
//! is taught the light's state from the generator's labels, as InterFuser
//! and LAV teach theirs, and adds what it found to the frame's fused
//! features that the temporal module and the decision head read.

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Initializer, Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::sigmoid;
use fusenav_kitti::sidecar::LightState;

/// The classes of the head, in the order of their index: no light within
/// [`LIGHT_RANGE_M`], then the next light's state.
pub const LIGHT_CLASS_NAMES: [&str; 4] = ["none", "green", "amber", "red"];
pub const LIGHT_CLASSES: usize = LIGHT_CLASS_NAMES.len();
/// A light whose stop line is farther than this is "none": the expert
/// brakes for an amber from about this far at 50 km/h.
pub const LIGHT_RANGE_M: f32 = 60.0;
/// The image level the detector scans: stride 8, where a lamp at 60 m
/// still covers a third of a cell.
const LIGHT_LEVEL: usize = 1;

/// The class of a frame whose next light ahead is `light` (state, metres
/// to its stop line).
pub fn light_class(light: Option<(LightState, f32)>) -> usize {
    match light {
        Some((state, distance)) if distance <= LIGHT_RANGE_M => match state {
            LightState::Green => 1,
            LightState::Amber => 2,
            LightState::Red => 3,
        },
        _ => 0,
    }
}

#[derive(Config, Debug)]
pub struct LightHeadConfig {
    /// Detector channels.
    #[config(default = 32)]
    pub channels: usize,
}

#[derive(Module, Debug)]
pub struct LightHead {
    /// Each channel's probability that what it detects is at a position:
    /// its max over the image is bounded, so that neither the level's
    /// scale nor the statistics of a training batch move the reading (a
    /// batch-normed detector's max moved with them, and broke the equality
    /// of a batch's gradients split over devices).
    detect: Conv2d,
    classify: Linear,
    /// Into the fused features; zero at first, so that a trained network
    /// that gains the head predicts as before until it learns to use it.
    embed: Linear,
}

/// What the head found in `F` frames.
#[derive(Clone, Debug)]
pub struct LightReading {
    /// `[F, 4]` over [`LIGHT_CLASS_NAMES`].
    pub logits: Tensor<2>,
    /// `[F, D]` to add to the fused features, scaled by the camera's
    /// reliability score (0 where it is absent).
    pub embedding: Tensor<2>,
}

impl LightHeadConfig {
    /// `image_dim`: width of the image levels; `fused_dim`: of the fused features.
    pub fn init(&self, image_dim: usize, fused_dim: usize, device: &Device) -> LightHead {
        LightHead {
            detect: Conv2dConfig::new([image_dim, self.channels], [3, 3])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device),
            classify: LinearConfig::new(self.channels, LIGHT_CLASSES).init(device),
            embed: LinearConfig::new(self.channels, fused_dim)
                .with_initializer(Initializer::Zeros)
                .init(device),
        }
    }
}

impl LightHead {
    /// What the head reads counts as much as the camera is trusted, as
    /// everything else the camera gives the fusion: added whole, a reading
    /// of a darkened or noisy image would bypass the reliability weighting
    /// (docs/network.md, "The traffic-light head").
    ///
    /// # Shapes
    /// `levels` of the image branch (`[F, D, h, w]` each), `camera_score [F]`
    /// -> [`LightReading`] of `F`
    pub fn forward(&self, levels: &[Tensor<4>], camera_score: Tensor<1>) -> LightReading {
        let level = levels[LIGHT_LEVEL.min(levels.len() - 1)].clone();
        let detected = sigmoid(self.detect.forward(level)); // [F, C, h, w]
        let [f, c, h, w] = detected.dims();
        let pooled = detected.reshape([f, c, h * w]).max_dim(2).reshape([f, c]);
        LightReading {
            logits: self.classify.forward(pooled.clone()),
            embedding: self.embed.forward(pooled) * camera_score.unsqueeze_dim(1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lights_beyond_range_or_absent_are_none() {
        assert_eq!(light_class(None), 0);
        assert_eq!(light_class(Some((LightState::Red, 80.0))), 0);
        assert_eq!(light_class(Some((LightState::Green, 59.0))), 1);
        assert_eq!(light_class(Some((LightState::Amber, 30.0))), 2);
        assert_eq!(light_class(Some((LightState::Red, 0.0))), 3);
    }

    #[test]
    fn a_new_head_leaves_the_fused_features_as_they_were() {
        let device = Device::default();
        let head = LightHeadConfig::new().init(8, 16, &device);
        let levels: Vec<Tensor<4>> = [(32, 104), (16, 52), (8, 26)]
            .map(|(h, w)| {
                Tensor::random([2, 8, h, w], burn::tensor::Distribution::Default, &device)
            })
            .to_vec();
        let reading = head.forward(&levels, Tensor::ones([2], &device));
        assert_eq!(reading.logits.dims(), [2, LIGHT_CLASSES]);
        assert_eq!(reading.embedding.dims(), [2, 16]);
        let embedding: Vec<f32> = reading.embedding.into_data().try_to_vec::<f32>().unwrap();
        assert!(embedding.iter().all(|&x| x == 0.0));
        let logits: Vec<f32> = reading.logits.into_data().try_to_vec::<f32>().unwrap();
        assert!(logits.iter().any(|&x| x != 0.0));
    }
}
