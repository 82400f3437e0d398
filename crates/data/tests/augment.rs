//! Augmentations keep inputs and targets consistent: a flipped or rotated
//! sample is the sample of a mirrored or rotated world.

use fusenav_core::se3::exp;
use fusenav_core::{ImageSize, Pose, Projection};
use fusenav_data::augment::{
    augment, corrupt, flip, rotate_about_z, scale, AugmentConfig, Augmentation,
};
use fusenav_data::corrupt::{Corruption, Target};
use fusenav_data::targets::targets_at;
use fusenav_data::{Command, FrameData, SampleData};
use fusenav_kitti::sidecar::{BevClass, BevGrid};
use fusenav_kitti::{Observation, Scan, VeloPoint};
use image::RgbImage;
use nalgebra::{Matrix3, Matrix3x4, Vector6};
use rand::SeedableRng;

fn drive(frames: usize, speed: f64, yaw_rate: f64) -> Vec<Pose> {
    let step = exp(&Vector6::new(speed, 0.0, 0.0, 0.0, 0.0, yaw_rate));
    let mut poses = vec![Pose::identity()];
    for _ in 1..frames {
        let last = *poses.last().unwrap();
        poses.push(last * step);
    }
    poses
}

/// A camera looking along x (like KITTI's, off-centre principal point).
fn projection() -> Projection {
    let k = Matrix3::new(60.0, 0.0, 41.0, 0.0, 60.0, 20.0, 0.0, 0.0, 1.0);
    let cam_from_velo = Matrix3x4::new(
        0.0, -1.0, 0.0, 0.06, 0.0, 0.0, -1.0, -0.08, 1.0, 0.0, 0.0, -0.27,
    );
    Projection::new(k * cam_from_velo, ImageSize::new(96, 40))
}

fn sample(yaw_rate: f64) -> SampleData {
    let image = RgbImage::from_fn(96, 40, |x, y| {
        image::Rgb([(x * 2) as u8, (y * 5) as u8, ((x * y) % 251) as u8])
    });
    let points = (0..400)
        .map(|i| {
            let f = i as f32;
            VeloPoint {
                x: 5.0 + (f * 0.37) % 30.0,
                y: ((f * 1.3) % 16.0) - 8.0,
                z: ((f * 0.11) % 3.0) - 1.7,
                reflectance: 0.3,
            }
        })
        .collect();
    let frame = FrameData {
        index: 3,
        stamp_secs: 0.3,
        image: Observation::Present(image),
        scan: Observation::Present(Scan {
            points,
            dropped_non_finite: 0,
        }),
        projection: Some(projection()),
    };
    let mut bev = BevGrid::default();
    let (r, c) = BevGrid::cell_of(10.0, 6.2).unwrap();
    bev.set(r, c, BevClass::Static);
    SampleData {
        sequence: "00".into(),
        frame: 3,
        history: vec![frame],
        window_frames: 1,
        targets: targets_at(&drive(40, 0.8, yaw_rate), 3).unwrap(),
        bev,
        tags: None,
        past_motion: vec![[0.0; 6]],
        registered_motion: None,
    }
}

/// Colour of the pixel a point lands on, if it lands inside.
fn colour_at(frame: &FrameData, p: &VeloPoint) -> Option<[u8; 3]> {
    let hit = frame.projection.unwrap().project(p.xyz());
    let Observation::Present(image) = &frame.image else {
        return None;
    };
    hit.inside.then(|| {
        image
            .get_pixel(hit.u.round() as u32, hit.v.round() as u32)
            .0
    })
}

fn points(s: &SampleData) -> &[VeloPoint] {
    &s.history[0].scan.present().unwrap().points
}

