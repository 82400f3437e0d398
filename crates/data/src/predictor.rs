//! What evaluation asks of a navigation model, learned or not: a decision
//! for the last frame of each sample.

use fusenav_core::nav::Decision;

use crate::sample::SampleData;

pub trait Predictor {
    fn name(&self) -> String;

    /// Decides the last frame of each sample.
    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Decision>, String>;

    /// Samples per call of `predict`.
    fn batch_size(&self) -> usize {
        8
    }
}
