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

/// The most frames a sequence may have. KITTI's longest sequences and
/// drives have under 5000; a timestamp file giving more is refused rather
/// than sized into memory (each frame holds its file paths).
pub const MAX_FRAMES: usize = 1_000_000;

/// How a sequence's files are numbered, as `inspect` reports it: the frames
/// are the numbers the timestamps give (0..N), or without timestamps the
/// numbers that have a file; nothing else about the numbers is sized into
/// memory.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Numbering {
    /// The lowest and highest frame number that has a scan or an image.
    pub span: Option<(u64, u64)>,
    /// Runs of frame numbers (first, last, inclusive) of the sequence with
    /// neither a scan nor an image: missing frames where timestamps give
    /// the frames, numbers skipped between two frames where they do not.
    pub gaps: Vec<(u64, u64)>,
    /// Files numbered past the last timestamp: not frames of the sequence
    /// (a lenient reading lists them; a strict one fails naming them).
    pub past_times: Vec<PathBuf>,
    /// Files in a frame folder, with its extension, whose name is not a
    /// frame number of the layout (`5.bin` where `0000000005.bin` is meant,
    /// `notes.bin`, a number past 2^64): not frames of the sequence.
    pub odd_names: Vec<PathBuf>,
}

impl Numbering {
    /// Whether anything is worth reporting: a gap, a stray or odd file.
    pub fn is_clean(&self) -> bool {
        self.gaps.is_empty() && self.past_times.is_empty() && self.odd_names.is_empty()
    }
}

/// At most this many items of a list are spelled out in a report line.
const LISTED: usize = 3;

fn listed<T>(items: &[T], show: impl Fn(&T) -> String) -> String {
    let mut text = items
        .iter()
        .take(LISTED)
        .map(show)
        .collect::<Vec<_>>()
        .join(", ");
    if items.len() > LISTED {
        text.push_str(&format!(" and {} more", items.len() - LISTED));
    }
    text
}

impl std::fmt::Display for Numbering {
    /// One line per finding, each starting with two spaces; nothing when clean.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if !self.gaps.is_empty() {
            let frames: u128 = self.gaps.iter().map(|&(a, b)| u128::from(b - a) + 1).sum();
            writeln!(
                f,
                "  numbering gaps: {} run(s) of {frames} frame number(s) with no scan and no image: {}",
                self.gaps.len(),
                listed(&self.gaps, |(a, b)| if a == b {
                    a.to_string()
                } else {
                    format!("{a}..={b}")
                })
            )?;
        }
        if !self.past_times.is_empty() {
            writeln!(
                f,
                "  not frames: {} file(s) numbered past the last timestamp: {}",
                self.past_times.len(),
                listed(&self.past_times, |p| p.display().to_string())
            )?;
        }
        if !self.odd_names.is_empty() {
            writeln!(
                f,
                "  not frames: {} file(s) whose name is no frame number: {}",
                self.odd_names.len(),
                listed(&self.odd_names, |p| p.display().to_string())
            )?;
        }
        Ok(())
    }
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
    /// Gaps in the frame numbers and files that are not frames.
    pub numbering: Numbering,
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

/// The frame number a file stem spells in a layout whose stems are `width`
/// digits (`%06d`, `%010d`): only the canonical spelling counts, so that a
/// frame's path can be rebuilt from its number.
fn frame_number(stem: &str, width: usize) -> Option<u64> {
    if !stem.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let number: u64 = stem.parse().ok()?;
    (format!("{number:0width$}") == stem).then_some(number)
}

/// The frame files found in frame folders: their numbers (sorted, each
/// once) and the files there whose names are no frame number.
#[derive(Default)]
struct FoundFiles {
    numbers: Vec<u64>,
    odd_names: Vec<PathBuf>,
}

