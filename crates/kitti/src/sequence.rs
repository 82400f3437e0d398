//! The three KITTI layouts behind one interface: a [`Sequence`] of frames,
//! each with an image path, a scan path, a timestamp, a calibration and (where
//! published) a ground-truth pose.
//!
//! - odometry: `sequences/NN/{image_2/%06d.png, velodyne/%06d.bin, calib.txt,
//!   times.txt}` and `poses/NN.txt`;
//! - raw: `DATE/DATE_drive_XXXX_sync/{image_02/data/%010d.png,
//!   velodyne_points/data/%010d.bin, oxts/data/%010d.txt, */timestamps.txt}`
//!   with `DATE/calib_*.txt`;
//! - object: `training/{image_2, velodyne, calib, label_2}/%06d.*`,
//!   independent frames with a calibration each.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use fusenav_core::se3::{cam0_pose_from_velo_pose, velo_pose_from_cam0_pose};
use fusenav_core::{ImageSize, Pose};
use image::RgbImage;

use crate::calib::{self, Calibration, LEFT_COLOUR_CAMERA};
use crate::error::{KittiError, Result};
use crate::image::{image_size, read_image};
use crate::oxts::{imu_poses, read_oxts};
use crate::poses::read_poses;
use crate::times::{read_raw_timestamps, read_times, TimeCheck, Timestamps};
use crate::velodyne::{read_scan, Scan};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    Odometry,
    Raw,
    Object,
}

impl std::fmt::Display for Layout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Layout::Odometry => "odometry",
            Layout::Raw => "raw",
            Layout::Object => "object",
        })
    }
}

/// A sensor reading that may legitimately be absent: the fusion weights an
/// absent modality to zero rather than failing the frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Observation<T> {
    Present(T),
    /// The file exists and holds no data (a scan of zero points).
    Empty,
    /// There is no file for this frame.
    Missing,
}

impl<T> Observation<T> {
    pub fn present(&self) -> Option<&T> {
        match self {
            Observation::Present(t) => Some(t),
            _ => None,
        }
    }
}

/// Where one frame's data lives.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameFiles {
    /// The file stem shared by the frame's files (`000042`, `0000000042`).
    pub id: String,
    pub image: PathBuf,
    pub scan: PathBuf,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Calibrations {
    /// One calibration for every frame (odometry, raw).
    Shared(Arc<Calibration>),
    /// One per frame (object benchmark).
    PerFrame(Vec<Arc<Calibration>>),
    /// No calibration file (e.g. an odometry sequence with poses only).
    Missing,
}

/// A decoded frame.
#[derive(Clone, Debug)]
pub struct Frame {
    pub index: usize,
    pub stamp_secs: f64,
    pub image: Observation<RgbImage>,
    pub scan: Observation<Scan>,
}

#[derive(Clone, Debug)]
pub struct Sequence {
    pub layout: Layout,
    /// `00` for odometry, the drive folder's name for raw data, `training` for objects.
    pub name: String,
    pub root: PathBuf,
    pub frames: Vec<FrameFiles>,
    pub calibrations: Calibrations,
    pub times: Timestamps,
    /// Ground truth, cam-0 convention (`cam0_0_from_cam0_i`) as KITTI publishes
    /// it; [`Sequence::velo_poses`] gives ego poses.
    pub cam0_poses: Option<Vec<Pose>>,
    /// Image size of the sequence, from the first image present (None for
    /// object data, whose frames differ, or when no image exists).
    pub image_size: Option<ImageSize>,
}

impl Sequence {
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    pub fn calibration(&self, frame: usize) -> Option<&Calibration> {
        match &self.calibrations {
            Calibrations::Shared(c) => Some(c),
            Calibrations::PerFrame(all) => all.get(frame).map(|c| &**c),
            Calibrations::Missing => None,
        }
    }

    /// Ego (Velodyne-frame) poses relative to frame 0's Velodyne frame:
    /// `T_velo_i = Tr^-1 * P_i * Tr`. Needs poses and a shared calibration.
    pub fn velo_poses(&self) -> Option<Vec<Pose>> {
        let tr = self.calibration(0)?.cam0_from_velo();
        let poses = self.cam0_poses.as_ref()?;
        Some(
            poses
                .iter()
                .map(|p| velo_pose_from_cam0_pose(p, &tr))
                .collect(),
        )
    }

