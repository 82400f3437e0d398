//! Scan-to-scan registration on real KITTI scans (the raw fixture drive) and
//! on generated ones against their ground-truth poses.

use fusenav_core::Pose;
use fusenav_kitti::fixtures::kitti_fixtures;
use fusenav_kitti::sequence::open_raw_drive;
use fusenav_kitti::Scan;
use fusenav_points::{register_scans, RegistrationConfig, ScanOdometry};

fn motion(previous: &Scan, current: &Scan, config: &RegistrationConfig) -> Pose {
    register_scans(&previous.points, &current.points, config)
        .expect("the scans overlap")
        .motion
}

/// The fixture has no ground truth, so the check is consistency: the motion
/// over two frames, registered directly, equals the chain of the two
/// one-frame motions, and the car moves at a plausible speed.
#[test]
fn real_scans_register_consistently() {
    let root = kitti_fixtures().expect("the KITTI fixtures");
    let drive = open_raw_drive(&root.join("raw/2011_09_26/2011_09_26_drive_unknown_sync"))
        .expect("the raw drive");
    let config = RegistrationConfig::default();
    let scans: Vec<Scan> = (0..drive.len())
        .map(|k| drive.read_scan(k).unwrap().present().cloned().unwrap())
        .collect();
    let mut worst: f64 = 0.0;
    for k in (0..scans.len() - 2).step_by(3) {
        let one = motion(&scans[k], &scans[k + 1], &config);
        let two = motion(&scans[k + 1], &scans[k + 2], &config);
        let direct = motion(&scans[k], &scans[k + 2], &config);
        let speed = one.translation.vector.norm() * 10.0;
        assert!((0.5..40.0).contains(&speed), "frame {k}: {speed} m/s");
        let gap = (one * two).inverse() * direct;
        worst = worst.max(gap.translation.vector.norm());
        assert!(
            gap.rotation.angle() < 0.2f64.to_radians(),
            "frame {k}: {gap:?}"
        );
    }
    eprintln!("chained and direct differ by {worst:.4} m at worst");
    assert!(worst < 0.1, "chained and direct differ by {worst} m");
}

/// A generated drive at the scanner's full resolution, its scans and its
/// ground-truth poses `velo_0_from_velo_t`.
fn generated_drive(dir: &std::path::Path, frames: usize) -> (Vec<Scan>, Vec<Pose>) {
    let mut config = fusenav_synth::SynthConfig::default();
    config.camera.scale = 0.1;
    config.sequences = vec![fusenav_synth::SequenceConfig {
        id: "00".into(),
        source: fusenav_synth::TrajectorySource::Procedural,
        frames,
        ..fusenav_synth::SequenceConfig::default()
    }];
    fusenav_synth::generate(&config, dir, &mut |_| std::ops::ControlFlow::Continue(())).unwrap();
    let drive = fusenav_kitti::sequence::open_odometry_sequence(&dir.join("sequences/00"))
        .expect("the generated sequence");
    let scans = (0..drive.len())
        .map(|k| drive.read_scan(k).unwrap().present().cloned().unwrap())
        .collect();
    (scans, drive.velo_poses().expect("generated poses"))
}

/// Translation errors of one-frame motions against the truth: mean, worst.
fn errors_against(truth: &[Pose], found: &[(usize, Pose)]) -> (f64, f64) {
    let errors: Vec<f64> = found
        .iter()
        .map(|(k, motion)| {
            let expected = truth[k - 1].inverse() * truth[*k];
            (motion.inverse() * expected).translation.vector.norm()
        })
        .collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    (mean, errors.iter().copied().fold(0.0, f64::max))
}

/// Generated drives have ground truth: one-frame motions come within
/// centimetres of it, registered pair by pair from no motion; streamed as
/// the runtime does, the same motions to the bit.
#[test]
fn generated_scans_register_to_their_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (scans, truth) = generated_drive(dir.path(), 16);
    let config = RegistrationConfig::default();
    let pairs: Vec<(usize, Pose)> = (1..scans.len())
        .map(|k| (k, motion(&scans[k - 1], &scans[k], &config)))
        .collect();
    let mut odometry = ScanOdometry::new(config);
    let streamed: Vec<(usize, Pose)> = (0..scans.len())
        .filter_map(|k| odometry.next(k, &scans[k].points).map(|m| (k, m)))
        .collect();
    assert_eq!(streamed.len(), scans.len() - 1);
    for ((k, pair), (_, stream)) in pairs.iter().zip(&streamed) {
        assert_eq!(
            pair.to_homogeneous(),
            stream.to_homogeneous(),
            "frame {k}: the streamed prior is not the pair's"
        );
    }
    for (name, found) in [("pairs", pairs), ("streamed", streamed)] {
        let (mean, worst) = errors_against(&truth, &found);
        eprintln!("{name}: mean {mean:.4} m, worst {worst:.4} m");
        assert!(mean < 0.02 && worst < 0.05, "{name}: {mean} / {worst}");
    }
}
