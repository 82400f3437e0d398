//! The point branch: an improved PointNet++. Each set-abstraction level
//! gathers the neighbourhoods chosen by `fusenav-points` (FPS centres, ball
//! query), encodes each neighbour from its geometry in the neighbourhood's
//! local frame and its features with a shared MLP, and aggregates the
//! neighbours by attention over spatial relation and feature similarity.
//! Switched off, the same level is plain PointNet++: ego-frame offsets and a
//! max-pool.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::softmax;
use fusenav_points::{
    LevelConfig, PreprocessConfig, SamplerConfig, SamplingMode, EGO_OFFSET_FEATURES,
    GEOMETRY_FEATURES, POINT_FEATURES,
};

use crate::batch::{FrameTensors, LevelTensors};
use crate::blocks::{linear_rows, Mlp, MlpConfig};

/// Logit given to padded neighbours: far below any real one, finite so that
/// a neighbourhood with no valid neighbour gives a uniform softmax, not NaN.
pub(crate) const MASKED_LOGIT: f32 = -1e4;

#[derive(Config, Debug)]
pub struct PointBranchConfig {
    /// Points kept by the sampler (docs/targets.md: 4096..16384).
    #[config(default = 4096)]
    pub budget: usize,
    #[config(default = "vec![512, 128]")]
    pub centres: Vec<usize>,
    #[config(default = "vec![2.0, 4.0]")]
    pub radii_m: Vec<f32>,
    #[config(default = 16)]
    pub neighbours: usize,
    /// Hidden and output width of each level's shared MLP.
    #[config(default = "vec![[32, 64], [64, 128]]")]
    pub widths: Vec<[usize; 2]>,
    /// Ablation (b) turns the three improvements off together.
    #[config(default = true)]
    pub adaptive_sampling: bool,
    #[config(default = true)]
    pub local_frames: bool,
    #[config(default = true)]
    pub attention_pooling: bool,
}

impl PointBranchConfig {
    /// The preprocessing these sizes and switches need.
    pub fn preprocess_config(&self) -> PreprocessConfig {
        let mode = if self.adaptive_sampling {
            SamplingMode::Adaptive
        } else {
            SamplingMode::Uniform
        };
        PreprocessConfig {
            sampler: SamplerConfig {
                mode,
                budget: self.budget,
                ..SamplerConfig::default()
            },
            levels: self
                .centres
                .iter()
                .zip(&self.radii_m)
                .map(|(&centres, &radius_m)| LevelConfig {
                    centres,
                    radius_m,
                    neighbours: self.neighbours,
                })
                .collect(),
            ..PreprocessConfig::default()
        }
    }

    /// Width of the last level's features.
    pub fn output_dim(&self) -> usize {
        self.widths.last().map_or(POINT_FEATURES, |w| w[1])
    }

    pub fn init(&self, device: &Device) -> PointBranch {
        let geometry = if self.local_frames {
            GEOMETRY_FEATURES
        } else {
            EGO_OFFSET_FEATURES
        };
        let mut channels = POINT_FEATURES;
        let levels = self
            .widths
            .iter()
            .map(|&[hidden, out]| {
                let level = SetAbstraction {
                    mlp: MlpConfig::new(vec![geometry + channels, hidden, out]).init(device),
                    attention: self.attention_pooling.then(|| NeighbourAttention {
                        spatial: LinearConfig::new(geometry, 1).init(device),
                        query: LinearConfig::new(out, out).init(device),
                    }),
                    geometry_features: geometry,
                };
                channels = out;
                level
            })
            .collect();
        PointBranch { levels }
    }
}

#[derive(Module, Debug)]
pub struct PointBranch {
    levels: Vec<SetAbstraction>,
}

#[derive(Module, Debug)]
pub struct SetAbstraction {
    mlp: Mlp,
    attention: Option<NeighbourAttention>,
    geometry_features: usize,
}

