//! The validation of an epoch: the network's decisions, scored by the
//! evaluation as any predictor's, and the training loss of what it predicts.

use burn::prelude::*;
use fusenav_core::nav::Decision;
use fusenav_data::{Predictor, SampleData, SampleRun};
use fusenav_model::{decisions, NavOutput, Network, NetworkPredictor};

use crate::batch::{TargetData, TargetTensors};
use crate::config::LossWeights;
use crate::loss::{losses, scalar};

pub struct ValidationPredictor {
    predictor: NetworkPredictor,
    device: Device,
    weights: LossWeights,
    loss_sum: f64,
    samples: usize,
    /// Labelled frames the light head read right, and all labelled frames.
    light_hits: usize,
    light_labelled: usize,
}

impl ValidationPredictor {
    pub fn new(
        network: &Network,
        device: &Device,
        batch_size: usize,
        weights: LossWeights,
    ) -> Self {
        Self {
            predictor: NetworkPredictor::new(network, device, batch_size),
            device: device.clone(),
            weights,
            loss_sum: 0.0,
            samples: 0,
            light_hits: 0,
            light_labelled: 0,
        }
    }

    /// The decisions of `output`, its loss against `targets` counted.
    fn scored(&mut self, output: NavOutput, targets: &[TargetData]) -> Vec<Decision> {
        let total = losses(
            &output,
            &TargetTensors::new(targets, &self.device),
            &self.weights,
        )
        .total;
        self.loss_sum += f64::from(scalar(total)) * targets.len() as f64;
        self.samples += targets.len();
        if let Some(logits) = &output.light_logits {
            let read: Vec<i64> = logits
                .clone()
                .argmax(1)
                .into_data()
                .convert::<i64>()
                .try_to_vec::<i64>()
                .unwrap_or_default();
            for (read, target) in read.iter().zip(targets) {
                if let Some(class) = target.light {
                    self.light_labelled += 1;
                    self.light_hits += usize::from(*read == class as i64);
                }
            }
        }
        decisions(output)
    }

    /// Share of the labelled frames whose light state the light head read
    /// right; None without a head or labels.
    pub fn light_accuracy(&self) -> Option<f64> {
        (self.light_labelled > 0).then(|| self.light_hits as f64 / self.light_labelled as f64)
    }

    /// Mean loss per sample over everything predicted so far.
    pub fn mean_loss(&self) -> Option<f64> {
        (self.samples > 0).then(|| self.loss_sum / self.samples as f64)
    }
}

impl Predictor for ValidationPredictor {
    fn name(&self) -> String {
        self.predictor.name()
    }

    fn batch_size(&self) -> usize {
        self.predictor.batch_size()
    }

    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Decision>, String> {
        let inputs = self.predictor.inputs(samples)?;
        let output = self.predictor.forward(&inputs, &[])?;
        let targets: Vec<TargetData> = samples.iter().map(TargetData::of).collect();
        Ok(self.scored(output, &targets))
    }

    fn predict_runs(&mut self, runs: &[SampleRun]) -> Result<Vec<Decision>, String> {
        let (inputs, follows) = self.predictor.run_inputs(runs)?;
        let output = self.predictor.forward(&inputs, &follows)?;
        let targets: Vec<TargetData> = runs
            .iter()
            .flat_map(|run| &run.members)
            .map(|m| TargetData::new(&m.targets, &m.bev, m.tags.as_ref()))
            .collect();
        Ok(self.scored(output, &targets))
    }
}
