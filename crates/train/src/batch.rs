//! From a loaded sample to what the network and the losses read: the
//! network input prepared on a loader thread, the targets kept as plain
//! numbers until the batch is stacked into tensors.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use burn::prelude::*;
use fusenav_core::nav::{RelativePose, Waypoints, POSE_DOF, WAYPOINTS};
use fusenav_data::{SampleData, SampleRun, SampleSet, Targets};
use fusenav_kitti::sidecar::{BevGrid, FrameRecord};
use fusenav_model::light_head::light_class;
use fusenav_model::prior::motion_prior;
use fusenav_model::{ModelError, NavBatch, NavSample};
use fusenav_points::{PreprocessConfig, RegistrationConfig};
use serde::{Deserialize, Serialize};

use crate::error::{checkpoint, io, TrainError};

/// A sample ready for a step: the network input and its targets.
#[derive(Clone, Debug)]
pub struct Prepared {
    pub input: NavSample,
    pub targets: TargetData,
    /// The sample is the one before it in its batch one frame later,
    /// augmented alike ([`NavBatch::sharing_frames`]).
    pub follows_previous: bool,
}

/// The network input of prepared samples (their shared frames stacked once)
/// and their targets, moving the image and point buffers rather than
/// copying them.
pub fn split(
    prepared: Vec<Prepared>,
    device: &Device,
) -> Result<(NavBatch, Vec<TargetData>), ModelError> {
    let follows: Vec<bool> = prepared.iter().map(|p| p.follows_previous).collect();
    let (inputs, targets): (Vec<NavSample>, Vec<TargetData>) =
        prepared.into_iter().map(|p| (p.input, p.targets)).unzip();
    Ok((
        NavBatch::sharing_frames(&inputs, &follows, device)?,
        targets,
    ))
}

#[derive(Clone, Debug)]
pub struct TargetData {
    pub waypoints: Waypoints,
    pub command: usize,
    pub relative_pose: RelativePose,
    /// BEV classes, row-major in the layout of `fusenav_kitti::sidecar`.
    pub bev: Vec<u8>,
    /// The known health of (camera, LiDAR): 1 unless a training corruption
    /// degraded the sensor (`fusenav_data::augment::corrupt`).
    pub health: [f32; 2],
    /// The class of the next light ahead (`fusenav_model::light_head`),
    /// where the data labels it (the generator's expert does, KITTI not).
    pub light: Option<usize>,
}

/// The network input of a sample (as evaluation and the runtime prepare
/// it) and its targets.
pub fn prepare(
    sample: &SampleData,
    steps: usize,
    preprocess: &PreprocessConfig,
) -> Result<Prepared, ModelError> {
    Ok(Prepared {
        input: NavSample::from_sample(sample, steps, preprocess)?,
        targets: TargetData::of(sample),
        follows_previous: false,
    })
}

/// The samples of a run read together, each as [`prepare`] gives it, with
/// the health of its frame t of `health` (one for each frame of the span,
/// [`fusenav_data::augment::corrupt`]); each but the first follows the one
/// before it.
pub fn prepare_run(
    run: &SampleRun,
    health: &[[f32; 2]],
    steps: usize,
    preprocess: &PreprocessConfig,
) -> Result<Vec<Prepared>, ModelError> {
    let goals: Vec<[f32; 2]> = run.members.iter().map(|m| m.targets.goal).collect();
    let inputs = NavSample::from_run(&run.span, &goals, steps, preprocess)?;
    Ok(inputs
        .into_iter()
        .zip(&run.members)
        .enumerate()
        .map(|(j, (input, member))| Prepared {
            input,
            targets: TargetData {
                health: health.get(run.current_of(j)).copied().unwrap_or([1.0, 1.0]),
                ..TargetData::new(&member.targets, &member.bev, member.tags.as_ref())
            },
            follows_previous: j > 0,
        })
        .collect())
}

impl TargetData {
    pub fn of(sample: &SampleData) -> Self {
        Self::new(&sample.targets, &sample.bev, sample.tags.as_ref())
    }

    /// The targets of a frame with its BEV ground truth and its tags.
    pub fn new(t: &Targets, bev: &BevGrid, tags: Option<&FrameRecord>) -> Self {
        Self {
            waypoints: t.waypoints,
            command: t.command.index(),
            relative_pose: t.relative_pose,
            bev: bev.cells.iter().map(|&c| c as u8).collect(),
            health: [1.0, 1.0],
            light: tags
                .and_then(|tags| tags.expert.as_ref())
                .map(|expert| light_class(expert.light)),
        }
    }
}

