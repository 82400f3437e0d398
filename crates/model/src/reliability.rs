//! The reliability assessment: for each modality, a score in (0, 1) from
//! its measured quality statistics (`fusenav-points::quality`) and the
//! branch's learned global features, forced to 0 when the sensor is absent.

use burn::prelude::*;
use burn::tensor::activation::sigmoid;
use fusenav_points::{IMAGE_QUALITY_FEATURES, LIDAR_QUALITY_FEATURES};

use crate::blocks::{Mlp, MlpConfig};

#[derive(Config, Debug)]
pub struct ReliabilityConfig {
    #[config(default = 32)]
    pub hidden: usize,
}

#[derive(Module, Debug)]
pub struct ModalityReliability {
    mlp: Mlp,
}

impl ModalityReliability {
    fn new(quality: usize, learned: usize, hidden: usize, device: &Device) -> Self {
        Self {
            mlp: MlpConfig::new(vec![quality + learned, hidden, 1])
                .with_relu_last(false)
                .init(device),
        }
    }

    /// The score's logit, before the presence mask.
    ///
    /// # Shapes
    /// `quality [F, Q]`, `learned [F, D]` -> `[F]`
    pub fn logit(&self, quality: Tensor<2>, learned: Tensor<2>) -> Tensor<1> {
        let [f, _] = quality.dims();
        self.mlp
            .forward(Tensor::cat(vec![quality, learned], 1))
            .reshape([f])
    }
}

/// The score of `logit`, forced to 0 where the sensor is absent.
pub fn score(logit: Tensor<2>, present: Tensor<2>) -> Tensor<2> {
    sigmoid(logit) * present
}

/// One scorer per modality.
#[derive(Module, Debug)]
pub struct ReliabilityModule {
    pub camera: ModalityReliability,
    pub lidar: ModalityReliability,
}

impl ReliabilityConfig {
    pub fn init(&self, image_dim: usize, point_dim: usize, device: &Device) -> ReliabilityModule {
        ReliabilityModule {
            camera: ModalityReliability::new(
                IMAGE_QUALITY_FEATURES,
                image_dim,
                self.hidden,
                device,
            ),
            lidar: ModalityReliability::new(LIDAR_QUALITY_FEATURES, point_dim, self.hidden, device),
        }
    }
}
