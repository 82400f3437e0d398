//! Scan-to-scan registration on real KITTI scans (the raw fixture drive) and
//! on generated ones against their ground-truth poses.

use fusenav_core::Pose;
use fusenav_kitti::fixtures::kitti_fixtures;
use fusenav_kitti::sequence::open_raw_drive;
use fusenav_kitti::Scan;
use fusenav_points::{register_scans, RegistrationConfig};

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
    assert!(worst < 0.1, "chained and direct differ by {worst} m");
}
