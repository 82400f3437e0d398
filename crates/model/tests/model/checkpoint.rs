//! Save / load gives a model with identical outputs.

use burn::prelude::*;
use fusenav_model::checkpoint::{load, save, RECORD_FILE};
use fusenav_model::prior::WaypointBase;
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

/// Found by the fuzz driver's `checkpoint` reader (`crates/fuzz`): a
/// `config.json` with a head count of 0 panicked in `validate` (a remainder
/// by zero), a zero width in burn's BatchNorm, a dropout of 1 or more in
/// burn's Dropout, and 4294967296 channels had the process killed for memory while
/// `init` allocated the weights. Each is an error naming `config.json`.
#[test]
fn a_checkpoint_config_with_impossible_sizes_is_an_error() {
    use serde_json::{json, Value};
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let config_path = dir.path().join(fusenav_model::checkpoint::CONFIG_FILE);
    let config = common::small_config();
    save(&config.init(&device).unwrap(), &config, dir.path()).unwrap();
    let fusion = std::fs::read_to_string(&config_path).unwrap();
    let peer_dir = tempfile::tempdir().unwrap();
    let peer = TransFuserConfig::new();
    save(&peer.init(&device), &peer, peer_dir.path()).unwrap();
    let peer_path = peer_dir.path().join(fusenav_model::checkpoint::CONFIG_FILE);
    let transfuser = std::fs::read_to_string(&peer_path).unwrap();

    let broken = |text: &str, pointer: &str, value: Value| {
        let mut v: Value = serde_json::from_str(text).unwrap();
        *v.pointer_mut(pointer).unwrap() = value;
        v.to_string()
    };
    for (pointer, value) in [
        ("/image/transformer_heads", json!(0)),
        ("/temporal/heads", json!(0)),
        ("/image/dropout", json!(2.0)),
        ("/image/dropout", json!(1.0)),
        ("/image/level_channels/0", json!(0)),
        ("/image/stem_channels", json!(4_294_967_296u64)),
        ("/head/bev_channels", json!(4_294_967_296u64)),
        ("/points/neighbours", json!(4_294_967_296u64)),
        ("/fusion/score_sharpness", json!(0.0)),
        ("/fusion/score_sharpness", json!(1e300)),
    ] {
        std::fs::write(&config_path, broken(&fusion, pointer, value.clone())).unwrap();
        let err = load::<FusionNetConfig>(dir.path(), &device)
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with(&format!("{}: ", config_path.display())),
            "{pointer} = {value}: {err}"
        );
    }
    for (pointer, value) in [
        ("/heads", json!(0)),
        ("/channels/0", json!(0)),
        ("/bev_channels", json!(1)),
        ("/channels/0", json!(4_294_967_296u64)),
    ] {
        std::fs::write(&peer_path, broken(&transfuser, pointer, value.clone())).unwrap();
        let err = load::<TransFuserConfig>(peer_dir.path(), &device)
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with(&format!("{}: ", peer_path.display())),
            "{pointer} = {value}: {err}"
        );
    }
}

/// A `config.json` written before the motion-history fields loads as the
/// network it built then: the prior alone, on constant velocity.
#[test]
fn a_config_without_the_motion_fields_reads_the_prior_alone() {
    use burn::config::Config;
    for (json, peer) in [
        (serde_json::to_value(FusionNetConfig::new()).unwrap(), false),
        (serde_json::to_value(TransFuserConfig::new()).unwrap(), true),
    ] {
        let mut json = json;
        let fields = json.as_object_mut().unwrap();
        assert!(fields.contains_key("goal_arc_base"), "{fields:?}");
        for field in ["motion_history", "accelerated_base", "goal_arc_base"] {
            fields.remove(field);
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.json");
        std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();
        let (history, base) = if peer {
            let c = TransFuserConfig::load(&path).unwrap();
            (c.motion_history, (c.accelerated_base, c.goal_arc_base))
        } else {
            let c = FusionNetConfig::load(&path).unwrap();
            (c.motion_history, (c.accelerated_base, c.goal_arc_base))
        };
        assert_eq!((history, base), (None, (None, None)));
        assert_eq!(
            WaypointBase::from_flags(base.0, base.1),
            WaypointBase::ConstantVelocity
        );
    }
}

/// A trained network that gains a light head (a fine-tune's start) predicts
/// what it predicted before, reads the light's state besides, and saves and
/// loads with its head.
#[test]
fn a_network_gaining_a_light_head_predicts_as_before_and_round_trips() {
    let device = Device::flex();
    let config = common::small_config();
    let batch = common::batch(&config, 1, 2, &device);
    let network = fusenav_model::Network::Fusion {
        model: config.init(&device).unwrap(),
        config,
        variant: fusenav_model::Variant::Full,
    };
    let before = network.forward(&batch);
    assert!(before.light_logits.is_none() && !network.has_light_head());
    let network = network.with_light_head(&device).unwrap();
    assert!(network.has_light_head());
    let after = network.forward(&batch);
    assert_eq!(common::max_abs_diff(before.waypoints, after.waypoints), 0.0);
    let logits = after.light_logits.expect("the head's logits");
    assert_eq!(logits.dims(), [1, fusenav_model::light_head::LIGHT_CLASSES]);
    let dir = tempfile::tempdir().unwrap();
    network.save(dir.path()).unwrap();
    let loaded = fusenav_model::Network::load(dir.path(), &device).unwrap();
    assert!(loaded.has_light_head());
    let reloaded = loaded.forward(&batch).light_logits.unwrap();
    assert_eq!(common::max_abs_diff(logits, reloaded), 0.0);
    // The peer has no camera features of the fusion network to read.
    let peer = fusenav_model::Network::Transfuser {
        model: TransFuserConfig::new().init(&device),
        config: TransFuserConfig::new(),
    };
    assert!(peer.with_light_head(&device).is_err());
}
