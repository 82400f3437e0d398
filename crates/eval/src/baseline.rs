//! The constant-velocity baseline: the last observed motion, extrapolated.
//! It sees ground-truth past motion (which no network input holds), so it is
//! a strong reference for short horizons: a learned model that cannot beat
//! it has not learned to navigate.

use fusenav_core::se3::repeated_positions;
use fusenav_data::targets::{
    pose_from_relative_vector, relative_pose_vector, COMMAND_HORIZON, STOP_DISTANCE_M,
    TURN_THRESHOLD_DEG, WAYPOINTS, WAYPOINT_STRIDE,
};
use fusenav_data::{Command, SampleData};

use crate::predictor::{Prediction, Predictor};

pub struct ConstantVelocity;

impl ConstantVelocity {
    /// Waypoints and command from repeating dT_t (the motion from t-1 to t);
    /// the relative pose estimate of t is dT_{t-1}, the motion before it.
    pub fn predict_one(sample: &SampleData) -> Prediction {
        let motions = &sample.past_motion;
        let last = motions.last().copied().unwrap_or([0.0; 6]);
        let before = if motions.len() >= 2 {
            motions[motions.len() - 2]
        } else {
            last
        };
        let step = pose_from_relative_vector(&last);
        let positions = repeated_positions(&step, WAYPOINT_STRIDE, WAYPOINTS);
        let waypoints = std::array::from_fn(|k| positions[k]);
        let horizon = COMMAND_HORIZON as f64;
        let distance = step.translation.vector.norm() * horizon;
        let heading = fusenav_core::se3::yaw(&step).to_degrees() * horizon;
        let command = if distance < STOP_DISTANCE_M {
            Command::Stop
        } else if heading > TURN_THRESHOLD_DEG {
            Command::Left
        } else if heading < -TURN_THRESHOLD_DEG {
            Command::Right
        } else {
            Command::Straight
        };
        Prediction {
            waypoints,
            command: command.index(),
            relative_pose: relative_pose_vector(&pose_from_relative_vector(&before)),
            bev: None,
            reliability: None,
            fusion_weights: None,
        }
    }
}

impl Predictor for ConstantVelocity {
    fn name(&self) -> String {
        "constant velocity".into()
    }

    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Prediction>, String> {
        Ok(samples.iter().map(Self::predict_one).collect())
    }

    fn batch_size(&self) -> usize {
        64
    }
}
