//! `fusenav convert`: a raw drive to the odometry layout (`calib.txt` with
//! P0..P3 and Tr, `times.txt`, `image_N/%06d.png`, `velodyne/%06d.bin`, and
//! `poses/NN.txt` from the oxts records when the drive has them).
//!
//! The sequence is assembled in a staging folder beside its target and
//! renamed into place only when complete, so an interrupted conversion
//! leaves nothing that looks like a finished sequence.

use std::fs;
use std::path::{Path, PathBuf};

use crate::calib::format_sci_digits;
use crate::error::{KittiError, Result};
use crate::image::image_size;
use crate::poses::write_poses;
use crate::sequence::{open_raw_drive, Sequence};
use crate::velodyne::check_size;

/// Raw camera folders and their odometry names.
const CAMERAS: [(&str, &str); 4] = [
    ("image_00", "image_0"),
    ("image_01", "image_1"),
    ("image_02", "image_2"),
    ("image_03", "image_3"),
];

#[derive(Clone, Debug, PartialEq)]
pub struct ConvertSummary {
    pub sequence_dir: PathBuf,
    pub frames: usize,
    pub images: usize,
    pub scans: usize,
    pub poses: Option<PathBuf>,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> KittiError + '_ {
    move |e| KittiError::io(path, e)
}

/// Converts the raw drive at `drive_dir` into `out_root/sequences/{id}`.
/// `progress(done, total)` is called after each frame.
pub fn convert_raw_drive(
    drive_dir: &Path,
    out_root: &Path,
    id: &str,
    overwrite: bool,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ConvertSummary> {
    let drive = open_raw_drive(drive_dir)?;
    let target = out_root.join("sequences").join(id);
    if target.exists() && !overwrite {
        return Err(KittiError::layout(
            &target,
            "already exists (pass --overwrite to replace it)",
        ));
    }
    let staging = out_root.join("sequences").join(format!(".{id}.partial"));
    if staging.exists() {
        fs::remove_dir_all(&staging).map_err(io(&staging))?;
    }
    let result = write_sequence(&drive, drive_dir, &staging, progress);
    let (images, scans) = match result {
        Ok(counts) => counts,
        Err(e) => {
            let _ = fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    if target.exists() {
        fs::remove_dir_all(&target).map_err(io(&target))?;
    }
    fs::rename(&staging, &target).map_err(io(&target))?;

    let poses = match &drive.cam0_poses {
        Some(poses) => {
            let path = out_root.join("poses").join(format!("{id}.txt"));
            write_poses(&path, poses)?;
            Some(path)
        }
        None => None,
    };
    Ok(ConvertSummary {
        sequence_dir: target,
        frames: drive.len(),
        images,
        scans,
        poses,
    })
}

fn write_sequence(
    drive: &Sequence,
    drive_dir: &Path,
    staging: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(usize, usize)> {
    fs::create_dir_all(staging).map_err(io(staging))?;
    let calib = drive
        .calibration(0)
        .ok_or_else(|| KittiError::layout(drive_dir, "raw drive without calibration"))?;
    let calib_path = staging.join("calib.txt");
    fusenav_core::atomic::write(&calib_path, calib.to_odometry_text().as_bytes())
        .map_err(io(&calib_path))?;
    let times: String = drive
        .times
        .secs
        .iter()
        .map(|&t| format_sci_digits(t, 6) + "\n")
        .collect();
    let times_path = staging.join("times.txt");
    fusenav_core::atomic::write(&times_path, times.as_bytes()).map_err(io(&times_path))?;

    let cameras: Vec<(PathBuf, PathBuf)> = CAMERAS
        .iter()
        .map(|(raw, odo)| (drive_dir.join(raw).join("data"), staging.join(odo)))
        .filter(|(raw, _)| raw.is_dir())
        .collect();
    let (mut images, mut scans) = (0, 0);
    for i in 0..drive.len() {
        // Frames are renumbered 0.. in order: a drive's gaps close up.
        let id = &drive.frames[i].id;
        for (raw, odo) in &cameras {
            let from = raw.join(format!("{id}.png"));
            if from.exists() {
                image_size(&from)?;
                let to = odo.join(format!("{i:06}.png"));
                fusenav_core::atomic::copy(&from, &to).map_err(io(&to))?;
                images += 1;
            }
        }
        let from = &drive.frames[i].scan;
        if from.exists() {
            let len = fs::metadata(from).map_err(io(from))?.len();
            check_size(from, len)?;
            let to = staging.join("velodyne").join(format!("{i:06}.bin"));
            fusenav_core::atomic::copy(from, &to).map_err(io(&to))?;
            scans += 1;
        }
        progress(i + 1, drive.len());
    }
    Ok((images, scans))
}
