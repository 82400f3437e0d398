//! Closed-loop drives of small generated routes: the expert, through the
//! same controller and car as any driver, completes them without an
//! infraction; constant velocity does worse; an untrained network drives
//! from the rendered sensors; every drive is deterministic.

use burn::prelude::Device;
use fusenav_drive::infractions::Infraction;
use fusenav_drive::policy::{ConstantVelocity, Expert, NetworkDriver};
use fusenav_drive::{drive, summarise, DriveOptions, RouteEnd};
use fusenav_model::{ModelKind, Network};
use fusenav_synth::{SequenceRenderer, SynthConfig};

fn routes() -> SynthConfig {
    let text = r#"
        seed = 31
        [camera]
        scale = 0.25
        [lidar]
        beams = 16
        azimuth_steps = 256
        [[sequence]]
        id = "t0"
        source = "procedural"
        frames = 150
        [[sequence.scenario]]
        from_frame = 0
        light = "day"
        traffic = "dense"
        [[sequence]]
        id = "t1"
        source = "procedural"
        frames = 150
        [[sequence.scenario]]
        from_frame = 0
        light = "night"
    "#;
    SynthConfig::from_toml("routes.toml".as_ref(), text).unwrap()
}

#[test]
fn the_expert_drives_its_routes_cleanly_and_constant_velocity_does_not() {
    let config = routes();
    let worlds: Vec<_> = config
        .sequences
        .iter()
        .map(|s| SequenceRenderer::new(&config, s).unwrap())
        .collect();
    let expert: Vec<_> = worlds
        .iter()
        .map(|w| drive(w, &mut Expert, DriveOptions::default()).unwrap())
        .collect();
    for r in &expert {
        assert_eq!(r.end, RouteEnd::Completed, "{} {:?}", r.route, r.events);
        assert!(r.events.is_empty(), "{}: {:?}", r.route, r.events);
        assert_eq!(r.driving_score, 100.0);
        assert!(r.length_m > 30.0, "{} m", r.length_m);
        // It keeps to its lane through the controller.
        let worst = r
            .records
            .iter()
            .map(|s| s.route_d.abs())
            .fold(0.0, f32::max);
        assert!(worst < 0.3, "{}: {worst} m off the lane's centre", r.route);
    }
    let again = drive(&worlds[0], &mut Expert, DriveOptions::default()).unwrap();
    assert_eq!(again.records.len(), expert[0].records.len());
    assert_eq!(again.poses, expert[0].poses, "deterministic");

    let cv: Vec<_> = worlds
        .iter()
        .map(|w| drive(w, &mut ConstantVelocity, DriveOptions::default()).unwrap())
        .collect();
    let (e, c) = (summarise(&expert), summarise(&cv));
    assert!(
        c.driving_score < e.driving_score,
        "cv {} vs expert {}",
        c.driving_score,
        e.driving_score
    );
    assert_eq!(e.per_km.len(), Infraction::ALL.len());
}

#[test]
fn a_network_drives_from_the_rendered_sensors() {
    let config = routes();
    let world = SequenceRenderer::new(&config, &config.sequences[1]).unwrap();
    let device = Device::flex();
    let network = Network::new(ModelKind::Fusion, "full", true, &device).unwrap();
    let run = || {
        let mut driver = NetworkDriver::new("untrained".into(), &network, &device);
        // Three seconds of driving: an untrained network may just stand.
        let options = DriveOptions {
            time_limit_s: Some(3.0),
        };
        drive(&world, &mut driver, options).unwrap()
    };
    let (a, b) = (run(), run());
    // Within its three seconds, or sooner off the road: it is untrained.
    assert!(
        a.steps > 0 && a.steps <= 30,
        "{} steps, {:?}",
        a.steps,
        a.end
    );
    assert!(a.end != RouteEnd::Timeout || a.steps == 30);
    assert_eq!(a.poses, b.poses, "the same model and route drive the same");
    assert!(a.records.iter().all(|s| s.fusion_weights.is_some()));
    assert!((0.0..=100.0).contains(&a.driving_score));
}