impl FoundFiles {
    /// Reads the `(folder, extension)` pairs; a missing folder has no files.
    fn read(folders: &[(PathBuf, &str)], width: usize) -> Result<Self> {
        let mut found = Self::default();
        for (dir, ext) in folders {
            if !dir.is_dir() {
                continue;
            }
            for entry in std::fs::read_dir(dir).map_err(|e| KittiError::io(dir, e))? {
                let path = entry.map_err(|e| KittiError::io(dir, e))?.path();
                if path.extension().and_then(|e| e.to_str()) != Some(ext) {
                    continue;
                }
                match path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .and_then(|s| frame_number(s, width))
                {
                    Some(number) => found.numbers.push(number),
                    None => found.odd_names.push(path),
                }
            }
        }
        found.numbers.sort_unstable();
        found.numbers.dedup();
        found.odd_names.sort();
        Ok(found)
    }
}

/// The frames of a sequence and how its files are numbered: with `stamps`
/// (the timestamp file and its count N) the frames are 0..N and files
/// numbered past them are not frames (an error naming them with
/// [`TimeCheck::Strict`]); without, the frames are the numbers with a file.
/// `files_of(number)` gives the frame files of a number, to name strays.
fn frame_numbers(
    found: FoundFiles,
    stamps: Option<(&Path, usize)>,
    check: TimeCheck,
    files_of: impl Fn(u64) -> [PathBuf; 2],
) -> Result<(Vec<u64>, Numbering)> {
    let span = found.numbers.first().zip(found.numbers.last());
    let mut numbering = Numbering {
        span: span.map(|(&a, &b)| (a, b)),
        odd_names: found.odd_names,
        ..Numbering::default()
    };
    let frames = match stamps {
        Some((path, count)) => {
            if count > MAX_FRAMES {
                return Err(KittiError::layout(
                    path,
                    format!(
                        "{count} timestamps: more than the {MAX_FRAMES} frames a sequence may have"
                    ),
                ));
            }
            let past: Vec<u64> = found
                .numbers
                .iter()
                .copied()
                .filter(|&n| n >= count as u64)
                .collect();
            numbering.past_times = past
                .iter()
                .flat_map(|&n| files_of(n))
                .filter(|p| p.exists())
                .collect();
            if !past.is_empty() && check == TimeCheck::Strict {
                return Err(KittiError::FilesPastTimes {
                    path: path.to_path_buf(),
                    found: count,
                    count: numbering.past_times.len(),
                    files: numbering.past_times.iter().take(LISTED).cloned().collect(),
                });
            }
            (0..count as u64).collect::<Vec<_>>()
        }
        None => found.numbers.clone(),
    };
    // Runs of numbers with no file among the frames' numbers.
    let in_frames = |n: u64| stamps.is_none_or(|(_, count)| n < count as u64);
    let mut next = match stamps {
        Some(_) => 0,
        None => span.map_or(0, |(&first, _)| first),
    };
    for &n in found.numbers.iter().filter(|&&n| in_frames(n)) {
        if n > next {
            numbering.gaps.push((next, n - 1));
        }
        next = n.saturating_add(1);
    }
    if let Some((_, count)) = stamps.filter(|&(_, count)| next < count as u64) {
        numbering.gaps.push((next, count as u64 - 1));
    }
    Ok((frames, numbering))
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
    let found = FoundFiles::read(
        &[(dir.join("velodyne"), "bin"), (dir.join("image_2"), "png")],
        6,
    )?;
    let frame_files = |number: u64| {
        let id = format!("{number:06}");
        FrameFiles {
            image: dir.join("image_2").join(format!("{id}.png")),
            scan: dir.join("velodyne").join(format!("{id}.bin")),
            id,
        }
    };
    let times_path = dir.join("times.txt");
    let times = times_path
        .is_file()
        .then(|| read_times(&times_path, check))
        .transpose()?;
    let (numbers, numbering) = frame_numbers(
        found,
        times.as_ref().map(|t| (times_path.as_path(), t.secs.len())),
        check,
        |n| {
            let f = frame_files(n);
            [f.scan, f.image]
        },
    )?;
    let times = times.unwrap_or_else(|| Timestamps::assumed(numbers.len()));
    let frames: Vec<FrameFiles> = numbers.iter().map(|&i| frame_files(i)).collect();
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
        Some(path) => Some(poses_of_frames(&path, read_poses(&path)?, &numbers)?),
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
        numbering,
    })
}