/// Weights of the neighbours: a spatial term from each neighbour's geometry
/// plus the similarity of its features to the centre's (the nearest
/// neighbour, which is the centre itself).
#[derive(Module, Debug)]
pub struct NeighbourAttention {
    spatial: Linear,
    query: Linear,
}

/// Features of every level's centres.
#[derive(Clone, Debug)]
pub struct PointFeatures {
    /// `[F, M_l, C_l]` per level, zero at invalid centres.
    pub levels: Vec<Tensor<3>>,
    /// `[F, C_last]`: mean over the valid last-level centres.
    pub global: Tensor<2>,
}

impl PointBranch {
    /// # Shapes
    /// `frames.points [F, P, 4]` and the levels' indices -> per level
    /// `[F, M_l, C_l]`, global `[F, C_last]`
    pub fn forward(&self, frames: &FrameTensors) -> PointFeatures {
        let mut features = frames.points.clone();
        let mut levels = Vec::with_capacity(self.levels.len());
        for (level, tensors) in self.levels.iter().zip(&frames.levels) {
            features = level.forward(features, tensors);
            levels.push(features.clone());
        }
        let mask = frames
            .levels
            .last()
            .map_or(frames.point_mask.clone(), |l| l.centre_mask.clone());
        let count = mask.clone().sum_dim(1).clamp_min(1.0); // [F, 1]
        let global = (features * mask.unsqueeze_dim(2)).sum_dim(1).squeeze_dim(1) / count;
        PointFeatures { levels, global }
    }
}

impl SetAbstraction {
    /// # Shapes
    /// `previous [F, P, C]` -> `[F, M, C_out]`
    fn forward(&self, previous: Tensor<3>, level: &LevelTensors) -> Tensor<3> {
        let [f, p, c] = previous.dims();
        let [_, m, k] = level.neighbour_mask.dims();
        let device = previous.device();
        // Indices are per frame; offset them into the flattened [F * P] rows.
        let offsets = Tensor::<1, Int>::arange(0..f as i64, &device).reshape([f, 1]) * (p as i64);
        let rows = (level.neighbour_index.clone() + offsets).reshape([f * m * k]);
        let grouped = previous
            .reshape([f * p, c])
            .select(0, rows)
            .reshape([f, m, k, c]);
        let geometry = level
            .geometry
            .clone()
            .slice([0..f, 0..m, 0..k, 0..self.geometry_features]);
        let h = self
            .mlp
            .forward(Tensor::cat(vec![geometry.clone(), grouped], 3)); // [F, M, K, C_out]
        let valid = level.neighbour_mask.clone().greater_elem(0.5); // [F, M, K]
        let pooled = match &self.attention {
            Some(attention) => attention.forward(h, geometry, valid),
            None => h
                .mask_fill(valid.bool_not().unsqueeze_dim(3), MASKED_LOGIT)
                .max_dim(2)
                .squeeze_dim(2),
        };
        pooled * level.centre_mask.clone().unsqueeze_dim(2)
    }
}

impl NeighbourAttention {
    /// # Shapes
    /// `h [F, M, K, C]`, `geometry [F, M, K, G]`, `valid [F, M, K]` -> `[F, M, C]`
    fn forward(&self, h: Tensor<4>, geometry: Tensor<4>, valid: Tensor<3, Bool>) -> Tensor<3> {
        let [f, m, k, c] = h.dims();
        let spatial = linear_rows(&self.spatial, geometry).reshape([f, m, k]);
        let centre = linear_rows(&self.query, h.clone().slice([0..f, 0..m, 0..1, 0..c])); // [F, M, 1, C]
        let similarity = (h.clone() * centre).sum_dim(3).reshape([f, m, k]) / (c as f64).sqrt();
        let logits = (spatial + similarity).mask_fill(valid.bool_not(), MASKED_LOGIT);
        let weights = softmax(logits, 2).unsqueeze_dim(3); // [F, M, K, 1]
        (h * weights).sum_dim(2).squeeze_dim(2)
    }
}
