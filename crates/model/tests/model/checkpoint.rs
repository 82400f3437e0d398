//! Save / load gives a model with identical outputs.

use burn::prelude::*;
use fusenav_model::checkpoint::{load, save, RECORD_FILE};
use fusenav_model::{FusionNetConfig, NavModel, TransFuserConfig};

use crate::common;

#[test]
fn save_then_load_gives_identical_outputs() {
    let device = Device::flex();
    let config = common::small_config();
    let batch = common::batch(&config, 1, 2, &device);
    let model = config.init(&device).unwrap();
    let dir = tempfile::tempdir().unwrap();
    save(&model, &config, dir.path()).unwrap();
    let bytes = std::fs::metadata(dir.path().join(RECORD_FILE))
        .unwrap()
        .len();
    assert!(bytes > 100_000 && bytes < 20_000_000, "{bytes} bytes");
    let (loaded, loaded_config) = load::<FusionNetConfig>(dir.path(), &device).unwrap();
    assert_eq!(loaded_config.points.centres, config.points.centres);
    let (a, b) = (model.predict(&batch), loaded.predict(&batch));
    assert_eq!(common::max_abs_diff(a.waypoints, b.waypoints), 0.0);
    assert_eq!(common::max_abs_diff(a.bev_logits, b.bev_logits), 0.0);
    assert_eq!(
        common::max_abs_diff(a.fusion_weights, b.fusion_weights),
        0.0
    );
}

#[test]
fn the_peer_round_trips_and_a_missing_checkpoint_is_an_error() {
    let device = Device::flex();
    let config = TransFuserConfig::new();
    let model = config.init(&device);
    let dir = tempfile::tempdir().unwrap();
    save(&model, &config, dir.path()).unwrap();
    let batch = common::batch(&common::small_config(), 1, 1, &device);
    let (loaded, _) = load::<TransFuserConfig>(dir.path(), &device).unwrap();
    assert_eq!(
        common::max_abs_diff(
            model.predict(&batch).waypoints,
            loaded.predict(&batch).waypoints
        ),
        0.0
    );
    assert!(load::<FusionNetConfig>(&dir.path().join("nowhere"), &device).is_err());
}