/// The targets of a batch as tensors.
#[derive(Clone, Debug)]
pub struct TargetTensors {
    /// `[B, 10, 2]`
    pub waypoints: Tensor<3>,
    /// `[B]`
    pub command: Tensor<1, Int>,
    /// `[B, 6]`
    pub relative_pose: Tensor<2>,
    /// `[B * 64 * 64]` cell classes.
    pub bev: Tensor<1, Int>,
    /// `[B, 2]` (camera, LiDAR) health.
    pub health: Tensor<2>,
    /// `[B]` the next light's class (0 where unlabelled).
    pub light: Tensor<1, Int>,
    /// `[B]` 1 where the light's class is labelled and the camera present.
    pub light_mask: Tensor<1>,
}

impl TargetTensors {
    pub fn new(targets: &[TargetData], device: &Device) -> Self {
        let b = targets.len();
        let waypoints: Vec<f32> = targets
            .iter()
            .flat_map(|t| t.waypoints.iter().flatten().copied())
            .collect();
        let command: Vec<i64> = targets.iter().map(|t| t.command as i64).collect();
        let pose: Vec<f32> = targets.iter().flat_map(|t| t.relative_pose).collect();
        let bev: Vec<i64> = targets
            .iter()
            .flat_map(|t| t.bev.iter().map(|&c| i64::from(c)))
            .collect();
        let cells = bev.len();
        let health: Vec<f32> = targets.iter().flat_map(|t| t.health).collect();
        let light: Vec<i64> = targets
            .iter()
            .map(|t| t.light.unwrap_or(0) as i64)
            .collect();
        let light_mask: Vec<f32> = targets
            .iter()
            .map(|t| f32::from(t.light.is_some() && t.health[0] > 0.0))
            .collect();
        Self {
            waypoints: Tensor::from_data(TensorData::new(waypoints, [b, WAYPOINTS, 2]), device),
            command: Tensor::from_data(TensorData::new(command, [b]), device),
            relative_pose: Tensor::from_data(TensorData::new(pose, [b, POSE_DOF]), device),
            bev: Tensor::from_data(TensorData::new(bev, [cells]), device),
            health: Tensor::from_data(TensorData::new(health, [b, 2]), device),
            light: Tensor::from_data(TensorData::new(light, [b]), device),
            light_mask: Tensor::from_data(TensorData::new(light_mask, [b]), device),
        }
    }
}

/// The file of a run folder that keeps its [`MotionCache`].
pub const MOTIONS_FILE: &str = "motions.json";

/// A saved [`MotionCache`].
#[derive(Serialize, Deserialize)]
struct MotionFile {
    /// The registration that computed the motions (its `Debug` form, every
    /// field): another registration's are not reused.
    registration: String,
    /// Each sequence folder's scans when they were registered: the motions
    /// of a folder whose scans changed since (a dataset generated again in
    /// place) are not reused. Files written before it reuse none.
    #[serde(default)]
    scans: Vec<(PathBuf, ScanStamp)>,
    /// (sequence folder, frame, motion).
    motions: Vec<(PathBuf, usize, Option<RelativePose>)>,
}

/// A sequence's scan files as the file system has them: a scan written
/// again changes its modification time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
struct ScanStamp {
    scans: usize,
    bytes: u64,
    /// The newest modification time, in nanoseconds since the Unix epoch.
    newest_ns: u64,
}

impl ScanStamp {
    /// A scan that cannot be read counts as empty and unmodified; its frame
    /// fails to load anyway.
    fn of(sequence: &fusenav_kitti::Sequence) -> Self {
        let mut stamp = Self {
            scans: sequence.frames.len(),
            bytes: 0,
            newest_ns: 0,
        };
        for frame in &sequence.frames {
            let Ok(metadata) = std::fs::metadata(&frame.scan) else {
                continue;
            };
            stamp.bytes += metadata.len();
            let modified = metadata
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map_or(0, |d| d.as_nanos() as u64);
            stamp.newest_ns = stamp.newest_ns.max(modified);
        }
        stamp
    }
}

/// Each sequence of `set` that holds samples: its index, its folder and
/// the stamp of its scans.
fn sequence_roots(set: &SampleSet) -> impl Iterator<Item = (usize, &Path, ScanStamp)> {
    let mut seen = std::collections::HashSet::new();
    set.samples()
        .iter()
        .filter(move |sample| seen.insert(sample.sequence))
        .map(|sample| {
            let sequence = set.sequence(sample);
            (
                sample.sequence,
                sequence.root.as_path(),
                ScanStamp::of(sequence),
            )
        })
}

