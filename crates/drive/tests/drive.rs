//! Closed-loop drives of small generated routes: the expert, through the
//! same controller and car as any driver, completes them without an
//! infraction; constant velocity does worse; an untrained network drives
//! from the rendered sensors; every drive is deterministic.

use burn::prelude::Device;
use fusenav_drive::infractions::Infraction;
use fusenav_drive::policy::{sensor_frame, ConstantVelocity, Expert, GoalArc, NetworkDriver};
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
        assert!(
            r.max_offset_m < 0.3 && r.mean_offset_m <= r.max_offset_m,
            "{}: {} m off the lane's centre",
            r.route,
            r.max_offset_m
        );
        // Its own drive takes its own time.
        assert!(
            (r.time_ratio - 1.0).abs() < 0.05,
            "{}: {}",
            r.route,
            r.time_ratio
        );
    }
    let again = drive(&worlds[0], &mut Expert, DriveOptions::default()).unwrap();
    assert_eq!(again.records.len(), expert[0].records.len());
    assert_eq!(again.poses, expert[0].poses, "deterministic");

    let cv: Vec<_> = worlds
        .iter()
        .map(|w| drive(w, &mut ConstantVelocity, DriveOptions::default()).unwrap())
        .collect();
    // Until the policy takes over, the expert drives; then the policy.
    let late = DriveOptions {
        takeover_steps: 20,
        ..DriveOptions::default()
    };
    let late = drive(&worlds[0], &mut ConstantVelocity, late).unwrap();
    assert_eq!(late.poses[..20], expert[0].poses[..20]);
    assert_eq!(cv[0].poses[..9], expert[0].poses[..9]);
    assert_ne!(cv[0].poses[..20], expert[0].poses[..20]);
    let (e, c) = (summarise(&expert), summarise(&cv));
    assert!(
        c.driving_score < e.driving_score,
        "cv {} vs expert {}",
        c.driving_score,
        e.driving_score
    );
    assert_eq!(e.per_km.len(), Infraction::ALL.len());
    assert!(
        c.mean_offset_m > e.mean_offset_m,
        "cv {} m vs expert {} m off the route",
        c.mean_offset_m,
        e.mean_offset_m
    );
    // A collision says what was hit and where: touching the ego's box.
    for event in cv.iter().flat_map(|r| &r.events) {
        assert_eq!(
            event.kind.is_collision(),
            event.contact.is_some(),
            "{event:?}"
        );
        if let Some(contact) = event.contact {
            let [x, y] = contact.at;
            assert!(x.abs() < 6.0 && y.abs() < 4.0, "{event:?}");
        }
    }
    // A step's picture: the camera and the bird's-eye view side by side,
    // a red border where an infraction happened and none where not.
    let red = image::Rgb([255, 30, 30]);
    let clean = fusenav_drive::video::step_picture(&worlds[0], &expert[0], 10).unwrap();
    let camera_width = worlds[0].camera.size.width;
    assert!(clean.width() > camera_width + 300, "{} wide", clean.width());
    assert_ne!(*clean.get_pixel(0, 0), red);
    let (world, crashed) = worlds
        .iter()
        .zip(&cv)
        .find(|(_, r)| !r.events.is_empty())
        .expect("constant velocity has an infraction");
    let event = &crashed.events[0];
    let k = crashed
        .records
        .iter()
        .position(|r| r.step == event.step)
        .unwrap();
    let marked = fusenav_drive::video::step_picture(world, crashed, k).unwrap();
    assert_eq!(*marked.get_pixel(0, 0), red, "{event:?}");
}

