//! What evaluation asks of a navigation model, learned or not: a decision
//! for the last frame of each sample.

use fusenav_core::nav::Decision;

use crate::sample::{SampleData, SampleRun};

pub trait Predictor {
    fn name(&self) -> String;

    /// Decides the last frame of each sample.
    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Decision>, String>;

    /// Decides every sample of runs of consecutive samples, oldest first; by
    /// default each sample alone. A network overrides it to prepare and
    /// encode each frame that the windows share once.
    fn predict_runs(&mut self, runs: &[SampleRun]) -> Result<Vec<Decision>, String> {
        let samples: Vec<SampleData> = runs
            .iter()
            .flat_map(|run| (0..run.members.len()).map(|j| run.member(j)))
            .collect();
        self.predict(&samples)
    }

    /// Samples per call of `predict`.
    fn batch_size(&self) -> usize {
        8
    }
}