/// The poses of the frames numbered `numbers` from a poses file with a
/// pose a frame number: as many poses as frames when the frames are 0..N,
/// else (frames with gaps, no timestamps) one for every number up to the last.
fn poses_of_frames(path: &Path, poses: Vec<Pose>, numbers: &[u64]) -> Result<Vec<Pose>> {
    let contiguous = numbers
        .last()
        .is_none_or(|&l| l.checked_add(1) == Some(numbers.len() as u64));
    if contiguous {
        if poses.len() != numbers.len() {
            return Err(KittiError::PoseCount {
                path: path.to_path_buf(),
                found: poses.len(),
                expected: numbers.len(),
            });
        }
        return Ok(poses);
    }
    let last = numbers.last().copied().unwrap_or(0);
    if poses.len() as u64 != last.saturating_add(1) {
        return Err(KittiError::layout(
            path,
            format!(
                "{} poses, but the frames (with gaps) are numbered up to {last}: a pose a frame number is needed",
                poses.len()
            ),
        ));
    }
    Ok(numbers.iter().map(|&i| poses[i as usize]).collect())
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
    let found = FoundFiles::read(
        &[
            (dir.join("velodyne_points/data"), "bin"),
            (dir.join("image_02/data"), "png"),
        ],
        10,
    )?;
    let frame_files = |number: u64| {
        let id = format!("{number:010}");
        FrameFiles {
            image: dir.join("image_02/data").join(format!("{id}.png")),
            scan: dir.join("velodyne_points/data").join(format!("{id}.bin")),
            id,
        }
    };

    let stamp_files = ["velodyne_points/timestamps.txt", "image_02/timestamps.txt"];
    let stamps_path = stamp_files
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.is_file());
    let times = stamps_path
        .as_ref()
        .map(|path| read_raw_timestamps(path, check))
        .transpose()?;
    let (numbers, numbering) = frame_numbers(
        found,
        stamps_path
            .as_deref()
            .zip(times.as_ref().map(|t| t.secs.len())),
        check,
        |n| {
            let f = frame_files(n);
            [f.scan, f.image]
        },
    )?;
    let times = times.unwrap_or_else(|| Timestamps::assumed(numbers.len()));
    let frames: Vec<FrameFiles> = numbers.iter().map(|&i| frame_files(i)).collect();

    let oxts_dir = dir.join("oxts/data");
    let cam0_poses = if oxts_dir.is_dir() {
        let records = frames
            .iter()
            .map(|f| read_oxts(&oxts_dir.join(format!("{}.txt", f.id))))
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
        numbering,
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
    let found = FoundFiles::read(&[(dir.join("calib"), "txt")], 6)?;
    let numbering = Numbering {
        span: found
            .numbers
            .first()
            .zip(found.numbers.last())
            .map(|(&a, &b)| (a, b)),
        odd_names: found.odd_names,
        ..Numbering::default()
    };
    let mut frames = Vec::with_capacity(found.numbers.len());
    let mut calibs = Vec::with_capacity(found.numbers.len());
    for id in found.numbers.iter().map(|n| format!("{n:06}")) {
        calibs.push(Arc::new(calib::read_object_calib(
            &dir.join("calib").join(format!("{id}.txt")),
        )?));
        frames.push(FrameFiles {
            image: dir.join("image_2").join(format!("{id}.png")),
            scan: dir.join("velodyne").join(format!("{id}.bin")),
            id,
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
        numbering,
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
