//! Non-learned baselines.
//! - Constant velocity repeats the last observed motion: speed and turn rate.
//! - Constant acceleration also keeps the last change of speed (down to a
//!   stop): the floor for a model that reads the motion history.
//! - Goal arc keeps its speed along the arc to the goal point (the route).
//! - The oracle drives by the generator's expert rules from the expert's
//!   labelled state of the current frame (its speed, the road's speed, the
//!   vehicle ahead, where it must stop), along the route's known geometry:
//!   privileged perception and no knowledge of future events. It shows
//!   the ceiling that perception must reach.
//!
//! Constant velocity, constant acceleration and goal arc see ground-truth past motion (which no
//! network input holds), so they are strong references for short horizons:
//! a learned model that cannot beat them has not learned to navigate.

use fusenav_core::route::{arc_positions, curvature_to};
use fusenav_core::se3::{repeated_positions, Pose};
use fusenav_data::targets::{
    pose_from_relative_vector, relative_pose_vector, COMMAND_HORIZON, WAYPOINTS, WAYPOINT_STRIDE,
};
use fusenav_data::{Command, SampleData, SampleLabels, SampleRun};

use fusenav_core::driving::{Ahead, DriverStyle};
use fusenav_core::nav::Decision;
use fusenav_data::Predictor;
use fusenav_kitti::sidecar::{ExpertRecord, ROAD_AHEAD_STEP_M};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Baseline {
    ConstantVelocity,
    ConstantAcceleration,
    GoalArc,
    Oracle,
}

impl Baseline {
    pub const ALL: [Baseline; 4] = [
        Baseline::ConstantVelocity,
        Baseline::ConstantAcceleration,
        Baseline::GoalArc,
        Baseline::Oracle,
    ];

