//! Broken copies of every fixture file type: each gives an error naming the
//! file and the problem, an empty scan and a missing image are valid frames.

mod common;

use std::fs;
use std::path::Path;

use fusenav_kitti::sequence::{open_object_split, open_odometry_sequence, open_raw_drive};
use fusenav_kitti::{KittiError, Observation};

fn error_text(result: Result<impl std::fmt::Debug, KittiError>) -> String {
    result.expect_err("broken input was accepted").to_string()
}

fn truncate(path: &Path, keep: usize) {
    let bytes = fs::read(path).unwrap();
    fs::write(path, &bytes[..keep.min(bytes.len())]).unwrap();
}

fn edit(path: &Path, f: impl FnOnce(String) -> String) {
    let text = fs::read_to_string(path).unwrap();
    fs::write(path, f(text)).unwrap();
}

#[test]
fn scans_truncated_empty_missing_and_with_nan() {
    let dir = tempfile::tempdir().unwrap();
    let drive_dir = common::raw_copy(dir.path(), 4);
    let scans = drive_dir.join("velodyne_points/data");
    truncate(&scans.join("0000000000.bin"), 16 * 1000 + 7);
    fs::write(scans.join("0000000001.bin"), b"").unwrap();
    fs::remove_file(scans.join("0000000002.bin")).unwrap();
    let mut bytes = fs::read(scans.join("0000000003.bin")).unwrap();
    bytes[16..20].copy_from_slice(&f32::NAN.to_le_bytes());
    bytes[36..40].copy_from_slice(&f32::INFINITY.to_le_bytes());
    let points = bytes.len() / 16;
    fs::write(scans.join("0000000003.bin"), bytes).unwrap();

    let drive = open_raw_drive(&drive_dir).unwrap();
    let err = error_text(drive.read_scan(0));
    assert!(
        err.contains("0000000000.bin: scan of 16007 bytes is not a whole number of 16-byte points"),
        "{err}"
    );
    assert_eq!(drive.read_scan(1).unwrap(), Observation::Empty);
    assert_eq!(drive.read_scan(2).unwrap(), Observation::Missing);
    let Observation::Present(scan) = drive.read_scan(3).unwrap() else {
        panic!()
    };
    assert_eq!(scan.dropped_non_finite, 2);
    assert_eq!(scan.points.len(), points - 2);
}

#[test]
fn images_truncated_garbage_missing_and_resized() {
    let dir = tempfile::tempdir().unwrap();
    let drive_dir = common::raw_copy(dir.path(), 4);
    let images = drive_dir.join("image_02/data");
    truncate(&images.join("0000000000.png"), 5000);
    fs::write(
        images.join("0000000001.png"),
        b"this is not an image at all",
    )
    .unwrap();
    fs::remove_file(images.join("0000000002.png")).unwrap();
    // The object fixture's frame 0 is 1224x370, the drive's are 1242x375.
    fs::copy(
        common::fixtures().join("object/training/image_2/000000.png"),
        images.join("0000000003.png"),
    )
    .unwrap();

    let drive = open_raw_drive(&drive_dir).unwrap();
    let err = error_text(drive.read_image(0));
    assert!(
        err.contains("0000000000.png: not a readable PNG image"),
        "{err}"
    );
    let err = error_text(drive.read_image(1));
    assert!(err.ends_with("0000000001.png: not a readable PNG image: the file does not start with the PNG signature"), "{err}");
    assert_eq!(drive.read_image(2).unwrap(), Observation::Missing);
    let err = error_text(drive.read_image(3));
    assert!(
        err.ends_with(
            "0000000003.png: image is 1224x370, but earlier images of this sequence are 1242x375"
        ),
        "{err}"
    );
    let err = error_text(drive.check_image_sizes());
    assert!(
        err.contains("0000000001.png"),
        "header check reports the first broken file: {err}"
    );
}