    /// Reads frame `index`'s scan: `Missing` when there is no file, `Empty`
    /// when it holds no point, an error when it is malformed.
    pub fn read_scan(&self, index: usize) -> Result<Observation<Scan>> {
        let path = &self.frames[index].scan;
        if !path.exists() {
            return Ok(Observation::Missing);
        }
        let scan = read_scan(path)?;
        Ok(if scan.is_empty() {
            Observation::Empty
        } else {
            Observation::Present(scan)
        })
    }

    /// Reads frame `index`'s image, checking that its size is the sequence's.
    pub fn read_image(&self, index: usize) -> Result<Observation<RgbImage>> {
        let path = &self.frames[index].image;
        if !path.exists() {
            return Ok(Observation::Missing);
        }
        let image = read_image(path)?;
        let found = ImageSize::new(image.width(), image.height());
        if let Some(expected) = self.image_size.filter(|&e| e != found) {
            return Err(KittiError::ImageSizeChanged {
                path: path.clone(),
                expected,
                found,
            });
        }
        Ok(Observation::Present(image))
    }

    pub fn read_frame(&self, index: usize) -> Result<Frame> {
        Ok(Frame {
            index,
            stamp_secs: self.times.secs[index],
            image: self.read_image(index)?,
            scan: self.read_scan(index)?,
        })
    }

    /// Checks that every image of the sequence has the same size, reading
    /// only the PNG headers.
    pub fn check_image_sizes(&self) -> Result<Vec<ImageSize>> {
        let mut sizes = Vec::new();
        for frame in self.frames.iter().filter(|f| f.image.exists()) {
            let size = image_size(&frame.image)?;
            if self.layout != Layout::Object {
                if let Some(&expected) = sizes.first().filter(|&&e| e != size) {
                    return Err(KittiError::ImageSizeChanged {
                        path: frame.image.clone(),
                        expected,
                        found: size,
                    });
                }
            }
            if !sizes.contains(&size) {
                sizes.push(size);
            }
        }
        Ok(sizes)
    }
}

/// How many folder levels below the given path [`discover`] looks.
const DISCOVER_DEPTH: usize = 3;

/// Every sequence found at `path`: a KITTI root, a layout's root, one
/// sequence or drive, or a folder holding several of those (up to
/// [`DISCOVER_DEPTH`] levels down).
pub fn discover(path: &Path) -> Result<Vec<Sequence>> {
    discover_with(path, TimeCheck::Strict)
}

/// [`discover`], checking timestamps as `check` says.
pub fn discover_with(path: &Path, check: TimeCheck) -> Result<Vec<Sequence>> {
    if !path.is_dir() {
        return Err(KittiError::layout(path, "no such folder"));
    }
    let mut sequences = Vec::new();
    discover_into(path, DISCOVER_DEPTH, check, &mut sequences)?;
    if sequences.is_empty() {
        Err(KittiError::layout(
            path,
            "no KITTI odometry, raw or object data found here or in its subfolders",
        ))
    } else {
        Ok(sequences)
    }
}

fn discover_into(
    path: &Path,
    depth: usize,
    check: TimeCheck,
    out: &mut Vec<Sequence>,
) -> Result<()> {
    if let Some(found) = discover_here(path, check)? {
        out.extend(found);
    } else if depth > 0 {
        for child in sorted_dirs(path)? {
            discover_into(&child, depth - 1, check, out)?;
        }
    }
    Ok(())
}

fn discover_here(path: &Path, check: TimeCheck) -> Result<Option<Vec<Sequence>>> {
    if path.join("sequences").is_dir() {
        let mut out = Vec::new();
        for dir in sorted_dirs(&path.join("sequences"))? {
            out.push(open_odometry_sequence_with(&dir, check)?);
        }
        return Ok(Some(out));
    }
    if is_odometry_sequence(path) {
        return Ok(Some(vec![open_odometry_sequence_with(path, check)?]));
    }
    if path.join("calib_cam_to_cam.txt").is_file() {
        let mut out = Vec::new();
        for dir in sorted_dirs(path)?.into_iter().filter(|d| is_raw_drive(d)) {
            out.push(open_raw_drive_with(&dir, check)?);
        }
        return Ok(Some(out));
    }
    if is_raw_drive(path) {
        return Ok(Some(vec![open_raw_drive_with(path, check)?]));
    }
    if is_object_split(path) {
        return Ok(Some(vec![open_object_split(path)?]));
    }
    let splits: Vec<PathBuf> = ["training", "testing"]
        .iter()
        .map(|s| path.join(s))
        .filter(|p| is_object_split(p))
        .collect();
    if !splits.is_empty() {
        return splits
            .iter()
            .map(|p| open_object_split(p))
            .collect::<Result<_>>()
            .map(Some);
    }
    Ok(None)
}

