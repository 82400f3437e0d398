//! The network as the runtime streams it. Each frame goes through the same
//! steps as a sample in training and evaluation:
//!
//! 1. input: the image resized and normalised, the scan cropped, sampled
//!    and grouped ([`FrameInput::from_frame`]);
//! 2. prior: the scan registered onto the last one seen, from no motion
//!    ([`ScanOdometry`], the rule of `fusenav_model::prior::motion_prior`),
//!    kept with the motions of the frames before;
//! 3. goal: from the sequence's poses where it has them;
//! 4. network step: the new frame encoded, the temporal module over the last
//!    `T` frames' cached features ([`FusionNet::step`]);
//! 5. decision: waypoints, command, relative pose, reliability.
//!
//! Steps 1-3 run on the sensor thread ([`NetworkInput`]), 4-5 on the
//! network's pool ([`StreamingNetwork`]); the pipeline integrates the
//! relative pose into `velo0_from_velo`.
//!
//! [`FusionNet::step`]: fusenav_model::FusionNet::step

use burn::prelude::*;
use fusenav_core::nav::Decision;
use fusenav_core::se3;
use fusenav_data::FrameData;
use fusenav_model::predictor::decisions;
use fusenav_model::prior::{Motions, PriorTensors, MOTIONS};
use fusenav_model::{FrameInput, FrameTensors, NavBatch, NavSample, Network, StreamState};
use fusenav_points::{PreprocessConfig, ScanOdometry};

use crate::policy::{Policy, Preprocess};

/// The goal the planner gives when the sequence has no poses: straight ahead.
pub const DEFAULT_GOAL: [f32; 2] = [fusenav_core::nav::GOAL_DISTANCE_M, 0.0];

/// What the network's side reads of a frame.
pub struct StreamInput {
    pub frame: FrameInput,
    /// Ego `(x, y)` metres.
    pub goal: [f32; 2],
    pub motions: Motions,
}

/// Steps 1-3 of a frame, on the sensor thread.
pub struct NetworkInput {
    preprocess: PreprocessConfig,
    /// Goals from the sequence's poses, where it has them.
    goals: Option<Vec<[f32; 2]>>,
    odometry: ScanOdometry,
    /// The motions into the last frames, newest first.
    motions: Motions,
}

impl NetworkInput {
    pub fn new(network: &Network, goals: Option<Vec<[f32; 2]>>) -> Self {
        let preprocess = network.preprocess_config();
        Self {
            odometry: ScanOdometry::new(preprocess.registration.clone()),
            preprocess,
            goals,
            motions: [None; MOTIONS],
        }
    }
}

impl Preprocess for NetworkInput {
    type Input = StreamInput;

    fn prepare(&mut self, frame: &FrameData) -> Result<StreamInput, String> {
        // 1. Input.
        let input = FrameInput::from_frame(frame, &self.preprocess).map_err(|e| e.to_string())?;
        // 2. Prior; over a gap of dropped or scanless frames, the mean motion of one frame.
        let motion_prior = frame
            .scan
            .present()
            .and_then(|scan| self.odometry.next(frame.index, &scan.points))
            .map(|motion| se3::relative_pose_vector(&motion));
        self.motions.rotate_right(1);
        self.motions[0] = motion_prior;
        // 3. Goal.
        let goal = self
            .goals
            .as_ref()
            .and_then(|g| g.get(frame.index).copied())
            .unwrap_or(DEFAULT_GOAL);
        Ok(StreamInput {
            frame: input,
            goal,
            motions: self.motions,
        })
    }
}

/// Steps 4-5 of a frame: the network with its temporal state.
pub struct StreamingNetwork {
    network: Network,
    state: StreamState,
    device: Device,
}

impl StreamingNetwork {
    /// `network` is put in evaluation mode.
    pub fn new(network: &Network, device: &Device) -> Self {
        Self {
            network: network.valid(),
            state: StreamState::default(),
            device: device.clone(),
        }
    }
}

impl Policy for StreamingNetwork {
    type Input = StreamInput;

    fn step(&mut self, input: StreamInput) -> Result<Decision, String> {
        // 4. Network step.
        let output = match &self.network {
            Network::Fusion { model, .. } => {
                let frames = FrameTensors::from_frames(&[&input.frame], &self.device)
                    .map_err(|e| e.to_string())?;
                let goal =
                    Tensor::from_data(TensorData::new(input.goal.to_vec(), [1, 2]), &self.device);
                let prior = PriorTensors::new(&[input.motions], &[input.goal], &self.device);
                let (output, state) =
                    model.step(&frames, goal, &prior, std::mem::take(&mut self.state));
                self.state = state;
                output
            }
            network => {
                let sample = NavSample {
                    frames: vec![input.frame],
                    goal: input.goal,
                    motions: input.motions,
                };
                let batch =
                    NavBatch::from_samples(&[sample], &self.device).map_err(|e| e.to_string())?;
                network.forward(&batch)
            }
        };
        // 5. Decision.
        decisions(output)
            .pop()
            .ok_or_else(|| "the network returned no decision".into())
    }
}
