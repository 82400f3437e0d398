//! Helpers shared by the integration tests: the real fixtures, and writable
//! copies of them to break.

#![allow(dead_code)]

use std::fs;
use std::path::{Path, PathBuf};

/// The real KITTI fixtures; the test fails, naming what is missing, without them.
pub fn fixtures() -> PathBuf {
    fusenav_kitti::fixtures::kitti_fixtures().unwrap_or_else(|msg| panic!("{msg}"))
}

pub fn raw_date_dir() -> PathBuf {
    fixtures().join("raw/2011_09_26")
}

pub fn raw_drive_dir() -> PathBuf {
    raw_date_dir().join("2011_09_26_drive_unknown_sync")
}

/// Copies a folder tree (the fixtures are read-only; copies are writable).
pub fn copy_tree(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for entry in fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            fs::copy(entry.path(), &target).unwrap();
            let mut perms = fs::metadata(&target).unwrap().permissions();
            #[allow(clippy::permissions_set_readonly_false)]
            perms.set_readonly(false);
            fs::set_permissions(&target, perms).unwrap();
        }
    }
}

/// A writable copy of the raw date folder with only the first `frames`
/// frames of the drive (keeps tests quick).
pub fn raw_copy(dir: &Path, frames: usize) -> PathBuf {
    let date = dir.join("2011_09_26");
    fs::create_dir_all(&date).unwrap();
    for name in [
        "calib_cam_to_cam.txt",
        "calib_velo_to_cam.txt",
        "calib_imu_to_velo.txt",
    ] {
        fs::copy(raw_date_dir().join(name), date.join(name)).unwrap();
    }
    let drive = date.join("2011_09_26_drive_unknown_sync");
    for (sub, ext) in [("image_02/data", "png"), ("velodyne_points/data", "bin")] {
        fs::create_dir_all(drive.join(sub)).unwrap();
        for i in 0..frames {
            let name = format!("{i:010}.{ext}");
            fs::copy(
                raw_drive_dir().join(sub).join(&name),
                drive.join(sub).join(&name),
            )
            .unwrap();
        }
    }
    drive
}

/// An odometry-layout copy (sequence 00) made from the raw fixture frames by
/// the converter, plus ground-truth poses from the real sequence 00.
pub fn odometry_copy(dir: &Path, frames: usize) -> PathBuf {
    let drive = raw_copy(&dir.join("raw"), frames);
    let root = dir.join("odometry");
    fusenav_kitti::convert::convert_raw_drive(&drive, &root, "00", false, &mut |_, _| {}).unwrap();
    let real = fs::read_to_string(fixtures().join("odometry/poses/00.txt")).unwrap();
    let poses: String = real
        .lines()
        .take(frames)
        .map(|l| format!("{l}\n"))
        .collect();
    fs::create_dir_all(root.join("poses")).unwrap();
    fs::write(root.join("poses/00.txt"), poses).unwrap();
    root
}