#[test]
fn raw_calibration_with_missing_keys_and_bad_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let drive_dir = common::raw_copy(dir.path(), 2);
    let cam = drive_dir.parent().unwrap().join("calib_cam_to_cam.txt");
    edit(&cam, |t| {
        t.lines()
            .filter(|l| !l.starts_with("R_rect_00") && !l.starts_with("P_rect_03"))
            .map(|l| format!("{l}\n"))
            .collect()
    });
    let err = error_text(open_raw_drive(&drive_dir));
    assert!(
        err.ends_with("calib_cam_to_cam.txt: missing calibration keys: P_rect_03, R_rect_00"),
        "{err}"
    );

    let dir = tempfile::tempdir().unwrap();
    let drive_dir = common::raw_copy(dir.path(), 2);
    let velo = drive_dir.parent().unwrap().join("calib_velo_to_cam.txt");
    edit(&velo, |t| t.replace("T: -4.069766e-03", "T: -4.06x766e-03"));
    let err = error_text(open_raw_drive(&drive_dir));
    assert!(
        err.ends_with("calib_velo_to_cam.txt:3: `-4.06x766e-03` is not a number"),
        "{err}"
    );
}

#[test]
fn object_calibration_with_a_wrong_count_and_garbage() {
    let dir = tempfile::tempdir().unwrap();
    common::copy_tree(&common::fixtures().join("object/training"), dir.path());
    let calib = dir.path().join("calib/000001.txt");
    edit(&calib, |t| {
        t.replace("R0_rect: 9.999239000000e-01 ", "R0_rect: ")
    });
    let err = error_text(open_object_split(dir.path()));
    assert!(
        err.ends_with("000001.txt: calibration key R0_rect has 8 numbers, expected 9"),
        "{err}"
    );
    fs::write(&calib, [0xff, 0xfe, 0x00, 0x41]).unwrap();
    let err = error_text(open_object_split(dir.path()));
    assert!(err.ends_with("000001.txt:1: not UTF-8 text"), "{err}");
}

#[test]
fn odometry_calib_poses_and_times_broken() {
    let dir = tempfile::tempdir().unwrap();
    let root = common::odometry_copy(dir.path(), 5);
    let seq = root.join("sequences/00");
    assert_eq!(
        open_odometry_sequence(&seq)
            .unwrap()
            .cam0_poses
            .unwrap()
            .len(),
        5
    );

    edit(&seq.join("calib.txt"), |t| {
        t.lines()
            .filter(|l| !l.starts_with("Tr"))
            .map(|l| format!("{l}\n"))
            .collect()
    });
    let err = error_text(open_odometry_sequence(&seq));
    assert!(
        err.ends_with("calib.txt: missing calibration keys: Tr"),
        "{err}"
    );
    fs::remove_file(seq.join("calib.txt")).unwrap();
    assert!(
        open_odometry_sequence(&seq)
            .unwrap()
            .calibration(0)
            .is_none(),
        "a sequence may come without calibration"
    );

    let poses = root.join("poses/00.txt");
    let good = fs::read_to_string(&poses).unwrap();
    fs::write(
        &poses,
        good.lines()
            .take(4)
            .map(|l| format!("{l}\n"))
            .collect::<String>(),
    )
    .unwrap();
    let err = error_text(open_odometry_sequence(&seq));
    assert!(err.ends_with("poses/00.txt: 4 poses for 5 frames"), "{err}");
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[2].push_str(" 1.0");
    fs::write(&poses, lines.join("\n")).unwrap();
    let err = error_text(open_odometry_sequence(&seq));
    assert!(
        err.ends_with("poses/00.txt:3: pose has 13 numbers, expected 12 (a row-major 3x4 matrix)"),
        "{err}"
    );
    fs::write(&poses, &good).unwrap();

    let times = seq.join("times.txt");
    edit(&times, |t| {
        let mut l: Vec<&str> = t.lines().collect();
        l.swap(2, 3);
        l.join("\n")
    });
    let err = error_text(open_odometry_sequence(&seq));
    assert!(
        err.ends_with("times.txt:4: timestamp 0.2 s does not increase (previous 0.3 s)"),
        "{err}"
    );
    fs::write(&times, "0.0\n0.1\n").unwrap();
    let err = error_text(open_odometry_sequence(&seq));
    assert!(
        err.contains("times.txt: 2 timestamps, but 6 files are numbered past them: ")
            && err.contains("velodyne/000002.bin, ")
            && err.ends_with(" and 3 more"),
        "{err}"
    );
}
