//! The motion prior: the LiDAR odometry of a frame (its scan registered onto
//! the previous frame's, from no motion: one rule for training, evaluation
//! and the runtime's stream), its tensors, and how the head builds on it.

use burn::prelude::*;
use fusenav_core::nav::{RelativePose, POSE_DOF, WAYPOINTS, WAYPOINT_STRIDE};
use fusenav_core::se3::{pose_from_relative_vector, relative_pose_vector, repeated_positions};
use fusenav_kitti::Scan;
use fusenav_points::{register_scans, RegistrationConfig};

/// Waypoints are 0.2 s apart: a step of 2 m is 36 km/h. The scale of a
/// waypoint step without a prior, of a correction to it with one.
const WAYPOINT_STEP_M: f32 = 2.0;
const WAYPOINT_CORRECTION_M: f32 = 0.5;
/// The same for the relative pose (its own units: metres and radians).
const POSE_CORRECTION: f32 = 0.1;
/// Scales of the prior as a head input: about a frame's travel and turn.
const PRIOR_TRANSLATION_M: f32 = 2.0;
const PRIOR_ROTATION_RAD: f32 = 0.05;
/// Width of [`prior_features`].
pub const PRIOR_FEATURES: usize = 7;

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

/// The motion prior of each sample's last frame.
#[derive(Clone, Debug)]
pub struct PriorTensors {
    /// `[B, 6]` relative pose vector; zeros where there is none.
    pub motion: Tensor<2>,
    /// `[B, 1]` 1 where there is one.
    pub present: Tensor<2>,
    /// `[B, 10, 2]` ego metres: the waypoints of keeping that motion
    /// (constant velocity); zeros where there is none.
    pub waypoints: Tensor<3>,
}

impl PriorTensors {
    pub fn new(priors: &[Option<RelativePose>], device: &Device) -> Self {
        let b = priors.len();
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
        Self {
            motion: floats(motion, [b, POSE_DOF], device),
            present: floats(present, [b, 1], device),
            waypoints: floats(waypoints, [b, WAYPOINTS, 2], device),
        }
    }
}

/// The motion prior as the head reads it: `[B, 7]` scaled motion and presence.
pub fn prior_features(prior: &PriorTensors) -> Tensor<2> {
    let [b, _] = prior.motion.dims();
    let motion = prior.motion.clone();
    let translation = motion.clone().slice([0..b, 0..3]) / PRIOR_TRANSLATION_M;
    let rotation = motion.slice([0..b, 3..6]) / PRIOR_ROTATION_RAD;
    Tensor::cat(vec![translation, rotation, prior.present.clone()], 1)
}

/// Waypoints from per-step outputs `[B, 10, 2]`: with a prior, its
/// extrapolation plus the cumulated corrections; without, the cumulated
/// steps (per sample, by the prior's presence).
pub fn waypoints_on_prior(steps: Tensor<3>, prior: Option<&PriorTensors>) -> Tensor<3> {
    match prior {
        Some(prior) => {
            let [b, _] = prior.present.dims();
            let present = prior.present.clone().reshape([b, 1, 1]);
            let scale =
                present.clone() * (WAYPOINT_CORRECTION_M - WAYPOINT_STEP_M) + WAYPOINT_STEP_M;
            prior.waypoints.clone() + (steps * scale).cumsum(1)
        }
        None => (steps * WAYPOINT_STEP_M).cumsum(1),
    }
}

/// The relative pose from the head's output `[B, 6]`: the prior plus a
/// small correction where there is one, the output itself where not.
pub fn pose_on_prior(output: Tensor<2>, prior: Option<&PriorTensors>) -> Tensor<2> {
    match prior {
        Some(prior) => {
            let scale = prior.present.clone() * (POSE_CORRECTION - 1.0) + 1.0;
            prior.motion.clone() + output * scale
        }
        None => output,
    }
}

fn floats<const D: usize>(values: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(values, shape), device)
}
