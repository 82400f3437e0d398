//! A trained network as an evaluation predictor; it can also total the
//! training loss of what it predicts (the validation loss).

use burn::prelude::*;
use fusenav_data::SampleData;
use fusenav_eval::{Prediction, Predictor};
use fusenav_model::{NavBatch, NavOutput};
use fusenav_points::PreprocessConfig;
use rayon::prelude::*;

use crate::batch::{prepare, split, Prepared, TargetTensors};
use crate::config::LossWeights;
use crate::loss::losses;
use crate::network::Network;

pub struct NetworkPredictor {
    network: Network,
    device: Device,
    preprocess: PreprocessConfig,
    steps: usize,
    batch_size: usize,
    /// With weights, the loss of every batch is added up.
    loss: Option<(LossWeights, f64, usize)>,
}

impl NetworkPredictor {
    /// `network` is put in evaluation mode.
    pub fn new(network: &Network, device: &Device, batch_size: usize) -> Self {
        Self {
            preprocess: network.preprocess_config(),
            steps: network.steps(),
            network: network.valid(),
            device: device.clone(),
            batch_size,
            loss: None,
        }
    }

    pub fn with_loss(mut self, weights: LossWeights) -> Self {
        self.loss = Some((weights, 0.0, 0));
        self
    }

    /// Mean loss per sample over everything predicted so far.
    pub fn mean_loss(&self) -> Option<f64> {
        self.loss
            .as_ref()
            .filter(|l| l.2 > 0)
            .map(|(_, sum, n)| sum / *n as f64)
    }
}

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .unwrap_or_default()
}

/// Predictions from the network's output tensors.
pub fn predictions(output: NavOutput) -> Vec<Prediction> {
    let [b, classes, rows, cols] = output.bev_logits.dims();
    let waypoints = floats(output.waypoints);
    let commands: Vec<i64> = output
        .command_logits
        .argmax(1)
        .into_data()
        .convert::<i64>()
        .try_to_vec::<i64>()
        .unwrap_or_default();
    let poses = floats(output.relative_pose);
    let bev: Vec<i64> = output
        .bev_logits
        .argmax(1)
        .into_data()
        .convert::<i64>()
        .try_to_vec::<i64>()
        .unwrap_or_default();
    let reliability = floats(output.reliability);
    let weights = floats(output.fusion_weights);
    let cells = rows * cols;
    debug_assert!(classes <= u8::MAX as usize);
    (0..b)
        .map(|i| Prediction {
            waypoints: std::array::from_fn(|k| {
                [waypoints[i * 20 + 2 * k], waypoints[i * 20 + 2 * k + 1]]
            }),
            command: commands.get(i).copied().unwrap_or(0).max(0) as usize,
            relative_pose: std::array::from_fn(|j| poses[i * 6 + j]),
            bev: Some(
                bev[i * cells..(i + 1) * cells]
                    .iter()
                    .map(|&c| c as u8)
                    .collect(),
            ),
            reliability: Some([reliability[2 * i], reliability[2 * i + 1]]),
            fusion_weights: Some([weights[2 * i], weights[2 * i + 1]]),
        })
        .collect()
}

impl Predictor for NetworkPredictor {
    fn name(&self) -> String {
        self.network.name()
    }

    fn batch_size(&self) -> usize {
        self.batch_size
    }

    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Prediction>, String> {
        let prepared: Vec<Prepared> = samples
            .par_iter()
            .map(|s| prepare(s, self.steps, &self.preprocess))
            .collect::<Result<_, _>>()?;
        let (inputs, targets) = split(prepared);
        let batch = NavBatch::from_samples(&inputs, &self.device).map_err(|e| e.to_string())?;
        let output = self.network.forward(&batch);
        if let Some((weights, sum, n)) = &mut self.loss {
            let total = losses(
                &output,
                &TargetTensors::new(&targets, &self.device),
                weights,
            )
            .total;
            let value = floats(total).first().copied().unwrap_or(f32::NAN);
            *sum += f64::from(value) * samples.len() as f64;
            *n += samples.len();
        }
        Ok(predictions(output))
    }
}
