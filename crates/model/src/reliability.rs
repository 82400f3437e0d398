//! The reliability assessment: for each modality, a score in (0, 1) from
//! its measured quality statistics (`fusenav-points::quality`) and the
//! branch's learned global features, forced to 0 when the sensor is absent.

use burn::prelude::*;
use burn::tensor::activation::sigmoid;
use fusenav_points::quality::LIDAR_UNIT_SCALES;
use fusenav_points::{
    EARLIER_LIDAR_QUALITY_FEATURES, IMAGE_QUALITY_FEATURES, LIDAR_QUALITY_FEATURES,
};

use crate::batch::FrameTensors;
use crate::blocks::{Mlp, MlpConfig};

#[derive(Config, Debug)]
pub struct ReliabilityConfig {
    #[config(default = 32)]
    pub hidden: usize,
    /// Whether the LiDAR scorer reads the quality features on the scales of
    /// `LidarQuality::features`; None in checkpoints written before those
    /// scales, whose scorer reads them mapped back by [`LIDAR_UNIT_SCALES`].
    #[config(default = "None")]
    pub scaled_lidar_quality: Option<bool>,
    /// Whether the LiDAR scorer reads the ring roughness too (range noise,
    /// `LidarQuality::roughness_m`); None in checkpoints written before it,
    /// whose scorer reads the first six features.
    #[config(default = "None")]
    pub lidar_roughness: Option<bool>,
}

#[derive(Module, Debug)]
pub struct ModalityReliability {
    mlp: Mlp,
    /// How many of the quality features (the first ones) the MLP reads.
    #[module(skip)]
    quality_inputs: usize,
    /// (scale, offset) per quality feature, applied before the MLP.
    #[module(skip)]
    quality_map: Option<Vec<(f32, f32)>>,
}

impl ModalityReliability {
    fn new(
        quality: usize,
        learned: usize,
        hidden: usize,
        quality_map: Option<Vec<(f32, f32)>>,
        device: &Device,
    ) -> Self {
        Self {
            mlp: MlpConfig::new(vec![quality + learned, hidden, 1])
                .with_relu_last(false)
                .init(device),
            quality_inputs: quality,
            quality_map,
        }
    }

    /// The score's logit, before the presence mask.
    ///
    /// # Shapes
    /// `quality [F, Q]`, `learned [F, D]` -> `[F]`
    pub fn logit(&self, quality: Tensor<2>, learned: Tensor<2>) -> Tensor<1> {
        let [f, all] = quality.dims();
        let q = self.quality_inputs;
        let quality = if q < all {
            quality.slice([0..f, 0..q])
        } else {
            quality
        };
        let quality = match &self.quality_map {
            Some(map) => {
                let device = quality.device();
                let row = |values: Vec<f32>| {
                    Tensor::<1>::from_data(TensorData::new(values, [q]), &device).unsqueeze::<2>()
                };
                quality * row(map.iter().map(|m| m.0).collect())
                    + row(map.iter().map(|m| m.1).collect())
            }
            None => quality,
        };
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

impl ReliabilityModule {
    /// Both scorers' logits, camera then LiDAR, before the presence mask.
    ///
    /// # Shapes
    /// `frames` of `F` frames, `image [F, Di]`, `points [F, Dp]` -> `[F, 2]`
    pub fn logits(&self, frames: &FrameTensors, image: Tensor<2>, points: Tensor<2>) -> Tensor<2> {
        Tensor::stack(
            vec![
                self.camera.logit(frames.image_quality.clone(), image),
                self.lidar.logit(frames.lidar_quality.clone(), points),
            ],
            1,
        )
    }
}

impl ReliabilityConfig {
    pub fn init(&self, image_dim: usize, point_dim: usize, device: &Device) -> ReliabilityModule {
        let lidar_quality = if self.lidar_roughness == Some(true) {
            LIDAR_QUALITY_FEATURES
        } else {
            EARLIER_LIDAR_QUALITY_FEATURES
        };
        ReliabilityModule {
            camera: ModalityReliability::new(
                IMAGE_QUALITY_FEATURES,
                image_dim,
                self.hidden,
                None,
                device,
            ),
            lidar: ModalityReliability::new(
                lidar_quality,
                point_dim,
                self.hidden,
                (self.scaled_lidar_quality != Some(true)).then(|| {
                    let mut map = LIDAR_UNIT_SCALES.to_vec();
                    map.resize(lidar_quality, (1.0, 0.0));
                    map
                }),
                device,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_earlier_scorer_reads_the_features_mapped_back_to_its_scales() {
        let device = Device::flex();
        let earlier = ModalityReliability::new(
            EARLIER_LIDAR_QUALITY_FEATURES,
            2,
            8,
            Some(LIDAR_UNIT_SCALES.to_vec()),
            &device,
        );
        let unmapped = ModalityReliability {
            quality_map: None,
            ..earlier.clone()
        };
        let features = [-1.0f32, 2.0, 0.9, 1.0, 1.2, 2.1];
        let on_unit_scales: Vec<f32> = features
            .iter()
            .zip(LIDAR_UNIT_SCALES)
            .map(|(f, (scale, offset))| f * scale + offset)
            .collect();
        let quality = |v: Vec<f32>| {
            let n = v.len();
            Tensor::<2>::from_data(TensorData::new(v, [1, n]), &device)
        };
        let learned = Tensor::<2>::from_data(TensorData::new(vec![0.3f32, -0.2], [1, 2]), &device);
        let logit = |m: &ModalityReliability, v: Vec<f32>| {
            m.logit(quality(v), learned.clone())
                .into_data()
                .try_to_vec::<f32>()
                .unwrap()[0]
        };
        let (mapped, direct) = (
            logit(&earlier, features.to_vec()),
            logit(&unmapped, on_unit_scales),
        );
        assert!((mapped - direct).abs() < 1e-5, "{mapped} vs {direct}");
        assert!((mapped - logit(&unmapped, features.to_vec())).abs() > 1e-4);
        // Given the ring roughness as a seventh feature, it reads the first six.
        let mut with_roughness = features.to_vec();
        with_roughness.push(0.7);
        assert!((logit(&earlier, with_roughness) - mapped).abs() < 1e-6);
    }
}
