//! Every variant, and the TransFuser-style peer, returns the outputs of the navigation contract (docs/targets.md)
//! with the documented shapes, all finite.

use burn::prelude::*;

use crate::common;
use fusenav_model::{FusionNetConfig, NavModel, NavOutput, TransFuserConfig, Variant};

fn check(output: &NavOutput, batch: usize, name: &str) {
    assert_eq!(output.waypoints.dims(), [batch, 10, 2], "{name}");
    assert_eq!(output.command_logits.dims(), [batch, 4], "{name}");
    assert_eq!(output.relative_pose.dims(), [batch, 6], "{name}");
    assert_eq!(output.bev_logits.dims(), [batch, 3, 64, 64], "{name}");
    assert_eq!(output.reliability.dims(), [batch, 2], "{name}");
    assert_eq!(output.fusion_weights.dims(), [batch, 2], "{name}");
    for v in [
        common::values(output.waypoints.clone()),
        common::values(output.bev_logits.clone()),
        common::values(output.fusion_weights.clone()),
        common::values(output.relative_pose.clone()),
    ] {
        assert!(v.iter().all(|x| x.is_finite()), "{name}: non-finite output");
    }
}

#[test]
fn every_variant_has_the_output_shapes() {
    let device = Device::flex();
    let base = common::small_config();
    let batch = common::batch(&base, 2, 3, &device);
    for variant in Variant::ALL {
        let config = variant.apply(base.clone());
        let model = config.init(&device).unwrap();
        check(&model.predict(&batch), 2, variant.name());
    }
}

#[test]
fn the_transfuser_peer_has_the_output_shapes() {
    let device = Device::flex();
    let batch = common::batch(&common::small_config(), 2, 2, &device);
    let config = TransFuserConfig::new();
    config.validate().unwrap();
    check(&config.init(&device).predict(&batch), 2, "transfuser");
}

#[test]
fn bad_configs_are_errors_not_panics() {
    let device = Device::flex();
    let mut config = FusionNetConfig::new();
    config.points.radii_m.pop();
    assert!(config.init(&device).is_err());
    let config = FusionNetConfig::new().with_camera(false).with_lidar(false);
    assert!(config.init(&device).is_err());
}
