//! A missing modality gets a fusion weight near zero, and the outputs stay finite.

use burn::prelude::*;
use fusenav_model::{FusionNetConfig, NavBatch, NavSample, Variant};

use crate::common;

/// A batch of one two-frame sample with the sensors given.
fn batch(config: &FusionNetConfig, image: bool, lidar: bool, device: &Device) -> NavBatch {
    let sample = NavSample {
        frames: (0..2)
            .map(|t| common::frame(config, t, image, lidar))
            .collect(),
        goal: [30.0, 0.0],
        motions: Default::default(),
    };
    NavBatch::from_samples(&[sample], device).unwrap()
}

fn weights(image: bool, lidar: bool) -> (Vec<f32>, Vec<f32>) {
    let device = Device::flex();
    let config = common::small_config();
    let batch = batch(&config, image, lidar, &device);
    let mut outputs = Vec::new();
    for variant in [Variant::Full, Variant::FixedFusion] {
        let model = variant.apply(config.clone()).init(&device).unwrap();
        let out = model.forward(&batch);
        for v in [
            common::values(out.waypoints.clone()),
            common::values(out.bev_logits.clone()),
        ] {
            assert!(
                v.iter().all(|x| x.is_finite()),
                "{}: non-finite output",
                variant.name()
            );
        }
        outputs.push(common::values(out.fusion_weights));
    }
    (outputs.remove(0), outputs.remove(0))
}

#[test]
fn an_empty_scan_gets_a_lidar_weight_near_zero() {
    let (adaptive, fixed) = weights(true, false);
    assert!(
        adaptive[1] < 1e-3 && adaptive[1].is_finite(),
        "{adaptive:?}"
    );
    assert!((adaptive[0] - 1.0).abs() < 1e-3);
    assert_eq!(fixed, vec![1.0, 0.0]);
}

#[test]
fn a_missing_image_gets_a_camera_weight_near_zero() {
    let (adaptive, _) = weights(false, true);
    assert!(
        adaptive[0] < 1e-3 && adaptive[0].is_finite(),
        "{adaptive:?}"
    );
}

#[test]
fn with_both_sensors_both_weigh() {
    let (adaptive, fixed) = weights(true, true);
    assert!(adaptive.iter().all(|w| *w > 0.05), "{adaptive:?}");
    assert_eq!(fixed, vec![0.5, 0.5]);
}

#[test]
fn a_single_sensor_variant_gives_all_weight_to_its_sensor_whatever_the_frame_holds() {
    let device = Device::flex();
    let config = common::small_config();
    let batch = batch(&config, true, true, &device);
    for (variant, expected) in [
        (Variant::LidarOnly, vec![0.0, 1.0]),
        (Variant::CameraOnly, vec![1.0, 0.0]),
    ] {
        let model = variant.apply(config.clone()).init(&device).unwrap();
        let weights = common::values(model.forward(&batch).fusion_weights);
        assert_eq!(weights, expected, "{}", variant.name());
    }
}
