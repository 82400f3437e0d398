//! A network as a predictor of decisions: samples in, one [`Decision`] per
//! sample out, the same frame preparation as training and the runtime.

use burn::prelude::*;
use fusenav_core::nav::{Decision, POSE_DOF, WAYPOINTS};
use fusenav_data::{Predictor, SampleData, SampleRun};
use fusenav_points::PreprocessConfig;
use rayon::prelude::*;

use crate::batch::NavBatch;
use crate::input::NavSample;
use crate::network::Network;
use crate::output::NavOutput;

/// The values of a tensor, empty if they are not floats.
fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .unwrap_or_default()
}

fn classes<const D: usize>(t: Tensor<D, Int>) -> Vec<i64> {
    t.into_data()
        .convert::<i64>()
        .try_into_vec::<i64>()
        .unwrap_or_default()
}

/// One decision per sample of the network's output tensors.
pub fn decisions(output: NavOutput) -> Vec<Decision> {
    let [b, _, rows, cols] = output.bev_logits.dims();
    let waypoints = floats(output.waypoints);
    let commands = classes(output.command_logits.argmax(1));
    let poses = floats(output.relative_pose);
    let bev = classes(output.bev_logits.argmax(1));
    let reliability = floats(output.reliability);
    let weights = floats(output.fusion_weights);
    let cells = rows * cols;
    let pair = |values: &[f32], i: usize| values.get(2 * i..2 * i + 2).map(|v| [v[0], v[1]]);
    (0..b)
        .map(|i| Decision {
            waypoints: std::array::from_fn(|k| {
                let at = (i * WAYPOINTS + k) * 2;
                [waypoints[at], waypoints[at + 1]]
            }),
            command: commands.get(i).copied().unwrap_or(0).max(0) as usize,
            relative_pose: std::array::from_fn(|j| poses[i * POSE_DOF + j]),
            bev: bev
                .get(i * cells..(i + 1) * cells)
                .map(|c| c.iter().map(|&c| c as u8).collect()),
            reliability: pair(&reliability, i),
            fusion_weights: pair(&weights, i),
        })
        .collect()
}

/// A network in evaluation mode predicting batches of samples.
pub struct NetworkPredictor {
    network: Network,
    device: Device,
    preprocess: PreprocessConfig,
    batch_size: usize,
}

impl NetworkPredictor {
    /// `network` is put in evaluation mode.
    pub fn new(network: &Network, device: &Device, batch_size: usize) -> Self {
        Self {
            preprocess: network.preprocess_config(),
            network: network.valid(),
            device: device.clone(),
            batch_size,
        }
    }

    /// The network's inputs of `samples`, prepared in parallel.
    pub fn inputs(&self, samples: &[SampleData]) -> Result<Vec<NavSample>, String> {
        let steps = self.network.steps();
        samples
            .par_iter()
            .map(|s| NavSample::from_sample(s, steps, &self.preprocess).map_err(|e| e.to_string()))
            .collect()
    }

    /// The network's inputs of every sample of `runs`, each run prepared as
    /// one (the runs in parallel), and for each whether it follows the one
    /// before it ([`NavBatch::sharing_frames`]).
    pub fn run_inputs(&self, runs: &[SampleRun]) -> Result<(Vec<NavSample>, Vec<bool>), String> {
        let steps = self.network.steps();
        let prepared: Vec<Vec<NavSample>> = runs
            .par_iter()
            .map(|run| {
                let goals: Vec<[f32; 2]> = run.members.iter().map(|m| m.targets.goal).collect();
                NavSample::from_run(&run.span, &goals, steps, &self.preprocess)
                    .map_err(|e| e.to_string())
            })
            .collect::<Result<_, _>>()?;
        let follows = prepared
            .iter()
            .flat_map(|run| (0..run.len()).map(|j| j > 0))
            .collect();
        Ok((prepared.into_iter().flatten().collect(), follows))
    }

    /// The network's output for prepared inputs, each that `follows` the
    /// one before it encoding only its newest frame.
    pub fn forward(&self, inputs: &[NavSample], follows: &[bool]) -> Result<NavOutput, String> {
        let batch =
            NavBatch::sharing_frames(inputs, follows, &self.device).map_err(|e| e.to_string())?;
        Ok(self.network.forward(&batch))
    }
}

impl Predictor for NetworkPredictor {
    fn name(&self) -> String {
        self.network.name()
    }

    fn batch_size(&self) -> usize {
        self.batch_size
    }

    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Decision>, String> {
        let inputs = self.inputs(samples)?;
        Ok(decisions(self.forward(&inputs, &[])?))
    }

    fn predict_runs(&mut self, runs: &[SampleRun]) -> Result<Vec<Decision>, String> {
        let (inputs, follows) = self.run_inputs(runs)?;
        Ok(decisions(self.forward(&inputs, &follows)?))
    }
}
