//! The raw -> odometry converter on the real raw fixture.

mod common;

use std::fs;

use fusenav_kitti::calib::read_raw_calib;
use fusenav_kitti::calib::LEFT_COLOUR_CAMERA;
use fusenav_kitti::sequence::{open_odometry_sequence, open_raw_drive};
use fusenav_kitti::times::TimeSource;

#[test]
fn converted_drive_reads_back_equal() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("odometry");
    let mut calls = 0;
    let summary = fusenav_kitti::convert::convert_raw_drive(
        &common::raw_drive_dir(),
        &out,
        "03",
        false,
        &mut |done, total| {
            calls += 1;
            assert!(done <= total);
        },
    )
    .unwrap();
    assert_eq!(
        (summary.frames, summary.images, summary.scans),
        (20, 20, 20)
    );
    assert_eq!(calls, 20);
    assert!(summary.poses.is_none(), "the fixture has no oxts");

    let raw = open_raw_drive(&common::raw_drive_dir()).unwrap();
    let odo = open_odometry_sequence(&out.join("sequences/03")).unwrap();
    assert_eq!(odo.len(), raw.len());
    assert_eq!(odo.image_size, raw.image_size);
    assert_eq!(odo.times.source, TimeSource::File);
    for (a, b) in odo.times.secs.iter().zip(&raw.times.secs) {
        assert!((a - b).abs() < 1e-6);
    }
    let raw_calib = read_raw_calib(&common::raw_date_dir()).unwrap();
    let odo_calib = odo.calibration(0).unwrap();
    let size = raw.image_size.unwrap();
    let (p, q) = (
        raw_calib
            .projection(LEFT_COLOUR_CAMERA, size)
            .pixel_from_velo,
        odo_calib
            .projection(LEFT_COLOUR_CAMERA, size)
            .pixel_from_velo,
    );
    assert!((p - q).norm() / p.norm() < 1e-12, "{p} vs {q}");
    for i in [0, 9, 19] {
        assert_eq!(
            fs::read(&odo.frames[i].scan).unwrap(),
            fs::read(&raw.frames[i].scan).unwrap()
        );
        assert_eq!(odo.read_image(i).unwrap(), raw.read_image(i).unwrap());
    }
    // No staging folder is left behind.
    let names: Vec<_> = fs::read_dir(out.join("sequences"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["03"]);
}

#[test]
fn refuses_to_overwrite_and_leaves_nothing_half_written() {
    let dir = tempfile::tempdir().unwrap();
    let drive = common::raw_copy(&dir.path().join("raw"), 4);
    let out = dir.path().join("odometry");
    fusenav_kitti::convert::convert_raw_drive(&drive, &out, "00", false, &mut |_, _| {}).unwrap();
    let err = fusenav_kitti::convert::convert_raw_drive(&drive, &out, "00", false, &mut |_, _| {})
        .unwrap_err();
    assert!(
        err.to_string()
            .ends_with("already exists (pass --overwrite to replace it)"),
        "{err}"
    );

    // A broken scan in the middle: the conversion fails naming it, and the
    // existing sequence 00 and no new sequence 01 are left.
    let bad = drive.join("velodyne_points/data/0000000002.bin");
    let bytes = fs::read(&bad).unwrap();
    fs::write(&bad, &bytes[..bytes.len() - 5]).unwrap();
    let err = fusenav_kitti::convert::convert_raw_drive(&drive, &out, "01", false, &mut |_, _| {})
        .unwrap_err();
    assert!(err.to_string().contains("0000000002.bin"), "{err}");
    let names: Vec<_> = fs::read_dir(out.join("sequences"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["00"]);
}

#[test]
fn oxts_records_become_poses() {
    // The fixture has no oxts: write a straight eastward drive at 10 m/s.
    let dir = tempfile::tempdir().unwrap();
    let drive = common::raw_copy(&dir.path().join("raw"), 3);
    fs::create_dir_all(drive.join("oxts/data")).unwrap();
    let metres_per_degree_lon = 49.0f64.to_radians().cos() * 6_378_137.0 * 1f64.to_radians();
    for i in 0..3 {
        let mut values = vec![0.0f64; 30];
        values[0] = 49.0;
        values[1] = 8.4 + i as f64 * 1.0 / metres_per_degree_lon;
        values[2] = 110.0;
        let line: Vec<String> = values.iter().map(|v| format!("{v:.12}")).collect();
        fs::write(drive.join(format!("oxts/data/{i:010}.txt")), line.join(" ")).unwrap();
    }
    let raw = open_raw_drive(&drive).unwrap();
    let velo = raw.velo_poses().unwrap();
    // IMU x is forward, and the IMU is mounted level with the Velodyne:
    // 1 m a frame along Velodyne x.
    assert!(
        (velo[2].translation.x - 2.0).abs() < 0.02,
        "{:?}",
        velo[2].translation
    );
    assert!(velo[2].translation.y.abs() < 0.05 && velo[2].translation.z.abs() < 0.05);

    let out = dir.path().join("odometry");
    let summary =
        fusenav_kitti::convert::convert_raw_drive(&drive, &out, "00", false, &mut |_, _| {})
            .unwrap();
    assert!(summary.poses.is_some());
    let odo = open_odometry_sequence(&out.join("sequences/00")).unwrap();
    let back = odo.velo_poses().unwrap();
    assert!((back[2].translation.vector - velo[2].translation.vector).norm() < 1e-6);
}