    /// The name on the command line.
    pub fn key(self) -> &'static str {
        match self {
            Baseline::ConstantVelocity => "cv",
            Baseline::ConstantAcceleration => "ca",
            Baseline::GoalArc => "arc",
            Baseline::Oracle => "oracle",
        }
    }

    pub fn from_key(key: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|b| b.key() == key)
    }

    /// Waypoints and command of the last frame; the relative pose estimate
    /// of t is dT_{t-1}, the motion before it.
    pub fn predict_one(self, sample: &SampleLabels) -> Decision {
        let motions = sample.past_motion;
        let last = motions.last().copied().unwrap_or([0.0; 6]);
        let before = if motions.len() >= 2 {
            motions[motions.len() - 2]
        } else {
            last
        };
        let step = pose_from_relative_vector(&last);
        let horizon = COMMAND_HORIZON as f64;
        let speed = step.translation.vector.xy().norm(); // metres a frame
        let expert = sample.tags.and_then(|t| t.expert.as_ref());
        let (positions, heading_deg) = match (self, expert) {
            (Baseline::Oracle, Some(expert)) => {
                let route = Route::new(&sample.targets.waypoints);
                let travel = oracle_travel(expert);
                let (_, heading) = route.at(travel[WAYPOINTS - 1]);
                (
                    travel.iter().map(|&s| route.at(s).0).collect(),
                    heading.to_degrees(),
                )
            }
            (Baseline::ConstantVelocity | Baseline::Oracle, _) => (
                repeated_positions(&step, WAYPOINT_STRIDE, WAYPOINTS),
                fusenav_core::se3::yaw(&step).to_degrees() * horizon,
            ),
            (Baseline::ConstantAcceleration, _) => {
                let previous_speed = pose_from_relative_vector(&before)
                    .translation
                    .vector
                    .xy()
                    .norm();
                let change = speed - previous_speed;
                let travel: f64 = (1..=COMMAND_HORIZON)
                    .map(|k| (speed + k as f64 * change).max(0.0))
                    .sum();
                // The command reads the distance over its horizon: the
                // constant-velocity one scaled to the accelerated travel.
                let scale = if speed > 0.0 {
                    travel / (speed * horizon)
                } else {
                    0.0
                };
                (
                    accelerated_positions(&step, change),
                    fusenav_core::se3::yaw(&step).to_degrees() * horizon * scale.min(1.0),
                )
            }
            (Baseline::GoalArc, _) => {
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

/// The positions at the waypoints' frames of repeating `step` with its
/// length changed by `change` metres each frame (down to a stop).
fn accelerated_positions(step: &Pose, change: f64) -> Vec<[f32; 2]> {
    let length = step.translation.vector.norm();
    let mut pose = Pose::identity();
    let mut positions = Vec::with_capacity(WAYPOINTS);
    for frame in 1..=WAYPOINTS * WAYPOINT_STRIDE {
        let scale = if length > 0.0 {
            ((length + frame as f64 * change) / length).max(0.0)
        } else {
            0.0
        };
        let mut scaled = *step;
        scaled.translation.vector *= scale;
        pose *= scaled;
        if frame % WAYPOINT_STRIDE == 0 {
            let p = pose.translation.vector;
            positions.push([p.x as f32, p.y as f32]);
        }
    }
    positions
}

/// Simulation steps of the oracle per frame, as the expert's.
const ORACLE_SUBSTEPS: usize = 4;

/// The speed the road allows `ahead_m` in front of the ego, from the
/// labelled profile (the ego's own where there is none).
fn road_speed(expert: &ExpertRecord, ahead_m: f32) -> f32 {
    let profile = &expert.road_speed_ahead_mps;
    let at = ahead_m / ROAD_AHEAD_STEP_M;
    let k = (at as usize).min(profile.len().saturating_sub(1));
    match (profile.get(k), profile.get(k + 1)) {
        (Some(&a), Some(&b)) => a + (b - a) * (at - k as f32).clamp(0.0, 1.0),
        (Some(&a), None) => a,
        _ => expert.road_speed_mps,
    }
}

/// The distance the expert's rules drive from `expert`'s state by each
/// waypoint's frame, the vehicle ahead keeping its speed and the stop
/// staying where it is.
fn oracle_travel(expert: &ExpertRecord) -> [f64; WAYPOINTS] {
    let style = DriverStyle::default();
    let dt = 0.1 / ORACLE_SUBSTEPS as f32;
    let (mut v, mut a, mut s) = (expert.speed_mps, 0.0f32, 0.0f32);
    let mut travel = [0.0; WAYPOINTS];
    for step in 0..WAYPOINTS * WAYPOINT_STRIDE * ORACLE_SUBSTEPS {
        let t = step as f32 * dt;
        let lead = expert.lead.map(|(gap, speed)| Ahead {
            gap_m: gap + speed * t - s,
            speed,
        });
        let stop = expert.stop_m.map(|gap| Ahead {
            gap_m: gap - s,
            speed: 0.0,
        });
        let ahead = lead
            .into_iter()
            .chain(stop)
            .min_by(|x, y| x.gap_m.total_cmp(&y.gap_m));
        let (wanted, _) = style.idm(v, road_speed(expert, s + v * style.anticipation_s), ahead);
        a = style.bounded(a, wanted, dt);
        v = (v + a * dt).max(0.0);
        s += v * dt;
        let done = step + 1;
        if done % (WAYPOINT_STRIDE * ORACLE_SUBSTEPS) == 0 {
            travel[done / (WAYPOINT_STRIDE * ORACLE_SUBSTEPS) - 1] = f64::from(s);
        }
    }
    travel
}

/// The route ahead as a polyline from the ego through the true waypoints
/// (its geometry is the map's), continued straight beyond the last.
struct Route {
    points: Vec<[f64; 2]>,
    along: Vec<f64>,
}

impl Route {
    fn new(waypoints: &[[f32; 2]]) -> Self {
        let mut points = vec![[0.0, 0.0]];
        for w in waypoints {
            let p = [f64::from(w[0]), f64::from(w[1])];
            let last = points[points.len() - 1];
            if (p[0] - last[0]).hypot(p[1] - last[1]) > 0.05 {
                points.push(p);
            }
        }
        if points.len() == 1 {
            points.push([1.0, 0.0]);
        }
        let mut along = vec![0.0];
        for w in points.windows(2) {
            along.push(along[along.len() - 1] + (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]));
        }
        Self { points, along }
    }

    /// The point `s` metres along, and the heading there (radians).
    fn at(&self, s: f64) -> ([f32; 2], f64) {
        let k = self
            .along
            .partition_point(|&x| x <= s)
            .clamp(1, self.points.len() - 1)
            - 1;
        let (a, b) = (self.points[k], self.points[k + 1]);
        let length = (self.along[k + 1] - self.along[k]).max(1e-9);
        let f = (s - self.along[k]) / length;
        (
            [
                (a[0] + (b[0] - a[0]) * f) as f32,
                (a[1] + (b[1] - a[1]) * f) as f32,
            ],
            (b[1] - a[1]).atan2(b[0] - a[0]),
        )
    }
}

impl Predictor for Baseline {
    fn name(&self) -> String {
        match self {
            Baseline::ConstantVelocity => "constant velocity".into(),
            Baseline::ConstantAcceleration => "constant acceleration".into(),
            Baseline::GoalArc => "goal arc".into(),
            Baseline::Oracle => "oracle".into(),
        }
    }

    fn predict(&mut self, samples: &[SampleData]) -> Result<Vec<Decision>, String> {
        Ok(samples
            .iter()
            .map(|s| self.predict_one(&s.labels()))
            .collect())
    }

    fn predict_runs(&mut self, runs: &[SampleRun]) -> Result<Vec<Decision>, String> {
        Ok(runs
            .iter()
            .flat_map(|run| (0..run.members.len()).map(|j| self.predict_one(&run.labels_of(j))))
            .collect())
    }

    fn batch_size(&self) -> usize {
        64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_acceleration_keeps_the_change_of_speed_down_to_a_stop() {
        let step = pose_from_relative_vector(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let speeding_up = accelerated_positions(&step, 0.1);
        for (k, p) in speeding_up.iter().enumerate() {
            let frames = 2 * (k + 1);
            let travel: f64 = (1..=frames).map(|j| 1.0 + 0.1 * j as f64).sum();
            assert!(
                (f64::from(p[0]) - travel).abs() < 1e-4,
                "{k}: {p:?} against {travel}"
            );
            assert!(p[1].abs() < 1e-6);
        }
        // 0.7, 0.4, 0.1 m, then stopped.
        let braking = accelerated_positions(&step, -0.3);
        assert!(
            braking[1..].iter().all(|p| (p[0] - 1.2).abs() < 1e-5),
            "{braking:?}"
        );
    }
}
