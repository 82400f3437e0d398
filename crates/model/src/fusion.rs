//! Cross-modal fusion: image features sampled at the projected points (and
//! at the ground under each BEV cell), both modalities mapped into one
//! semantic space, reliability scores turned into attention fusion weights,
//! and adaptive aggregation into per-point features, a global vector and a
//! BEV feature map. Switched to `fixed`, it is plain concatenation.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

use crate::batch::FrameTensors;
use crate::bev_cells::{ground_cells, scatter_to_cells};
use crate::blocks::linear_rows;
use crate::image_branch::ImageFeatures;
use crate::point_branch::{PointFeatures, MASKED_LOGIT};
use crate::reliability::{score, ReliabilityConfig, ReliabilityModule};
use crate::sampling::sample_image_features;

pub use crate::bev_cells::BEV_FEATURE_CELLS;
/// Keeps `ln(score)` finite for an absent sensor: its weight is then about 1e-6.
const SCORE_FLOOR: f64 = 1e-6;

#[derive(Config, Debug)]
pub struct FusionConfig {
    /// Width of the shared semantic space.
    #[config(default = 64)]
    pub dim: usize,
    /// Ablation (c): false is fixed concatenation without reliability weighting.
    #[config(default = true)]
    pub adaptive: bool,
    #[config(default = "ReliabilityConfig::new()")]
    pub reliability: ReliabilityConfig,
    /// The fusion weights are the reliability scores raised to this power,
    /// normalised: above 1, a sensor at half the other's score gets less
    /// than a third of the weight. None in checkpoints written before it,
    /// read as 1 (weights proportional to the scores).
    #[config(default = "None")]
    pub score_sharpness: Option<f64>,
}

/// The sharpness of networks created since the option came in: with
/// weights proportional to the scores, a LiDAR whose fog leaves it 0.64 of
/// its health could lose at most 0.10 of its weight.
pub const SCORE_SHARPNESS: f64 = 2.0;

/// The attention prior over the modalities: `sharpness * ln(score)`, whose
/// softmax is the scores to that power, normalised.
///
/// # Shapes
/// `[F, 2]` -> `[F, 2]`
pub fn modality_logits(reliability: Tensor<2>, sharpness: f64) -> Tensor<2> {
    (reliability + SCORE_FLOOR).log() * sharpness
}

/// Sizes of the branches feeding the fusion (None: the branch is switched off).
#[derive(Clone, Copy, Debug)]
pub struct BranchDims {
    pub image: Option<usize>,
    /// `(first level, last level)` widths.
    pub points: Option<(usize, usize)>,
}

#[derive(Module, Debug)]
pub struct CrossModalFusion {
    image_to_shared: Option<Linear>,
    points_to_shared: Option<Linear>,
    bev_points_to_shared: Option<Linear>,
    /// Adaptive fusion: reliability and one attention scorer per modality.
    reliability: Option<ReliabilityModule>,
    camera_attention: Option<Linear>,
    lidar_attention: Option<Linear>,
    /// Fixed fusion: concatenation and a linear layer.
    concat: Option<Linear>,
    #[module(skip)]
    score_sharpness: f64,
}

/// One frame's fused representation.
#[derive(Clone, Debug)]
pub struct FusedFrame {
    /// `[F, P, D]` at the last point level's centres (None without LiDAR branch).
    pub point_features: Option<Tensor<3>>,
    /// `[F, D, 16, 16]`.
    pub bev: Tensor<4>,
    /// `[F, D]`.
    pub global: Tensor<2>,
    /// `[F, 2]` (camera, LiDAR) scores; the presence flags when nothing is scored.
    pub reliability: Tensor<2>,
    /// `[F, 2]` the logits of the scores, where they are learned.
    pub reliability_logits: Option<Tensor<2>>,
    /// `[F, 2]` (camera, LiDAR) frame-level fusion weights.
    pub fusion_weights: Tensor<2>,
    /// `[F, 4]` the light head's logits, where the network has one.
    pub light_logits: Option<Tensor<2>>,
}

/// One modality's features on a set of elements (points or BEV cells).
struct Modal {
    features: Tensor<3>,
    mask: Tensor<2>,
}