/// The registered motion of each frame of a sample set (its clean scan onto
/// the frame before's), computed once: the eight samples whose motion
/// history holds a frame read it, in every epoch, and the registration is
/// what a sample's loading costs most.
pub struct MotionCache {
    config: RegistrationConfig,
    /// By (sequence of the set, frame).
    motions: Mutex<HashMap<(usize, usize), Option<RelativePose>>>,
    /// How many motions the file read or last written holds of them: once
    /// every frame is registered, a checkpoint does not write it again.
    on_file: AtomicUsize,
}

impl MotionCache {
    pub fn new(config: RegistrationConfig) -> Self {
        Self {
            config,
            motions: Mutex::default(),
            on_file: AtomicUsize::new(0),
        }
    }

    /// Sets `sample.registered_motion` (sample `index` of `set`, as loaded,
    /// before any augmentation) from the cache, registering the frames not
    /// in it; leaves it None where the history is not consecutive frames.
    pub fn fill(&self, set: &SampleSet, index: usize, sample: &mut SampleData) {
        let sequence = set.samples()[index].sequence;
        let history = &sample.history;
        if history.windows(2).any(|w| w[0].index + 1 != w[1].index) {
            return;
        }
        let motions = history
            .iter()
            .enumerate()
            .map(|(i, frame)| {
                let previous = &history[i.checked_sub(1)?];
                let key = (sequence, frame.index);
                if let Some(&motion) = self.lock().get(&key) {
                    return motion;
                }
                let motion =
                    motion_prior(previous.scan.present(), frame.scan.present(), &self.config);
                self.lock().insert(key, motion);
                motion
            })
            .collect();
        sample.registered_motion = Some(motions);
    }

    /// Adds the motions saved at `path` (by [`MotionCache::save`]) for the
    /// sequences of `set`, if this registration computed them, and returns
    /// how many it added: a run in a new process, or another run on the same
    /// data, then registers none of them again. No file adds none.
    pub fn load(&self, set: &SampleSet, path: &Path) -> Result<usize, TrainError> {
        let text = match std::fs::read(path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
            Err(e) => return Err(io(path)(e)),
        };
        let file: MotionFile = serde_json::from_slice(&text).map_err(|e| checkpoint(path, e))?;
        if file.registration != format!("{:?}", self.config) {
            return Ok(0);
        }
        let stamps: HashMap<&Path, ScanStamp> = file
            .scans
            .iter()
            .map(|(root, stamp)| (root.as_path(), *stamp))
            .collect();
        let by_root: HashMap<&Path, usize> = sequence_roots(set)
            .filter(|(_, root, stamp)| stamps.get(root) == Some(stamp))
            .map(|(k, root, _)| (root, k))
            .collect();
        let mut motions = self.lock();
        let before = motions.len();
        for (root, frame, motion) in &file.motions {
            if let Some(&k) = by_root.get(root.as_path()) {
                motions.insert((k, *frame), *motion);
            }
        }
        self.on_file.store(motions.len(), Ordering::Relaxed);
        Ok(motions.len() - before)
    }

    /// Writes the motions registered so far for `set` to `path`, atomically,
    /// unless none were added since the file was last read or written.
    pub fn save(&self, set: &SampleSet, path: &Path) -> Result<(), TrainError> {
        let cached = self.lock();
        if cached.len() == self.on_file.load(Ordering::Relaxed) && path.exists() {
            return Ok(());
        }
        let sequences: Vec<_> = sequence_roots(set).collect();
        let roots: HashMap<usize, &Path> =
            sequences.iter().map(|&(k, root, _)| (k, root)).collect();
        self.on_file.store(cached.len(), Ordering::Relaxed);
        let mut motions: Vec<(PathBuf, usize, Option<RelativePose>)> = cached
            .iter()
            .filter_map(|(&(k, frame), &motion)| {
                Some((roots.get(&k)?.to_path_buf(), frame, motion))
            })
            .collect();
        drop(cached);
        motions.sort_by(|a, b| (&a.0, a.1).cmp(&(&b.0, b.1)));
        let file = MotionFile {
            registration: format!("{:?}", self.config),
            scans: sequences
                .iter()
                .map(|&(_, root, stamp)| (root.to_path_buf(), stamp))
                .collect(),
            motions,
        };
        let json = serde_json::to_vec(&file).map_err(|e| checkpoint(path, e))?;
        fusenav_core::atomic::write(path, &json).map_err(io(path))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<(usize, usize), Option<RelativePose>>> {
        // A worker that panicked left whole entries: the map stays valid.
        self.motions.lock().unwrap_or_else(|e| e.into_inner())
    }
}
