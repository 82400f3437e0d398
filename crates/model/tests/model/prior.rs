//! The motion prior: its constant-velocity waypoints, the changes of motion
//! before it, and which models read them.

use burn::prelude::*;
use fusenav_model::prior::{PriorTensors, MOTIONS};
use fusenav_model::{NavBatch, Variant};

use crate::common;

#[test]
fn the_prior_extrapolates_at_constant_velocity() {
    let device = Device::flex();
    let straight = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let slower = [0.99, 0.0, 0.0, 0.0, 0.0, 0.001];
    let prior = PriorTensors::new(
        &[[Some(straight), Some(slower), None], [None; MOTIONS]],
        &device,
    );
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
    assert_eq!(changes.len(), 2 * 2 * 7);
    assert!(
        changes[0] > 0.0 && changes[5] < 0.0,
        "accelerating, turning less: {changes:?}"
    );
    assert_eq!(changes[6], 1.0);
    assert!(changes[7..].iter().all(|&v| v == 0.0), "{changes:?}");
}

/// Two samples with the same prior, one accelerating into it and one
/// braking: a network reading three motions tells them apart, one built
/// before the motion history (the checkpoints without the field) does not.
#[test]
fn the_changes_of_motion_move_the_waypoints_of_a_network_that_reads_them() {
    let device = Device::flex();
    let config = common::small_config();
    let mut accelerating = common::sample(&config, 2);
    accelerating.motions = [
        Some([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Some([0.98, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Some([0.96, 0.0, 0.0, 0.0, 0.0, 0.0]),
    ];
    let mut braking = accelerating.clone();
    braking.motions = [
        Some([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Some([1.02, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Some([1.04, 0.0, 0.0, 0.0, 0.0, 0.0]),
    ];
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
