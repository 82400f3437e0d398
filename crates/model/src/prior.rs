//! The motion prior: the LiDAR odometry of a frame (its scan registered onto
//! the previous frame's, from no motion: one rule for training, evaluation
//! and the runtime's stream), its tensors, and how the head builds on it.

use burn::prelude::*;
pub use fusenav_core::nav::MOTIONS;
use fusenav_core::nav::{RelativePose, POSE_DOF, WAYPOINTS, WAYPOINT_STRIDE};
use fusenav_core::route::{curvature_to, point_on_arc};
use fusenav_core::se3::{pose_from_relative_vector, relative_pose_vector, repeated_positions, yaw};
use fusenav_core::Pose;
use fusenav_kitti::Scan;
use fusenav_points::{register_scans, RegistrationConfig};

/// Waypoints are 0.2 s apart: a step of 2 m is 36 km/h. The scale of a
/// waypoint step without a prior, of a correction to it with one.
const WAYPOINT_STEP_M: f32 = 2.0;
const WAYPOINT_CORRECTION_M: f32 = 0.5;
/// Scales of the prior as a head input: about a frame's travel and turn.
const PRIOR_TRANSLATION_M: f32 = 2.0;
const PRIOR_ROTATION_RAD: f32 = 0.05;
/// The newest motions whose yaw the accelerated extrapolation averages:
/// the turn rate changes faster than the speed.
const TURN_RATE_MOTIONS: usize = 3;
const MAX_TURN_GAIN: f64 = 1.5;
/// Scales of the change of motion from one frame to the next: a frame's
/// change of travel at about 2 m/s², of turn in a curve's entry.
const CHANGE_TRANSLATION_M: f32 = 0.02;
const CHANGE_ROTATION_RAD: f32 = 0.005;
/// Width of the features of one motion (scaled motion or change, and presence).
pub const MOTION_FEATURES: usize = 7;
/// The motions a sample carries ([`MOTIONS`]), newest first: into its last
/// frame (the prior), and into the frames before. Their changes are what
/// tells an accelerating or braking ego from one keeping its speed.
pub type Motions = [Option<RelativePose>; MOTIONS];

/// The width of [`prior_features`] for a reader of `motions` motions.
pub const fn prior_width(motions: usize) -> usize {
    MOTION_FEATURES * motions
}

/// The motion prior of a frame: its scan registered onto the previous
/// frame's, as a relative pose vector `dT = T_prev^-1 * T_curr`
/// (translation, rotation vector). None when a scan is missing or the two
/// do not match.
pub fn motion_prior(
    previous: Option<&Scan>,
    current: Option<&Scan>,
    config: &RegistrationConfig,
) -> Option<RelativePose> {
    register_scans(&previous?.points, &current?.points, config)
        .map(|r| relative_pose_vector(&r.motion))
}

/// The motion prior of each sample's last frame, and the changes of motion
/// before it.
#[derive(Clone, Debug)]
pub struct PriorTensors {
    /// `[B, 6]` relative pose vector; zeros where there is none.
    pub motion: Tensor<2>,
    /// `[B, 1]` 1 where there is one.
    pub present: Tensor<2>,
    /// `[B, 10, 2]` ego metres: the waypoints of keeping that motion
    /// (constant velocity); zeros where there is none.
    pub waypoints: Tensor<3>,
    /// `[B, 10, 2]` ego metres: the waypoints of keeping the change of
    /// speed fitted over the motions ([`accelerated_positions`]), those of
    /// constant velocity where fewer than two motions are present.
    pub accelerated: Tensor<3>,
    /// `[B, 10, 2]` ego metres: the fitted change of speed along the arc to
    /// the goal ([`accelerated_arc_positions`]); zeros where there is no prior.
    pub on_goal_arc: Tensor<3>,
    /// `[B, 7 * (MOTIONS - 1)]` per change (the last frame's motion less the one before,
    /// that one less its predecessor): the scaled change and its presence.
    pub changes: Tensor<2>,
}

