//! Facts of the real KITTI fixtures in `../shared/kitti`, read with the
//! project's readers.

mod common;

use common::{fixtures, raw_drive_dir};
use fusenav_core::se3::{cam0_pose_from_velo_pose, log, velo_pose_from_cam0_pose};
use fusenav_core::ImageSize;
use fusenav_kitti::inspect::inspect_sequence;
use fusenav_kitti::poses::{path_length, read_poses};
use fusenav_kitti::sequence::{open_raw_drive, Layout};
use fusenav_kitti::times::TimeSource;
use fusenav_kitti::{discover, Observation};

#[test]
fn discovers_every_layout_of_the_fixtures() {
    let sequences = discover(&fixtures()).unwrap();
    let count = |layout| sequences.iter().filter(|s| s.layout == layout).count();
    assert_eq!(count(Layout::Odometry), 11);
    assert_eq!(count(Layout::Raw), 1);
    assert_eq!(count(Layout::Object), 1);
}

#[test]
fn odometry_frame_counts_and_sequence_00_length() {
    let expected = [
        4541, 1101, 4661, 801, 271, 2761, 1101, 1101, 4071, 1591, 1201,
    ];
    let sequences = discover(&fixtures().join("odometry")).unwrap();
    assert_eq!(sequences.len(), 11);
    for (seq, &frames) in sequences.iter().zip(&expected) {
        assert_eq!(seq.len(), frames, "sequence {}", seq.name);
        assert_eq!(seq.cam0_poses.as_ref().map(Vec::len), Some(frames));
        assert_eq!(seq.times.source, TimeSource::File);
        // About 10 Hz.
        let rate = (frames - 1) as f64 / seq.times.secs.last().unwrap();
        assert!(
            (rate - 10.0).abs() < 0.5,
            "sequence {} at {rate} Hz",
            seq.name
        );
    }
    let poses = read_poses(&fixtures().join("odometry/poses/00.txt")).unwrap();
    let length = path_length(&poses);
    assert!(
        (length - 3724.0).abs() < 1.0,
        "sequence 00 is {length} m long"
    );
}

#[test]
fn raw_drive_frames_sizes_and_projection_share() {
    let drive = open_raw_drive(&raw_drive_dir()).unwrap();
    assert_eq!(drive.len(), 20);
    assert_eq!(drive.times.source, TimeSource::Assumed);
    assert_eq!(drive.image_size, Some(ImageSize::new(1242, 375)));
    assert!(drive.cam0_poses.is_none(), "this copy has no oxts");

    let frame = drive.read_frame(7).unwrap();
    let Observation::Present(scan) = &frame.scan else {
        panic!("scan 7 missing")
    };
    assert!(
        (110_000..116_000).contains(&scan.points.len()),
        "{}",
        scan.points.len()
    );
    assert!(matches!(frame.image, Observation::Present(ref i) if i.dimensions() == (1242, 375)));

    let report = inspect_sequence(&drive, 20).unwrap();
    assert_eq!(report.scans.scans_read, 20);
    let in_view = report.scans.in_view_share().unwrap();
    assert!(in_view > 0.999, "in-view share {in_view}");
    // Over all azimuths many points ahead are beside the car, out of view.
    let all = report.scans.inside_share().unwrap();
    assert!(
        (0.69..0.72).contains(&all),
        "share of all points ahead {all}"
    );
}

#[test]
fn object_frames_keep_their_own_sizes_and_calibrations() {
    let sequences = discover(&fixtures().join("object")).unwrap();
    let objects = &sequences[0];
    assert_eq!(objects.len(), 2);
    assert_eq!(
        objects.check_image_sizes().unwrap(),
        vec![ImageSize::new(1224, 370), ImageSize::new(1242, 375)]
    );
    assert_ne!(objects.calibration(0), objects.calibration(1));
    let report = inspect_sequence(objects, 2).unwrap();
    assert!(report.scans.in_view_share().unwrap() > 0.99);
}

#[test]
fn cam0_and_velodyne_poses_round_trip_on_real_data() {
    let poses = read_poses(&fixtures().join("odometry/poses/00.txt")).unwrap();
    let drive = open_raw_drive(&raw_drive_dir()).unwrap();
    let tr = drive.calibration(0).unwrap().cam0_from_velo();
    for pose in poses.iter().step_by(97) {
        let velo = velo_pose_from_cam0_pose(pose, &tr);
        let back = cam0_pose_from_velo_pose(&velo, &tr);
        assert!(log(&(pose.inverse() * back)).norm() < 1e-9);
        // The car drives forward: in the Velodyne frame the motion is along x, not z.
        assert!((velo.translation.vector.norm() - pose.translation.vector.norm()).abs() < 2.0);
    }
    let last = velo_pose_from_cam0_pose(poses.last().unwrap(), &tr);
    let first_step = velo_pose_from_cam0_pose(&poses[1], &tr);
    assert!(first_step.translation.x > 0.5 && first_step.translation.z.abs() < 0.1);
    assert!(last.translation.vector.norm() > 1.0);
}