#[test]
fn a_flip_is_the_mirrored_world() {
    let original = sample(1f64.to_radians());
    let mut flipped = original.clone();
    flip(&mut flipped);
    // Points still land on pixels of the same colour.
    let mut checked = 0;
    for (p, q) in points(&original).iter().zip(points(&flipped)) {
        if let Some(c) = colour_at(&original.history[0], p) {
            assert_eq!(colour_at(&flipped.history[0], q), Some(c));
            checked += 1;
        }
    }
    assert!(checked > 50, "only {checked} points in view");
    // Targets are those of the mirrored drive.
    let mirrored = sample(-1f64.to_radians()).targets;
    assert_eq!(original.targets.command, Command::Left);
    assert_eq!(flipped.targets.command, Command::Right);
    for (a, b) in flipped.targets.waypoints.iter().zip(&mirrored.waypoints) {
        assert!((a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5);
    }
    for (a, b) in flipped
        .targets
        .relative_pose
        .iter()
        .zip(&mirrored.relative_pose)
    {
        assert!(
            (a - b).abs() < 1e-6,
            "{:?} vs {:?}",
            flipped.targets.relative_pose,
            mirrored.relative_pose
        );
    }
    let (r, c) = BevGrid::cell_of(10.0, -6.2).unwrap();
    assert_eq!(flipped.bev.get(r, c), BevClass::Static);
    assert_eq!(flipped.bev.count(BevClass::Static), 1);
    // Twice is the identity.
    flip(&mut flipped);
    assert_eq!(
        flipped.history[0].image.present(),
        original.history[0].image.present()
    );
    assert_eq!(flipped.targets.command, original.targets.command);
}

#[test]
fn rotation_and_scaling_move_targets_with_the_points() {
    let original = sample(0.5f64.to_radians());
    let mut rotated = original.clone();
    let angle = 4f64.to_radians();
    rotate_about_z(&mut rotated, angle);
    for (p, q) in points(&original).iter().zip(points(&rotated)) {
        assert_eq!(
            colour_at(&original.history[0], p),
            colour_at(&rotated.history[0], q)
        );
        let r = p.range_m();
        assert!((r - q.range_m()).abs() < 1e-3);
    }
    // The targets of the drive seen by a sensor turned by `angle`: every pose
    // conjugated by that rotation.
    let m = Pose::rotation(nalgebra::Vector3::z() * angle);
    let turned: Vec<Pose> = drive(40, 0.8, 0.5f64.to_radians())
        .iter()
        .map(|p| m * p * m.inverse())
        .collect();
    let expected = targets_at(&turned, 3).unwrap();
    for (a, b) in rotated.targets.waypoints.iter().zip(&expected.waypoints) {
        assert!((a[0] - b[0]).abs() < 1e-4 && (a[1] - b[1]).abs() < 1e-4);
    }
    for (a, b) in rotated
        .targets
        .relative_pose
        .iter()
        .zip(&expected.relative_pose)
    {
        assert!((a - b).abs() < 1e-6);
    }

    let mut scaled = original.clone();
    scale(&mut scaled, 1.05);
    for (p, q) in points(&original).iter().zip(points(&scaled)) {
        assert_eq!(
            colour_at(&original.history[0], p),
            colour_at(&scaled.history[0], q)
        );
    }
    assert!((scaled.targets.goal[0] - 1.05 * original.targets.goal[0]).abs() < 1e-4);
    assert!((scaled.targets.relative_pose[5] - original.targets.relative_pose[5]).abs() < 1e-7);
}

#[test]
fn augmentation_is_deterministic_by_seed() {
    let config = AugmentConfig {
        flip_prob: 1.0,
        ..AugmentConfig::default()
    };
    let run = |seed| {
        let mut s = sample(0.0);
        augment(
            &mut s,
            &config,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
        );
        s
    };
    let (a, b, c) = (run(7), run(7), run(8));
    assert_eq!(points(&a), points(&b));
    assert_eq!(a.history[0].image.present(), b.history[0].image.present());
    assert_ne!(points(&a), points(&c));
    let mut none = sample(0.0);
    let before = points(&none).to_vec();
    augment(
        &mut none,
        &AugmentConfig::none(),
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
    );
    assert_eq!(points(&none), &before[..]);
}

/// Consecutive samples share frames in a batch only where they are
/// augmented alike: generators in the same state transform samples alike
/// whatever their points, the noise apart.
#[test]
fn generators_in_the_same_state_augment_samples_of_other_points_alike() {
    let config = AugmentConfig {
        dropout_prob: 0.5,
        max_dropout: 1.0,
        ..AugmentConfig::default()
    };
    let full = sample(0.0);
    let mut fewer = full.clone();
    if let Observation::Present(scan) = &mut fewer.history[0].scan {
        scan.points.truncate(300);
    }
    for seed in 0..20 {
        let augmented = [&full, &fewer].map(|s| {
            let mut s = s.clone();
            augment(
                &mut s,
                &config,
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            );
            s
        });
        let [a, b] = &augmented;
        assert_eq!(
            a.history[0].projection, b.history[0].projection,
            "seed {seed}"
        );
        assert_eq!(a.history[0].image.present(), b.history[0].image.present());
        assert_eq!(a.targets.waypoints, b.targets.waypoints, "seed {seed}");
        let kept_a = points(a).len() as f64 / 400.0;
        let kept_b = points(b).len() as f64 / 300.0;
        assert!(
            (kept_a - kept_b).abs() < 0.15,
            "seed {seed}: {kept_a} {kept_b}"
        );
    }
}

#[test]
fn training_corruptions_cover_the_window_and_report_the_health() {
    let mut two_frames = sample(0.0);
    two_frames.history.insert(0, two_frames.history[0].clone());
    let clean = two_frames.clone();
    let always = AugmentConfig {
        corruption_prob: 1.0,
        ..AugmentConfig::default()
    };
    let mut drawn = std::collections::HashSet::new();
    for seed in 0..400 {
        let mut s = clean.clone();
        let healths = corrupt(
            &mut s,
            &always,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
        );
        assert_eq!(healths.len(), 2);
        let health = healths[1];
        let changed = |k: usize| {
            (
                s.history[k].image != clean.history[k].image,
                s.history[k].scan != clean.history[k].scan,
            )
        };
        // A weather lasts the whole window: both frames changed alike.
        assert_eq!(changed(0), changed(1), "seed {seed}");
        // A camera changed is a camera reported degraded; a scan that lost
        // or gained returns is a LiDAR reported degraded (a cutout may miss
        // every point of this small scan, a small jitter may keep every point
        // on its surface).
        let (image, _) = changed(1);
        assert!(
            !image || health[0] < 1.0,
            "seed {seed}: camera health {health:?}"
        );
        let count = |f: &fusenav_data::FrameData| f.scan.present().map(|s| s.points.len());
        let recounted = count(&s.history[1]) != count(&clean.history[1]);
        assert!(
            !recounted || health[1] < 1.0,
            "seed {seed}: LiDAR health {health:?}"
        );
        assert!(
            health[0] == 1.0 || health[1] == 1.0,
            "seed {seed}: one sensor at a time"
        );
        assert!(health.iter().all(|h| (0.0..=1.0).contains(h)));
        drawn.insert(health.map(f32::to_bits));
    }
    // Both sensors, several severities, missing sensors (health 0) among them.
    assert!(drawn.iter().any(|h| h[0] == 0) && drawn.iter().any(|h| h[1] == 0));
    assert!(drawn.len() >= 10, "{} distinct healths", drawn.len());

    // Held-out and temporal corruptions are never drawn: with every other one
    // held out, no sample is touched.
    let only_held_out = AugmentConfig {
        corruption_prob: 1.0,
        held_out_corruptions: Corruption::ALL
            .iter()
            .copied()
            .filter(|c| c.acts_on_frames())
            .collect(),
        ..AugmentConfig::default()
    };
    let mut s = clean.clone();
    let health = corrupt(
        &mut s,
        &only_held_out,
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(3),
    );
    assert_eq!(health, [[1.0, 1.0]; 2]);
    assert_eq!(s.history[1].image, clean.history[1].image);
    assert_eq!(s.history[1].scan, clean.history[1].scan);
    assert!(Corruption::ALL
        .iter()
        .any(|c| !c.acts_on_frames() && c.target() == Target::Both));

    // Configs name the held-out corruptions as the reports do.
    let config: AugmentConfig =
        toml::from_str("held_out_corruptions = [\"lidar_fog\", \"darkness\"]").unwrap();
    assert_eq!(
        config.held_out_corruptions,
        [Corruption::LidarFog, Corruption::Darkness]
    );
    assert!(toml::from_str::<AugmentConfig>("held_out_corruptions = [\"fogg\"]").is_err());
    // A run folder's copy of its config reads back (resume reads it).
    let written = toml::to_string(&config).unwrap();
    assert!(written.contains("\"lidar_fog\""), "{written}");
    let read: AugmentConfig = toml::from_str(&written).unwrap();
    assert_eq!(read.held_out_corruptions, config.held_out_corruptions);
}

#[test]
fn registered_motions_move_with_the_points_and_a_lidar_corruption_drops_them() {
    let mut original = sample(0.5f64.to_radians());
    original.past_motion = vec![[0.8, 0.05, 0.01, 0.001, -0.002, 0.012]];
    original.registered_motion = Some(vec![Some(original.past_motion[0]), None]);
    let geometric = AugmentConfig {
        flip_prob: 1.0,
        rotate_prob: 1.0,
        scale_prob: 1.0,
        ..AugmentConfig::none()
    };
    let mut moved = original.clone();
    augment(
        &mut moved,
        &geometric,
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(5),
    );
    // The ground-truth motion moves with the points: the registered one alike.
    assert_ne!(moved.past_motion, original.past_motion);
    assert_eq!(
        moved.registered_motion,
        Some(vec![Some(moved.past_motion[0]), None])
    );
    let always = AugmentConfig {
        corruption_prob: 1.0,
        ..AugmentConfig::default()
    };
    let (mut kept, mut dropped) = (0, 0);
    for seed in 0..100 {
        let mut s = original.clone();
        let health = corrupt(
            &mut s,
            &always,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
        );
        let lidar_hit = health.iter().any(|h| h[1] < 1.0);
        assert_eq!(s.registered_motion.is_none(), lidar_hit, "seed {seed}");
        if lidar_hit {
            dropped += 1;
        } else {
            assert_eq!(s.registered_motion, original.registered_motion);
            kept += 1;
        }
    }
    assert!(kept > 10 && dropped > 10, "{kept} kept, {dropped} dropped");
}

#[test]
fn noise_spares_the_scans_before_the_window_only_where_the_motion_is_registered() {
    let mut original = sample(0.0);
    let before_window = original.history[0].clone();
    original.history.insert(0, before_window);
    original.past_motion.insert(0, [0.0; 6]);
    let noise = AugmentConfig {
        jitter_prob: 1.0,
        dropout_prob: 1.0,
        ..AugmentConfig::none()
    };
    let scan = |s: &SampleData, k: usize| match &s.history[k].scan {
        Observation::Present(scan) => scan.points.clone(),
        _ => panic!("frame {k} has its scan"),
    };
    for registered in [true, false] {
        let mut s = original.clone();
        s.registered_motion = registered.then(|| vec![None, None]);
        augment(
            &mut s,
            &noise,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(9),
        );
        assert_ne!(
            scan(&s, 1),
            scan(&original, 1),
            "the window's scan is noised"
        );
        assert_eq!(
            scan(&s, 0) == scan(&original, 0),
            registered,
            "the scan before the window is read only to register the motion"
        );
    }
}

/// The LiDAR health factor of a drawn augmentation is the share of the
/// returns its dropout keeps (1 without a dropout), as the point reduction
/// corruption's health is the share it keeps.
#[test]
fn the_dropout_lowers_the_lidar_health_by_the_share_it_keeps() {
    let thinning = AugmentConfig {
        dropout_prob: 1.0,
        max_dropout: 0.5,
        ..AugmentConfig::none()
    };
    let original = sample(0.0);
    let count = |s: &SampleData| match &s.history[0].scan {
        Observation::Present(scan) => scan.points.len() as f32,
        _ => panic!("the frame has its scan"),
    };
    let mut factors = Vec::new();
    for seed in 0..20 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let augmentation = Augmentation::draw(&thinning, &mut rng);
        let mut s = original.clone();
        augmentation.apply(&mut s, &mut rng);
        let factor = augmentation.lidar_health_factor();
        let kept = count(&s) / count(&original);
        // 400 returns, each kept with that probability: within 4 sigma.
        let sigma = (factor * (1.0 - factor) / 400.0).sqrt();
        assert!(
            (kept - factor).abs() <= 4.0 * sigma + 1e-6,
            "{kept} vs {factor}"
        );
        factors.push(factor);
    }
    assert!(factors.iter().all(|f| (0.5..=1.0).contains(f)));
    assert!(factors.iter().any(|&f| f < 0.8), "{factors:?}");
    let untouched = Augmentation::draw(
        &AugmentConfig::none(),
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(0),
    );
    assert_eq!(untouched.lidar_health_factor(), 1.0);
}