fn sorted_dirs(path: &Path) -> Result<Vec<PathBuf>> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| KittiError::io(path, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    Ok(dirs)
}

/// The numbered files `dir/NNNN.ext`, as (index, stem), sorted by index.
fn numbered_files(dir: &Path, ext: &str) -> Result<Vec<(usize, String)>> {
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| KittiError::io(dir, e))? {
        let path = entry.map_err(|e| KittiError::io(dir, e))?.path();
        if path.extension().and_then(|e| e.to_str()) != Some(ext) {
            continue;
        }
        let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        if let Ok(index) = stem.parse::<usize>() {
            out.push((index, stem.to_string()));
        }
    }
    out.sort();
    Ok(out)
}

/// Frame count of a numbered sequence: the highest index found plus one.
fn frame_count(lists: &[&[(usize, String)]]) -> usize {
    lists
        .iter()
        .filter_map(|l| l.last().map(|(i, _)| i + 1))
        .max()
        .unwrap_or(0)
}

fn first_image_size(frames: &[FrameFiles]) -> Result<Option<ImageSize>> {
    frames
        .iter()
        .find(|f| f.image.exists())
        .map(|f| image_size(&f.image))
        .transpose()
}

fn is_odometry_sequence(path: &Path) -> bool {
    ["times.txt", "calib.txt"]
        .iter()
        .any(|f| path.join(f).is_file())
        || ["velodyne", "image_2"]
            .iter()
            .any(|d| path.join(d).is_dir())
}

/// Opens `sequences/NN`; its poses are looked for at `../../poses/NN.txt`.
pub fn open_odometry_sequence(dir: &Path) -> Result<Sequence> {
    open_odometry_sequence_with(dir, TimeCheck::Strict)
}

pub fn open_odometry_sequence_with(dir: &Path, check: TimeCheck) -> Result<Sequence> {
    let name = dir
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or_default()
        .to_string();
    let scans = numbered_files(&dir.join("velodyne"), "bin")?;
    let images = numbered_files(&dir.join("image_2"), "png")?;
    let times_path = dir.join("times.txt");
    let times = if times_path.is_file() {
        let times = read_times(&times_path, check)?;
        let files = frame_count(&[&scans, &images]);
        if files > times.secs.len() {
            return Err(KittiError::TimeCount {
                path: times_path,
                found: times.secs.len(),
                expected: files,
            });
        }
        times
    } else {
        Timestamps::assumed(frame_count(&[&scans, &images]))
    };
    let n = times.secs.len();
    let frames: Vec<FrameFiles> = (0..n)
        .map(|i| FrameFiles {
            id: format!("{i:06}"),
            image: dir.join("image_2").join(format!("{i:06}.png")),
            scan: dir.join("velodyne").join(format!("{i:06}.bin")),
        })
        .collect();
    let calib_path = dir.join("calib.txt");
    let calibrations = if calib_path.is_file() {
        Calibrations::Shared(Arc::new(calib::read_odometry_calib(&calib_path)?))
    } else {
        Calibrations::Missing
    };
    let poses_path = dir
        .parent()
        .and_then(Path::parent)
        .map(|root| root.join("poses").join(format!("{name}.txt")));
    let cam0_poses = match poses_path.filter(|p| p.is_file()) {
        Some(path) => {
            let poses = read_poses(&path)?;
            if poses.len() != n {
                return Err(KittiError::PoseCount {
                    path,
                    found: poses.len(),
                    expected: n,
                });
            }
            Some(poses)
        }
        None => None,
    };
    Ok(Sequence {
        layout: Layout::Odometry,
        name,
        root: dir.to_path_buf(),
        image_size: first_image_size(&frames)?,
        frames,
        calibrations,
        times,
        cam0_poses,
    })
}

fn is_raw_drive(path: &Path) -> bool {
    ["velodyne_points", "image_02"]
        .iter()
        .any(|d| path.join(d).is_dir())
}

/// Opens a raw drive folder; its calibration is in the parent (date) folder.
pub fn open_raw_drive(dir: &Path) -> Result<Sequence> {
    open_raw_drive_with(dir, TimeCheck::Strict)
}

