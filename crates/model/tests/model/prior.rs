//! The motion prior: its constant-velocity waypoints, the changes of motion
//! before it, and which models read them.

use burn::prelude::*;
use fusenav_model::prior::{
    accelerated_arc_positions, accelerated_positions, Motions, PriorTensors, MOTIONS,
};
use fusenav_model::{NavBatch, Variant};

use crate::common;

#[test]
fn the_prior_extrapolates_at_constant_velocity() {
    let device = Device::flex();
    let straight = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let slower = [0.99, 0.0, 0.0, 0.0, 0.0, 0.001];
    let mut first: Motions = [None; MOTIONS];
    first[..2].copy_from_slice(&[Some(straight), Some(slower)]);
    let prior = PriorTensors::new(&[first, [None; MOTIONS]], &[[30.0, 0.0]; 2], &device);
    let waypoints = common::values(prior.waypoints);
    for k in 0..10 {
        // Waypoint k is frame t + 2(k + 1): 2(k + 1) metres ahead.
        assert!((waypoints[2 * k] - 2.0 * (k + 1) as f32).abs() < 1e-5);
        assert!(waypoints[2 * k + 1].abs() < 1e-6);
    }
    assert!(
        waypoints[20..].iter().all(|&v| v == 0.0),
        "no prior, no waypoints"
    );
    assert_eq!(common::values(prior.present), vec![1.0, 0.0]);
    // Per change: the scaled difference (6) and its presence; the second
    // change of the first row lacks its older motion.
    let changes = common::values(prior.changes);
    assert_eq!(changes.len(), 2 * (MOTIONS - 1) * 7);
    assert!(
        changes[0] > 0.0 && changes[5] < 0.0,
        "accelerating, turning less: {changes:?}"
    );
    assert_eq!(changes[6], 1.0);
    assert!(changes[7..].iter().all(|&v| v == 0.0), "{changes:?}");
    // Two motions make a change of speed: the accelerated base keeps it.
    let accelerated = common::values(prior.accelerated);
    assert!(accelerated[18] > waypoints[18] + 0.1, "{accelerated:?}");
}

/// The accelerated extrapolation keeps the fitted change of speed (down
/// to a stop), averages a registration's noise over the window, and needs
/// two motions in a row.
#[test]
fn the_accelerated_extrapolation_fits_the_change_of_speed() {
    // 1 m a frame now, 0.01 m a frame more each frame: frame k travels 1 + 0.01 k.
    let steady: Motions =
        std::array::from_fn(|age| Some([1.0 - 0.01 * age as f32, 0.0, 0.0, 0.0, 0.0, 0.0]));
    let expected_x = |frames: usize| (1..=frames).map(|k| 1.0 + 0.01 * k as f32).sum::<f32>();
    let positions = accelerated_positions(&steady).unwrap();
    assert_eq!(positions.len(), 10);
    assert!(
        (positions[9][0] - expected_x(20)).abs() < 1e-3,
        "{positions:?}"
    );
    assert!(positions.iter().all(|p| p[1].abs() < 1e-6));
    // Centimetre noise on each motion moves the 2 s point by less than a
    // tenth of what the last two motions alone would say.
    let noisy: Motions = std::array::from_fn(|age| {
        let noise = if age % 2 == 0 { 0.01 } else { -0.01 };
        steady[age].map(|mut m| {
            m[0] += noise;
            m
        })
    });
    let error = (accelerated_positions(&noisy).unwrap()[9][0] - expected_x(20)).abs();
    let mut last_two: Motions = [None; MOTIONS];
    last_two[..2].copy_from_slice(&noisy[..2]);
    let error_of_two = (accelerated_positions(&last_two).unwrap()[9][0] - expected_x(20)).abs();
    assert!(error < 0.1 * error_of_two, "{error} against {error_of_two}");
    // Braking comes to a stop and stays.
    let braking: Motions =
        std::array::from_fn(|age| Some([0.3 + 0.1 * age as f32, 0.0, 0.0, 0.0, 0.0, 0.0]));
    let stop = accelerated_positions(&braking).unwrap();
    assert!(
        stop[9][0] > 0.0 && (stop[9][0] - stop[5][0]).abs() < 1e-6,
        "{stop:?}"
    );
    // A gap after the newest motion leaves one: no change of speed to fit.
    let mut gap = steady;
    gap[1] = None;
    assert!(accelerated_positions(&gap).is_none());
}