impl FusionConfig {
    pub fn init(&self, dims: BranchDims, device: &Device) -> CrossModalFusion {
        let linear = |i: usize, o: usize| LinearConfig::new(i, o).init(device);
        let both = dims.image.is_some() && dims.points.is_some();
        let adaptive = both && self.adaptive;
        CrossModalFusion {
            image_to_shared: dims.image.map(|d| linear(d, self.dim)),
            points_to_shared: dims.points.map(|(_, last)| linear(last, self.dim)),
            bev_points_to_shared: dims.points.map(|(first, _)| linear(first, self.dim)),
            reliability: match (adaptive, dims.image, dims.points) {
                (true, Some(i), Some((_, p))) => Some(self.reliability.init(i, p, device)),
                _ => None,
            },
            camera_attention: adaptive.then(|| linear(self.dim, 1)),
            lidar_attention: adaptive.then(|| linear(self.dim, 1)),
            concat: (both && !self.adaptive).then(|| linear(2 * self.dim, self.dim)),
            score_sharpness: self.score_sharpness.unwrap_or(1.0),
        }
    }
}

impl CrossModalFusion {
    /// The reliability scorers; None for fixed fusion or a single sensor.
    pub fn reliability(&self) -> Option<&ReliabilityModule> {
        self.reliability.as_ref()
    }

    /// # Shapes
    /// branch outputs of `F` frames -> [`FusedFrame`] of `F` frames
    pub fn forward(
        &self,
        image: Option<&ImageFeatures>,
        points: Option<&PointFeatures>,
        frames: &FrameTensors,
    ) -> FusedFrame {
        let device = frames.images.device();
        let f = frames.len();
        // A sensor without its branch (a single-sensor variant) is absent,
        // whatever the frame holds: its weight is 0.
        let present = |flags: &Tensor<1>, branch: bool| {
            if branch {
                flags.clone()
            } else {
                flags.zeros_like()
            }
        };
        let (camera_present, lidar_present) = (
            present(&frames.image_present, image.is_some()),
            present(&frames.lidar_present, points.is_some()),
        );
        let presence = Tensor::stack::<2>(vec![camera_present.clone(), lidar_present.clone()], 1);
        let reliability_logits = match (&self.reliability, image, points) {
            (Some(module), Some(image), Some(points)) => {
                Some(module.logits(frames, image.global.clone(), points.global.clone()))
            }
            _ => None,
        };
        let reliability = match &reliability_logits {
            Some(logits) => score(logits.clone(), presence.clone()),
            None => presence.clone(),
        };
        // Attention over modalities: the scores' logs are the prior logits.
        let frame_logits = modality_logits(reliability.clone(), self.score_sharpness);
        let fusion_weights = if self.reliability.is_some() {
            softmax(frame_logits.clone(), 1)
        } else {
            presence.clone() / presence.clone().sum_dim(1).clamp_min(1.0)
        };
        let map =
            |layer: &Option<Linear>, x: Tensor<3>| layer.as_ref().map(|l| relu(linear_rows(l, x)));

        let last_level = frames.levels.last();
        let camera_points = match (image, last_level) {
            (Some(image), Some(level)) if points.is_some() => {
                let (sampled, mask) = sample_image_features(
                    image,
                    level.centre_xyz.clone(),
                    frames.pixel_from_velo.clone(),
                    camera_present.clone(),
                );
                map(&self.image_to_shared, sampled).map(|features| Modal { features, mask })
            }
            _ => None,
        };
        let lidar_points = match (points.and_then(|p| p.levels.last()), last_level) {
            (Some(features), Some(level)) => {
                map(&self.points_to_shared, features.clone()).map(|features| Modal {
                    features,
                    mask: level.centre_mask.clone(),
                })
            }
            _ => None,
        };
        let point_features = match lidar_points {
            Some(lidar) => self.aggregate(camera_points, Some(lidar), &frame_logits),
            None => None,
        };

        let camera_cells = image.and_then(|image| {
            let (sampled, mask) = sample_image_features(
                image,
                ground_cells(f, &device),
                frames.pixel_from_velo.clone(),
                camera_present.clone(),
            );
            map(&self.image_to_shared, sampled).map(|features| Modal { features, mask })
        });
        let lidar_cells = match (points.and_then(|p| p.levels.first()), frames.levels.first()) {
            (Some(features), Some(level)) => {
                let (mean, mask) = scatter_to_cells(
                    features.clone(),
                    level.centre_xyz.clone(),
                    level.centre_mask.clone(),
                );
                map(&self.bev_points_to_shared, mean).map(|features| Modal { features, mask })
            }
            _ => None,
        };
        let cells = self
            .aggregate(camera_cells, lidar_cells, &frame_logits)
            .unwrap_or_else(|| {
                Tensor::zeros([f, BEV_FEATURE_CELLS * BEV_FEATURE_CELLS, 1], &device)
            });
        let d = cells.dims()[2];
        let bev = cells
            .reshape([f, BEV_FEATURE_CELLS, BEV_FEATURE_CELLS, d])
            .permute([0, 3, 1, 2]);

        let global_of = |layer: &Option<Linear>, g: Option<Tensor<2>>, present: Tensor<1>| {
            g.and_then(|g| map(layer, g.unsqueeze_dim(1)))
                .map(|m| Modal {
                    features: m,
                    mask: present.unsqueeze_dim(1),
                })
        };
        let global = self
            .aggregate(
                global_of(
                    &self.image_to_shared,
                    image.map(|i| i.global.clone()),
                    camera_present,
                ),
                global_of(
                    &self.points_to_shared,
                    points.map(|p| p.global.clone()),
                    lidar_present,
                ),
                &frame_logits,
            )
            .map(|g| g.squeeze_dim(1))
            .unwrap_or_else(|| Tensor::zeros([f, 1], &device));
        FusedFrame {
            point_features,
            bev,
            global,
            reliability,
            reliability_logits,
            fusion_weights,
            light_logits: None,
        }
    }

