//! What evaluation asks of a model: predictions for a batch of samples.

use fusenav_data::SampleData;
use serde::Serialize;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Prediction {
    pub waypoints: [[f32; 2]; 10],
    /// Index into {straight, left, right, stop}.
    pub command: usize,
    /// dT_t: translation (m), rotation vector (rad).
    pub relative_pose: [f32; 6],
    /// Classes of the 64x64 BEV grid (`fusenav_kitti::sidecar` layout), if
    /// predicted; scored per frame, too bulky for the JSON results.
    #[serde(skip)]
    pub bev: Option<Vec<u8>>,
    /// (camera, LiDAR), for models that fuse by reliability.
    pub reliability: Option<[f32; 2]>,
    pub fusion_weights: Option<[f32; 2]>,
}

pub trait Predictor {
    fn name(&self) -> String;

    /// Predicts the last frame of each sample.
    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Prediction>, String>;

    /// Samples per call of `predict`.
    fn batch_size(&self) -> usize {
        8
    }
}