/// The goal arc's base travels as the accelerated one does, but where the
/// goal point says, whatever the motions' turn: a car yawing left towards
/// a goal straight ahead is sent straight on.
#[test]
fn the_goal_arc_base_keeps_the_speed_and_follows_the_goal() {
    let turning_left: Motions =
        std::array::from_fn(|age| Some([1.0 - 0.01 * age as f32, 0.0, 0.0, 0.0, 0.0, 0.02]));
    let ahead = accelerated_arc_positions(&turning_left, [30.0, 0.0]).unwrap();
    let accelerated = accelerated_positions(&turning_left).unwrap();
    let length = |p: &[[f32; 2]]| {
        p.iter()
            .scan([0.0f32; 2], |last, q| {
                let d = ((q[0] - last[0]).powi(2) + (q[1] - last[1]).powi(2)).sqrt();
                *last = *q;
                Some(d)
            })
            .sum::<f32>()
    };
    assert!(ahead.iter().all(|p| p[1] == 0.0), "{ahead:?}");
    assert!(accelerated[9][1] > 3.0, "the kept turn: {accelerated:?}");
    assert!((length(&ahead) - length(&accelerated)).abs() < 0.05);
    // A goal to the right bends the path right, on a circle through it.
    let right = accelerated_arc_positions(&turning_left, [20.0, -20.0]).unwrap();
    for p in &right {
        let radius = (p[0].powi(2) + (p[1] + 20.0).powi(2)).sqrt();
        assert!(p[1] < 0.0 && (radius - 20.0).abs() < 1e-3, "{right:?}");
    }
    // One motion: its speed kept; none: no base.
    let mut one: Motions = [None; MOTIONS];
    one[0] = Some([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let kept = accelerated_arc_positions(&one, [30.0, 0.0]).unwrap();
    assert!((kept[9][0] - 10.0).abs() < 1e-4, "{kept:?}");
    assert!(accelerated_arc_positions(&[None; MOTIONS], [30.0, 0.0]).is_none());
}

/// Two samples with the same prior, one accelerating into it and one
/// braking: a network reading three motions tells them apart, one built
/// before the motion history (the checkpoints without the field) does not.
#[test]
fn the_changes_of_motion_move_the_waypoints_of_a_network_that_reads_them() {
    let device = Device::flex();
    let config = common::small_config();
    let mut accelerating = common::sample(&config, 2);
    accelerating.motions =
        std::array::from_fn(|age| Some([1.0 - 0.02 * age as f32, 0.0, 0.0, 0.0, 0.0, 0.0]));
    let mut braking = accelerating.clone();
    braking.motions =
        std::array::from_fn(|age| Some([1.0 + 0.02 * age as f32, 0.0, 0.0, 0.0, 0.0, 0.0]));
    let batch = NavBatch::from_samples(&[accelerating, braking], &device).unwrap();
    for (history, reads) in [(Some(MOTIONS), true), (None, false)] {
        let model = config
            .clone()
            .with_motion_history(history)
            .init(&device)
            .unwrap();
        let out = model.forward(&batch);
        let gap = common::max_abs_diff(
            out.waypoints.clone().slice([0..1, 0..10, 0..2]),
            out.waypoints.slice([1..2, 0..10, 0..2]),
        );
        assert_eq!(
            gap > 1e-4,
            reads,
            "history {history:?}: waypoints differ by {gap}"
        );
    }
}

/// Every output but the BEV grid moves with the prior, except in the
/// camera-only model, which has no LiDAR to register.
#[test]
fn models_with_lidar_read_the_prior_and_camera_only_does_not() {
    let device = Device::flex();
    let config = common::small_config();
    let slow = common::sample(&config, 2);
    let mut fast = slow.clone();
    fast.motions = [Some([2.0, 0.0, 0.0, 0.0, 0.0, -0.02]); MOTIONS];
    let batch = NavBatch::from_samples(&[slow, fast], &device).unwrap();
    for (variant, reads) in [
        (Variant::Full, true),
        (Variant::LidarOnly, true),
        (Variant::CameraOnly, false),
    ] {
        let model = variant.apply(config.clone()).init(&device).unwrap();
        let out = model.forward(&batch);
        let [b, _, _] = out.waypoints.dims();
        assert_eq!(b, 2);
        let gap = common::max_abs_diff(
            out.waypoints.clone().slice([0..1, 0..10, 0..2]),
            out.waypoints.slice([1..2, 0..10, 0..2]),
        );
        assert_eq!(
            gap > 1.0,
            reads,
            "{}: waypoints differ by {gap}",
            variant.name()
        );
    }
}

/// Where a scan registers, the relative pose is the registration's; where
/// none does, the head's output is the pose.
#[test]
fn the_relative_pose_is_the_registered_one_where_there_is_one() {
    let device = Device::flex();
    let config = common::small_config();
    let registered = [1.2, 0.05, -0.01, 0.002, -0.001, -0.02];
    let mut with_prior = common::sample(&config, 3);
    with_prior.motions = [Some(registered); MOTIONS];
    let mut without = with_prior.clone();
    without.motions = [None; MOTIONS];
    let batch = NavBatch::from_samples(&[with_prior, without], &device).unwrap();
    let model = Variant::Full.apply(config).init(&device).unwrap();
    let pose = common::values(model.forward(&batch).relative_pose);
    assert_eq!(pose[..6], registered, "with a prior: {pose:?}");
    assert!(
        pose[6..].iter().zip(&registered).any(|(a, b)| a != b),
        "no prior: the head's own pose {pose:?}"
    );
}