    /// Per element: attention weights over the modalities (frame prior plus a
    /// learned score of each feature, masked where a modality has nothing),
    /// or concatenation when fixed, or the one modality there is.
    ///
    /// # Shapes
    /// features `[F, N, D]`, masks `[F, N]`, `frame_logits [F, 2]` -> `[F, N, D]`
    fn aggregate(
        &self,
        camera: Option<Modal>,
        lidar: Option<Modal>,
        frame_logits: &Tensor<2>,
    ) -> Option<Tensor<3>> {
        let masked = |m: Modal| m.features * m.mask.unsqueeze_dim(2);
        match (camera, lidar) {
            (Some(camera), Some(lidar)) => {
                match (&self.camera_attention, &self.lidar_attention, &self.concat) {
                    (Some(camera_score), Some(lidar_score), _) => {
                        let [f, n, _] = camera.features.dims();
                        let logit = |m: &Modal, scorer: &Linear, column: usize| {
                            let prior = frame_logits.clone().slice([0..f, column..column + 1]); // [F, 1]
                            (linear_rows(scorer, m.features.clone()).reshape([f, n]) + prior)
                                .mask_fill(m.mask.clone().lower_elem(0.5), MASKED_LOGIT)
                        };
                        let logits = Tensor::stack::<3>(
                            vec![
                                logit(&camera, camera_score, 0),
                                logit(&lidar, lidar_score, 1),
                            ],
                            2,
                        );
                        let weights = softmax(logits, 2); // [F, N, 2]
                        let w = |i: usize| weights.clone().slice([0..f, 0..n, i..i + 1]);
                        Some(masked(camera) * w(0) + masked(lidar) * w(1))
                    }
                    (_, _, Some(concat)) => Some(relu(linear_rows(
                        concat,
                        Tensor::cat(vec![masked(camera), masked(lidar)], 2),
                    ))),
                    _ => None,
                }
            }
            (Some(only), None) | (None, Some(only)) => Some(masked(only)),
            (None, None) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_weights_are_the_scores_to_the_sharpness_normalised() {
        let device = Device::flex();
        // (camera, LiDAR): half the LiDAR's score; an absent camera.
        let scores = Tensor::<2>::from_data(
            TensorData::new(vec![0.5f32, 1.0, 0.0, 1.0], [2, 2]),
            &device,
        );
        for (sharpness, expected) in [(1.0, [1.0 / 3.0, 2.0 / 3.0]), (2.0, [0.2, 0.8])] {
            let weights = softmax(modality_logits(scores.clone(), sharpness), 1)
                .into_data()
                .try_to_vec::<f32>()
                .unwrap();
            let wanted = [expected[0], expected[1], 0.0, 1.0];
            for (w, e) in weights.iter().zip(wanted) {
                assert!((w - e as f32).abs() < 1e-4, "{sharpness}: {weights:?}");
            }
        }
    }
}