#[test]
fn a_network_drives_from_the_rendered_sensors() {
    let config = routes();
    let world = SequenceRenderer::new(&config, &config.sequences[1]).unwrap();
    let device = Device::flex();
    let network = Network::new(
        ModelKind::Fusion,
        "full",
        true,
        fusenav_model::prior::MOTIONS,
        fusenav_model::prior::WaypointBase::AcceleratedOnGoalArc,
        &device,
    )
    .unwrap();
    let run = || {
        let mut driver = NetworkDriver::new("untrained".into(), &network, &device);
        // Three seconds of driving: an untrained network may just stand.
        let options = DriveOptions {
            time_limit_s: Some(3.0),
            ..DriveOptions::default()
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

/// What a closed-loop network sees at the expert's own pose is what the
/// dataset holds for that frame: the same image, the same scan (to the
/// precision of the files), the same projection. So open-loop and
/// closed-loop figures judge one input.
#[test]
fn the_sensors_at_the_experts_pose_are_the_dataset_frame() {
    let mut config = routes();
    config.sequences.truncate(1);
    config.sequences[0].frames = 12;
    let dir = tempfile::tempdir().unwrap();
    fusenav_synth::generate(&config, dir.path(), &mut |_| {
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    let world = SequenceRenderer::new(&config, &config.sequences[0]).unwrap();
    let sequence =
        fusenav_kitti::sequence::open_odometry_sequence(&dir.path().join("sequences/t0")).unwrap();
    for k in [0, 5, 11] {
        let (disk, faults) = fusenav_runtime::pipeline::read_frame(&sequence, k);
        assert!(faults.is_empty(), "{faults:?}");
        let live = sensor_frame(&world, k, world.pose(k), &world.scene(k));
        assert_eq!(live.image, disk.image, "frame {k}: the image");
        let (a, b) = (live.scan.present().unwrap(), disk.scan.present().unwrap());
        assert_eq!(a.points.len(), b.points.len(), "frame {k}");
        for (p, q) in a.points.iter().zip(&b.points) {
            let apart = (p.x - q.x)
                .abs()
                .max((p.y - q.y).abs())
                .max((p.z - q.z).abs());
            assert!(apart < 1e-5 && (p.reflectance - q.reflectance).abs() < 1e-6);
        }
        let (pa, pb) = (live.projection.unwrap(), disk.projection.unwrap());
        assert_eq!(pa.size, pb.size);
        let worst = (pa.pixel_from_velo - pb.pixel_from_velo).abs().max();
        assert!(worst < 1e-3, "frame {k}: projections differ by {worst}");
    }
}

/// A recorded drive is a training sequence: its frames are what the policy
/// saw, cut before its first collision, and a sample's targets are the
/// expert's plan from where the policy went, not the policy's own drive.
#[test]
fn a_recorded_drive_trains_on_the_experts_plan_from_where_the_policy_went() {
    use fusenav_data::sample::SampleSet;
    use fusenav_data::targets::{targets_at, targets_from_plan};
    use fusenav_drive::record::Recording;
    use fusenav_kitti::dataset::{CustomSplit, DatasetConfig, Part, Split, WindowConfig};

    let config = routes();
    let world = SequenceRenderer::new(&config, &config.sequences[1]).unwrap();
    let root = tempfile::tempdir().unwrap();
    // Along the route at its own speed, blind to what is on it.
    let mut policy = GoalArc;
    let mut recording = Recording::new(&mut policy, root.path(), "t1").unwrap();
    let result = drive(&world, &mut recording, DriveOptions::default()).unwrap();
    let kept = recording.finish(&world, &result).unwrap();
    let first_collision = result
        .events
        .iter()
        .filter(|e| e.kind.is_collision())
        .map(|e| e.step)
        .min();
    assert_eq!(
        kept,
        first_collision.unwrap_or(result.steps),
        "{:?}",
        result.events
    );
    assert!(kept > 40, "{kept} frames kept");
    let sequences = root.path().join("sequences");
    assert!(!sequences.join("t1.partial").exists());
    let images = std::fs::read_dir(sequences.join("t1/image_2"))
        .unwrap()
        .count();
    assert_eq!(images, kept);

    let dataset = DatasetConfig {
        root: root.path().to_path_buf(),
        split: Split::Custom(CustomSplit {
            train: vec!["t1".into()],
            val: vec![],
            test: vec![],
        }),
        window: WindowConfig::default(),
    };
    let set = SampleSet::open(&dataset, Part::Train).unwrap();
    // Every frame from the window's first: the plans need no future frames.
    assert_eq!(
        set.len(),
        kept - 3,
        "{} samples of {kept} frames",
        set.len()
    );
    assert_eq!(set.samples().last().map(|s| s.frame), Some(kept - 1));
    let mut unlike_the_drive = 0;
    for i in (0..set.len()).step_by(7) {
        let sample = set.load(i).unwrap();
        let t = sample.frame;
        let plan = sample
            .tags
            .as_ref()
            .unwrap()
            .expert
            .as_ref()
            .unwrap()
            .plan
            .as_ref()
            .unwrap();
        let poses = set.ego_poses(&set.samples()[i]);
        assert_eq!(Some(sample.targets), targets_from_plan(poses, t, plan));
        // The policy's own drive, where the frames hold its future.
        if let Some(driven) = targets_at(poses, t) {
            let apart = (sample.targets.waypoints[9][0] - driven.waypoints[9][0]).abs();
            if apart > 1.0 {
                unlike_the_drive += 1;
            }
        }
        // The frame is the policy's view: the pose it drove at.
        assert_eq!(
            sample.current().image.present().map(|i| i.width()),
            Some(world.camera.size.width)
        );
    }
    assert!(
        unlike_the_drive > 0,
        "constant velocity drove as the expert plans"
    );
}