pub fn open_raw_drive_with(dir: &Path, check: TimeCheck) -> Result<Sequence> {
    let name = dir
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or_default()
        .to_string();
    let date_dir = dir.parent().ok_or_else(|| {
        KittiError::layout(dir, "a raw drive folder needs its date folder above it")
    })?;
    let calib = calib::read_raw_calib(date_dir)?;
    let scans = numbered_files(&dir.join("velodyne_points/data"), "bin")?;
    let images = numbered_files(&dir.join("image_02/data"), "png")?;
    let n = frame_count(&[&scans, &images]);

    let stamp_files = ["velodyne_points/timestamps.txt", "image_02/timestamps.txt"];
    let times = match stamp_files
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.is_file())
    {
        Some(path) => {
            let times = read_raw_timestamps(&path, check)?;
            if times.secs.len() < n {
                return Err(KittiError::TimeCount {
                    path,
                    found: times.secs.len(),
                    expected: n,
                });
            }
            times
        }
        None => Timestamps::assumed(n),
    };
    let n = times.secs.len();
    let frames: Vec<FrameFiles> = (0..n)
        .map(|i| FrameFiles {
            id: format!("{i:010}"),
            image: dir.join("image_02/data").join(format!("{i:010}.png")),
            scan: dir
                .join("velodyne_points/data")
                .join(format!("{i:010}.bin")),
        })
        .collect();

    let oxts_dir = dir.join("oxts/data");
    let cam0_poses = if oxts_dir.is_dir() {
        let records = (0..n)
            .map(|i| read_oxts(&oxts_dir.join(format!("{i:010}.txt"))))
            .collect::<Result<Vec<_>>>()?;
        let velo_from_imu = calib::read_raw_velo_from_imu(date_dir)?;
        let tr = calib.cam0_from_velo();
        // imu_poses are relative to the first record, so the Velodyne poses
        // `velo_from_imu * imu0_from_imu_i * imu_from_velo` are relative to frame 0.
        Some(
            imu_poses(&records)
                .iter()
                .map(|p| {
                    let velo = velo_from_imu * p * velo_from_imu.inverse();
                    cam0_pose_from_velo_pose(&velo, &tr)
                })
                .collect(),
        )
    } else {
        None
    };
    Ok(Sequence {
        layout: Layout::Raw,
        name,
        root: dir.to_path_buf(),
        image_size: first_image_size(&frames)?,
        frames,
        calibrations: Calibrations::Shared(Arc::new(calib)),
        times,
        cam0_poses,
    })
}

fn is_object_split(path: &Path) -> bool {
    path.join("calib").is_dir()
        && ["velodyne", "image_2"]
            .iter()
            .any(|d| path.join(d).is_dir())
}

/// Opens an object benchmark split (`training/` or `testing/`): the frames
/// are the calibration files found, each an independent snapshot.
pub fn open_object_split(dir: &Path) -> Result<Sequence> {
    let ids = numbered_files(&dir.join("calib"), "txt")?;
    let mut frames = Vec::with_capacity(ids.len());
    let mut calibs = Vec::with_capacity(ids.len());
    for (_, id) in &ids {
        calibs.push(Arc::new(calib::read_object_calib(
            &dir.join("calib").join(format!("{id}.txt")),
        )?));
        frames.push(FrameFiles {
            id: id.clone(),
            image: dir.join("image_2").join(format!("{id}.png")),
            scan: dir.join("velodyne").join(format!("{id}.bin")),
        });
    }
    Ok(Sequence {
        layout: Layout::Object,
        name: dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string(),
        root: dir.to_path_buf(),
        times: Timestamps::assumed(frames.len()),
        frames,
        calibrations: Calibrations::PerFrame(calibs),
        cam0_poses: None,
        image_size: None,
    })
}

/// The projection of Velodyne points into the left colour image of frame
/// `index`, at the image's stored size.
pub fn colour_projection(
    sequence: &Sequence,
    index: usize,
) -> Result<Option<fusenav_core::Projection>> {
    let Some(calib) = sequence.calibration(index) else {
        return Ok(None);
    };
    let size = match sequence.image_size {
        Some(size) => size,
        None => {
            let path = &sequence.frames[index].image;
            if !path.exists() {
                return Ok(None);
            }
            image_size(path)?
        }
    };
    Ok(Some(calib.projection(LEFT_COLOUR_CAMERA, size)))
}