impl PriorTensors {
    /// The priors of samples with `motions` and goal points `goals` (ego metres).
    pub fn new(motions: &[Motions], goals: &[[f32; 2]], device: &Device) -> Self {
        let b = motions.len();
        let priors: Vec<Option<RelativePose>> = motions.iter().map(|m| m[0]).collect();
        let changes: Vec<f32> = motions
            .iter()
            .flat_map(|m| {
                m.windows(2).flat_map(|pair| match pair {
                    [Some(newer), Some(older)] => {
                        let mut change: Vec<f32> = (0..POSE_DOF)
                            .map(|i| {
                                let scale = if i < 3 {
                                    CHANGE_TRANSLATION_M
                                } else {
                                    CHANGE_ROTATION_RAD
                                };
                                (newer[i] - older[i]) / scale
                            })
                            .collect();
                        change.push(1.0);
                        change
                    }
                    _ => vec![0.0; MOTION_FEATURES],
                })
            })
            .collect();
        let motion: Vec<f32> = priors
            .iter()
            .flat_map(|p| p.unwrap_or([0.0; POSE_DOF]))
            .collect();
        let present: Vec<f32> = priors
            .iter()
            .map(|p| if p.is_some() { 1.0 } else { 0.0 })
            .collect();
        let waypoints: Vec<f32> = priors
            .iter()
            .flat_map(|p| match p {
                Some(motion) => repeated_positions(
                    &pose_from_relative_vector(motion),
                    WAYPOINT_STRIDE,
                    WAYPOINTS,
                ),
                None => vec![[0.0; 2]; WAYPOINTS],
            })
            .flatten()
            .collect();
        let accelerated: Vec<f32> = motions
            .iter()
            .zip(waypoints.chunks(2 * WAYPOINTS))
            .flat_map(|(m, constant)| {
                accelerated_positions(m)
                    .map(|p| p.into_iter().flatten().collect())
                    .unwrap_or_else(|| constant.to_vec())
            })
            .collect();
        let on_goal_arc: Vec<f32> = motions
            .iter()
            .zip(goals)
            .flat_map(|(m, &goal)| {
                accelerated_arc_positions(m, goal).unwrap_or_else(|| vec![[0.0; 2]; WAYPOINTS])
            })
            .flatten()
            .collect();
        Self {
            motion: floats(motion, [b, POSE_DOF], device),
            accelerated: floats(accelerated, [b, WAYPOINTS, 2], device),
            on_goal_arc: floats(on_goal_arc, [b, WAYPOINTS, 2], device),
            present: floats(present, [b, 1], device),
            waypoints: floats(waypoints, [b, WAYPOINTS, 2], device),
            changes: floats(changes, [b, prior_width(MOTIONS - 1)], device),
        }
    }
}

/// The motions as a reader of `width` features reads them
/// ([`prior_width`] of 1..=[`MOTIONS`]): `[B, width]`, the scaled prior and
/// its presence, then the changes of motion, newest first.
pub fn prior_features(prior: &PriorTensors, width: usize) -> Tensor<2> {
    let [b, _] = prior.motion.dims();
    let motion = prior.motion.clone();
    let translation = motion.clone().slice([0..b, 0..3]) / PRIOR_TRANSLATION_M;
    let rotation = motion.slice([0..b, 3..6]) / PRIOR_ROTATION_RAD;
    let mut features = vec![translation, rotation, prior.present.clone()];
    if width > MOTION_FEATURES {
        features.push(
            prior
                .changes
                .clone()
                .slice([0..b, 0..width - MOTION_FEATURES]),
        );
    }
    Tensor::cat(features, 1)
}

/// What the waypoints build on where a scan registers: an extrapolation of
/// the motions, which the head corrects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WaypointBase {
    /// The last motion kept.
    ConstantVelocity,
    /// The fitted change of speed and the newest turn rate kept
    /// ([`accelerated_positions`]).
    Accelerated,
    /// The fitted change of speed along the arc to the goal point
    /// ([`accelerated_arc_positions`]): the route gives the direction, so
    /// a vehicle that drifts off it is drawn back, where a kept turn rate
    /// turns it further.
    AcceleratedOnGoalArc,
}

impl WaypointBase {
    /// The base a config's flags name (None is false, as in checkpoints
    /// written before them); the goal arc keeps the accelerated speed.
    pub fn from_flags(accelerated: Option<bool>, goal_arc: Option<bool>) -> Self {
        match (accelerated.unwrap_or(false), goal_arc.unwrap_or(false)) {
            (_, true) => Self::AcceleratedOnGoalArc,
            (true, false) => Self::Accelerated,
            (false, false) => Self::ConstantVelocity,
        }
    }

    /// The config flags of this base: `(accelerated_base, goal_arc_base)`.
    pub fn flags(self) -> (bool, bool) {
        (
            self != Self::ConstantVelocity,
            self == Self::AcceleratedOnGoalArc,
        )
    }
}

/// The newest present motions (newest first, up to the first gap) as poses.
fn present_poses(motions: &Motions) -> Vec<Pose> {
    motions
        .iter()
        .map_while(|m| m.as_ref().map(pose_from_relative_vector))
        .collect()
}

