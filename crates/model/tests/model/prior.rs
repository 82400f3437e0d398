//! The motion prior: its constant-velocity waypoints, and which models read it.

use burn::prelude::*;
use fusenav_model::prior::PriorTensors;
use fusenav_model::{NavBatch, Variant};

use crate::common;

#[test]
fn the_prior_extrapolates_at_constant_velocity() {
    let device = Device::flex();
    let straight = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let prior = PriorTensors::new(&[Some(straight), None], &device);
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
}

/// Every output but the BEV grid moves with the prior, except in the
/// camera-only model, which has no LiDAR to register.
#[test]
fn models_with_lidar_read_the_prior_and_camera_only_does_not() {
    let device = Device::flex();
    let config = common::small_config();
    let slow = common::sample(&config, 2);
    let mut fast = slow.clone();
    fast.motion_prior = Some([2.0, 0.0, 0.0, 0.0, 0.0, -0.02]);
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
