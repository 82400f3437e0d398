//! Non-learned baselines that extrapolate the last observed motion.
//! - Constant velocity repeats it: speed and turn rate.
//! - Goal arc keeps its speed along the arc to the goal point (the route).
//!
//! Both see ground-truth past motion (which no network input holds), so
//! they are strong references for short horizons: a learned model that
//! cannot beat them has not learned to navigate.

use fusenav_core::route::{arc_positions, curvature_to};
use fusenav_core::se3::repeated_positions;
use fusenav_data::targets::{
    pose_from_relative_vector, relative_pose_vector, COMMAND_HORIZON, WAYPOINTS, WAYPOINT_STRIDE,
};
use fusenav_data::{Command, SampleData};

use fusenav_core::nav::Decision;
use fusenav_data::Predictor;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Baseline {
    ConstantVelocity,
    GoalArc,
}

impl Baseline {
    pub const ALL: [Baseline; 2] = [Baseline::ConstantVelocity, Baseline::GoalArc];

    /// The name on the command line.
    pub fn key(self) -> &'static str {
        match self {
            Baseline::ConstantVelocity => "cv",
            Baseline::GoalArc => "arc",
        }
    }

    pub fn from_key(key: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|b| b.key() == key)
    }

    /// Waypoints and command of the last frame; the relative pose estimate
    /// of t is dT_{t-1}, the motion before it.
    pub fn predict_one(self, sample: &SampleData) -> Decision {
        let motions = &sample.past_motion;
        let last = motions.last().copied().unwrap_or([0.0; 6]);
        let before = if motions.len() >= 2 {
            motions[motions.len() - 2]
        } else {
            last
        };
        let step = pose_from_relative_vector(&last);
        let horizon = COMMAND_HORIZON as f64;
        let speed = step.translation.vector.xy().norm(); // metres a frame
        let (positions, heading_deg) = match self {
            Baseline::ConstantVelocity => (
                repeated_positions(&step, WAYPOINT_STRIDE, WAYPOINTS),
                fusenav_core::se3::yaw(&step).to_degrees() * horizon,
            ),
            Baseline::GoalArc => {
                let goal = sample.targets.goal;
                (
                    arc_positions(goal, speed * WAYPOINT_STRIDE as f64, WAYPOINTS),
                    (curvature_to(goal) * speed * horizon).to_degrees(),
                )
            }
        };
        Decision {
            waypoints: std::array::from_fn(|k| positions[k]),
            command: Command::of_drive(speed * horizon, heading_deg).index(),
            relative_pose: relative_pose_vector(&pose_from_relative_vector(&before)),
            bev: None,
            reliability: None,
            fusion_weights: None,
        }
    }
}

impl Predictor for Baseline {
    fn name(&self) -> String {
        match self {
            Baseline::ConstantVelocity => "constant velocity".into(),
            Baseline::GoalArc => "goal arc".into(),
        }
    }

    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Decision>, String> {
        Ok(samples.iter().map(|s| self.predict_one(s)).collect())
    }

    fn batch_size(&self) -> usize {
        64
    }
}