/// The speed now and its change (metres a frame, per frame) of a
/// least-squares line over the motions' travel (newest first, at least
/// two), which averages out the registration's noise of about a centimetre
/// a frame.
fn fitted_speed(poses: &[Pose]) -> (f64, f64) {
    let speeds: Vec<f64> = poses
        .iter()
        .map(|p| p.translation.vector.xy().norm())
        .collect();
    let n = speeds.len() as f64;
    let mean_age = (n - 1.0) / 2.0;
    let mean_speed = speeds.iter().sum::<f64>() / n;
    let (covariance, variance) = speeds
        .iter()
        .enumerate()
        .fold((0.0, 0.0), |(c, v), (age, s)| {
            let d = age as f64 - mean_age;
            (c + d * (s - mean_speed), v + d * d)
        });
    let change = -covariance / variance;
    ((mean_speed + change * mean_age).max(0.0), change)
}

/// The travel of each future frame at `speed` changing by `change` a frame
/// (down to a stop).
fn travel_per_frame(speed: f64, change: f64) -> impl Iterator<Item = f64> {
    (1..=WAYPOINTS * WAYPOINT_STRIDE).map(move |frame| (speed + frame as f64 * change).max(0.0))
}

/// The positions at the waypoints' frames of keeping the speed's change
/// ([`fitted_speed`]) and the turn per metre of the newest present motions.
/// None with fewer than two.
pub fn accelerated_positions(motions: &Motions) -> Option<Vec<[f32; 2]>> {
    let poses = present_poses(motions);
    if poses.len() < 2 {
        return None;
    }
    let (speed, change) = fitted_speed(&poses);
    let turning = &poses[..poses.len().min(TURN_RATE_MOTIONS)];
    let turn_rate = turning.iter().map(yaw).sum::<f64>() / turning.len() as f64;
    let (mut x, mut y, mut heading) = (0.0f64, 0.0f64, 0.0f64);
    let mut positions = Vec::with_capacity(WAYPOINTS);
    for (frame, travel) in (1..).zip(travel_per_frame(speed, change)) {
        // The turn per metre kept, but no more than half as fast again as
        // now: a yaw rate measured at walking pace does not become a spin.
        if speed > 0.0 {
            heading += turn_rate * (travel / speed).min(MAX_TURN_GAIN);
        }
        x += travel * heading.cos();
        y += travel * heading.sin();
        if frame % WAYPOINT_STRIDE == 0 {
            positions.push([x as f32, y as f32]);
        }
    }
    Some(positions)
}

/// The positions at the waypoints' frames of the fitted change of speed
/// (the last motion's speed kept where there is one motion) along the arc
/// to `goal` ([`fusenav_core::route`]). None without a motion.
pub fn accelerated_arc_positions(motions: &Motions, goal: [f32; 2]) -> Option<Vec<[f32; 2]>> {
    let poses = present_poses(motions);
    let (speed, change) = match poses.as_slice() {
        [] => return None,
        [only] => (only.translation.vector.xy().norm(), 0.0),
        _ => fitted_speed(&poses),
    };
    let kappa = curvature_to(goal);
    let mut travelled = 0.0;
    let mut positions = Vec::with_capacity(WAYPOINTS);
    for (frame, travel) in (1..).zip(travel_per_frame(speed, change)) {
        travelled += travel;
        if frame % WAYPOINT_STRIDE == 0 {
            positions.push(point_on_arc(kappa, travelled));
        }
    }
    Some(positions)
}

/// Waypoints from per-step outputs `[B, 10, 2]`: with a prior, the `base`
/// plus the cumulated corrections; without, the cumulated steps (per
/// sample, by the prior's presence).
pub fn waypoints_on_prior(
    steps: Tensor<3>,
    prior: Option<&PriorTensors>,
    base: WaypointBase,
) -> Tensor<3> {
    match prior {
        Some(prior) => {
            let [b, _] = prior.present.dims();
            let present = prior.present.clone().reshape([b, 1, 1]);
            let scale =
                present.clone() * (WAYPOINT_CORRECTION_M - WAYPOINT_STEP_M) + WAYPOINT_STEP_M;
            let base = match base {
                WaypointBase::ConstantVelocity => &prior.waypoints,
                WaypointBase::Accelerated => &prior.accelerated,
                WaypointBase::AcceleratedOnGoalArc => &prior.on_goal_arc,
            };
            base.clone() + (steps * scale).cumsum(1)
        }
        None => (steps * WAYPOINT_STEP_M).cumsum(1),
    }
}

/// The relative pose from the head's output `[B, 6]`: the prior as
/// registered where there is one, the output where not. A learned
/// correction of the registration's translation fitted the generated
/// scans' error and overshot real scans (docs/network.md, "The motion
/// prior"); a learned rotation's bias of a milliradian a frame drifts the
/// odometry by metres in 100 m.
pub fn pose_on_prior(output: Tensor<2>, prior: Option<&PriorTensors>) -> Tensor<2> {
    match prior {
        Some(prior) => {
            let absent = prior.present.clone().neg() + 1.0;
            prior.motion.clone() + output * absent
        }
        None => output,
    }
}

fn floats<const D: usize>(values: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(values, shape), device)
}
