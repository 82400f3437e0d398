//! A sample: the T history frames of frame t (decoded, with their
//! projections), its targets, its BEV ground truth and its scenario tags.

use std::path::Path;

use fusenav_core::nav::{RelativePose, MOTIONS};
use fusenav_core::{Pose, Projection};
use fusenav_kitti::dataset::{DatasetConfig, DatasetIndex, Part, Sample, WindowConfig};
use fusenav_kitti::sequence::{colour_projection, Sequence};
use fusenav_kitti::sidecar::{self, BevGrid, FrameRecord};
use fusenav_kitti::{KittiError, Observation, Scan};
use image::RgbImage;

use crate::bev::{occupancy_from_scans, BEV_FRAMES_AROUND};
use crate::targets::{relative_pose_vector, targets_at, targets_from_plan, Targets, HORIZON};

/// One decoded frame of a sample's history.
#[derive(Clone, Debug)]
pub struct FrameData {
    pub index: usize,
    pub stamp_secs: f64,
    /// Missing for the frames before the window (their scans only serve
    /// the motion history).
    pub image: Observation<RgbImage>,
    pub scan: Observation<Scan>,
    /// Velodyne -> pixels of `image` at its stored size; augmentations keep
    /// it consistent with the image and the points.
    pub projection: Option<Projection>,
}

#[derive(Clone, Debug)]
pub struct SampleData {
    pub sequence: String,
    pub frame: usize,
    /// Oldest first: the frames before the window whose scans the motion
    /// history registers ([`MOTIONS`] motions need as many frames and one;
    /// image and projection not read), then the window t-T+1..=t.
    pub history: Vec<FrameData>,
    /// The last this many frames of `history` are the window.
    pub window_frames: usize,
    pub targets: Targets,
    pub bev: BevGrid,
    /// The generator's scenario tags of frame t, where the data has them.
    pub tags: Option<FrameRecord>,
    /// Ground-truth motion dT_k of each history frame k (zeros for frame 0).
    /// Never a network input: the constant-velocity baseline of the
    /// evaluation extrapolates it.
    pub past_motion: Vec<RelativePose>,
    /// The LiDAR odometry of each history frame (its scan registered onto
    /// the one before; None for the first, or where registration failed),
    /// where the loader had it at hand (the trainer's cache): augmentations
    /// move it with the points, a LiDAR corruption drops it (the network's
    /// input then registers the corrupted scans). None: registered from the
    /// scans when the input is prepared.
    pub registered_motion: Option<Vec<Option<RelativePose>>>,
}

impl SampleData {
    pub fn labels(&self) -> SampleLabels<'_> {
        SampleLabels {
            sequence: &self.sequence,
            frame: self.frame,
            targets: &self.targets,
            bev: &self.bev,
            tags: self.tags.as_ref(),
            past_motion: &self.past_motion,
        }
    }

    pub fn current(&self) -> &FrameData {
        &self.history[self.history.len() - 1]
    }

    /// The frames whose scans the network's input reads: the window's, and
    /// those before it too where the motion history is still to be
    /// registered from the scans.
    pub fn frames_read_mut(&mut self) -> &mut [FrameData] {
        let first = match self.registered_motion {
            Some(_) => self.history.len().saturating_sub(self.window_frames),
            None => 0,
        };
        &mut self.history[first..]
    }
}

/// Consecutive samples of one drive read together ([`SampleSet::load_run`]).
#[derive(Clone, Debug)]
pub struct SampleRun {
    /// The last sample, its window reaching back to the first one's: every
    /// frame that a sample of the run reads, once.
    pub span: SampleData,
    /// What tells the samples apart, oldest first; the last one's frame is
    /// the span's frame t.
    pub members: Vec<RunMember>,
}

/// A sample of a [`SampleRun`]: its frame t, what it is trained towards and
/// its scenario tags.
#[derive(Clone, Debug)]
pub struct RunMember {
    pub frame: usize,
    pub targets: Targets,
    pub bev: BevGrid,
    pub tags: Option<FrameRecord>,
}

impl SampleRun {
    /// A run of one sample.
    pub fn of_sample(sample: SampleData) -> Self {
        let member = RunMember {
            frame: sample.frame,
            targets: sample.targets,
            bev: sample.bev.clone(),
            tags: sample.tags.clone(),
        };
        Self {
            span: sample,
            members: vec![member],
        }
    }

    /// The position in the span's history of member `j`'s frame t.
    pub fn current_of(&self, j: usize) -> usize {
        self.span.history.len() - self.members.len() + j
    }

    /// Member `j` as [`SampleSet::load`] reads it alone, cut out of the span
    /// (with whatever corruption or augmentation the span went through).
    pub fn member(&self, j: usize) -> SampleData {
        let (read, window_start) = self.frames_of(j);
        let span = &self.span;
        let history = span.history[read.clone()]
            .iter()
            .map(|frame| {
                if frame.index >= window_start {
                    frame.clone()
                } else {
                    FrameData {
                        image: Observation::Missing,
                        projection: None,
                        scan: frame.scan.clone(),
                        ..*frame
                    }
                }
            })
            .collect();
        let member = &self.members[j];
        SampleData {
            sequence: span.sequence.clone(),
            frame: member.frame,
            window_frames: member.frame + 1 - window_start,
            history,
            targets: member.targets,
            bev: member.bev.clone(),
            tags: member.tags.clone(),
            past_motion: span.past_motion[read.clone()].to_vec(),
            registered_motion: span
                .registered_motion
                .as_ref()
                .map(|motions| motions[read].to_vec()),
        }
    }

    /// The labels of member `j`, as its [`SampleRun::member`] has them.
    pub fn labels_of(&self, j: usize) -> SampleLabels<'_> {
        let member = &self.members[j];
        SampleLabels {
            sequence: &self.span.sequence,
            frame: member.frame,
            targets: &member.targets,
            bev: &member.bev,
            tags: member.tags.as_ref(),
            past_motion: &self.span.past_motion[self.frames_of(j).0],
        }
    }

    /// The positions in the span's history of the frames member `j` reads,
    /// and the first frame of its window.
    fn frames_of(&self, j: usize) -> (std::ops::RangeInclusive<usize>, usize) {
        let current = self.current_of(j);
        let t = self.members[j].frame;
        // Every member's window is as long; the span's reaches back to the
        // first member's.
        let window_frames = self.span.window_frames + 1 - self.members.len();
        let window_start = t + 1 - window_frames;
        let first = (t + 1).saturating_sub(MOTIONS + 1).min(window_start);
        (first - self.span.history[0].index..=current, window_start)
    }
}

/// What a sample knows besides its sensors' frames: where it is, what it is
/// trained towards, its tags and the ground-truth motion of its history.
#[derive(Clone, Copy, Debug)]
pub struct SampleLabels<'a> {
    pub sequence: &'a str,
    pub frame: usize,
    pub targets: &'a Targets,
    pub bev: &'a BevGrid,
    pub tags: Option<&'a FrameRecord>,
    /// As [`SampleData::past_motion`].
    pub past_motion: &'a [RelativePose],
}

struct SequenceData {
    sequence: Sequence,
    ego_poses: Vec<Pose>,
    tags: Option<Vec<FrameRecord>>,
    has_bev: bool,
}

/// The samples of one part of a split, ready to load.
pub struct SampleSet {
    part: Part,
    window: WindowConfig,
    sequences: Vec<SequenceData>,
    samples: Vec<Sample>,
    /// False for a model without a camera: its samples' images are left
    /// unread (decoding them was a fifth of a LiDAR-only training's time).
    reads_images: bool,
    /// False for a model without a LiDAR: its samples' scans are left unread.
    reads_scans: bool,
}

/// The last frames of recorded drives whose records carry the expert's
/// plan: their targets need no future frames, so they are samples too (the
/// frames just before a recording's end, a collision say, are the ones it
/// was made for).
fn planned_last_frames<'a>(
    sequences: &'a [SequenceData],
    window: &'a WindowConfig,
) -> impl Iterator<Item = Sample> + 'a {
    sequences.iter().enumerate().flat_map(move |(k, data)| {
        let tags = data.tags.as_deref().unwrap_or_default();
        let first = tags
            .len()
            .saturating_sub(window.horizon)
            .max(window.history.saturating_sub(1));
        (first..tags.len())
            .step_by(window.stride.max(1))
            .filter(move |&t| {
                tags[t]
                    .expert
                    .as_ref()
                    .is_some_and(|expert| expert.plan.is_some())
            })
            .map(move |frame| Sample { sequence: k, frame })
    })
}

impl SampleSet {
    /// Opens `config`'s sequences of `part` (poses and calibration required).
    pub fn open(config: &DatasetConfig, part: Part) -> Result<Self, KittiError> {
        let window = WindowConfig {
            horizon: config.window.horizon.max(HORIZON),
            ..config.window
        };
        let index = DatasetIndex::open(
            &DatasetConfig {
                window,
                ..config.clone()
            },
            part,
        )?;
        Self::from_index(index, window)
    }

    pub fn from_index(index: DatasetIndex, window: WindowConfig) -> Result<Self, KittiError> {
        let mut sequences = Vec::with_capacity(index.sequences.len());
        for sequence in index.sequences {
            let ego_poses = sequence.velo_poses().ok_or_else(|| {
                KittiError::layout(&sequence.root, "needs poses and a calibration")
            })?;
            let frames_path = sidecar::frames_path(&sequence.root);
            let tags = if frames_path.is_file() {
                let tags = sidecar::read_frames(&frames_path)?;
                if tags.len() != sequence.len() {
                    return Err(KittiError::layout(
                        &frames_path,
                        format!("{} frame records for {} frames", tags.len(), sequence.len()),
                    ));
                }
                Some(tags)
            } else {
                None
            };
            let has_bev = sidecar::bev_path(&sequence.root, 0).is_file();
            sequences.push(SequenceData {
                sequence,
                ego_poses,
                tags,
                has_bev,
            });
        }
        let mut samples = index.samples;
        samples.extend(planned_last_frames(&sequences, &window));
        samples.sort_by_key(|s| (s.sequence, s.frame));
        let samples = samples
            .into_iter()
            .filter(|sample| {
                let data = &sequences[sample.sequence];
                !data.tags.as_ref().is_some_and(|tags| {
                    swerve_onset_ahead(|k| tags[k].swerving, tags.len(), sample.frame)
                })
            })
            .collect();
        Ok(Self {
            part: index.part,
            window,
            sequences,
            samples,
            reads_images: true,
            reads_scans: true,
        })
    }

    /// The same samples, loaded with only the sensors a model reads: a
    /// sensor left out is missing in every frame (the BEV ground truth is
    /// still made from the scans where no sidecar holds it).
    pub fn reading(self, images: bool, scans: bool) -> Self {
        Self {
            reads_images: images,
            reads_scans: scans,
            ..self
        }
    }

    pub fn part(&self) -> Part {
        self.part
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    pub fn sequence(&self, sample: &Sample) -> &Sequence {
        &self.sequences[sample.sequence].sequence
    }

    pub fn ego_poses(&self, sample: &Sample) -> &[Pose] {
        &self.sequences[sample.sequence].ego_poses
    }

    /// The scenario tags of a sample's frame t, without loading the sample.
    pub fn tags(&self, sample: &Sample) -> Option<&FrameRecord> {
        self.sequences[sample.sequence]
            .tags
            .as_ref()
            .map(|t| &t[sample.frame])
    }

    /// Reads and decodes sample `i`: history frames, targets, BEV ground truth.
    pub fn load(&self, i: usize) -> Result<SampleData, KittiError> {
        self.load_delayed(i, 0, 0)
    }

    /// Like [`SampleSet::load`], with the camera or the LiDAR stream late by
    /// some frames (the temporal-misalignment corruption): frame k's image is
    /// that of frame k - camera_delay, its scan that of k - lidar_delay.
    pub fn load_delayed(
        &self,
        i: usize,
        camera_delay: usize,
        lidar_delay: usize,
    ) -> Result<SampleData, KittiError> {
        self.load_reaching_back(i, self.samples[i].frame, camera_delay, lidar_delay)
    }

    /// Reads consecutive samples of one drive together: the frames their
    /// windows share once, as one sample whose window reaches back from the
    /// last one's frame t to the first one's window (a training batch of runs
    /// of consecutive samples reads each frame once, not once per window).
    /// Panics where `indices` is empty or out of the set, as [`SampleSet::load`]
    /// does for an index out of it.
    pub fn load_run(&self, indices: std::ops::Range<usize>) -> Result<SampleRun, KittiError> {
        assert!(!indices.is_empty(), "a run of no samples");
        let (first, last) = (self.samples[indices.start], indices.end - 1);
        let seq = &self.sequences[first.sequence].sequence;
        for (k, j) in indices.clone().enumerate() {
            let sample = self.samples[j];
            if sample.sequence != first.sequence || sample.frame != first.frame + k {
                return Err(KittiError::layout(
                    &seq.root,
                    format!(
                        "samples {indices:?} are not consecutive frames (sample {j} is frame {})",
                        sample.frame
                    ),
                ));
            }
        }
        let span = self.load_reaching_back(last, first.frame, 0, 0)?;
        let members = indices
            .map(|j| {
                let frame = self.samples[j].frame;
                let (targets, bev) = if j == last {
                    (span.targets, span.bev.clone())
                } else {
                    self.labels(j)?
                };
                Ok(RunMember {
                    frame,
                    targets,
                    bev,
                    tags: self.tags(&self.samples[j]).cloned(),
                })
            })
            .collect::<Result<_, KittiError>>()?;
        Ok(SampleRun { span, members })
    }

    /// The targets and the BEV ground truth of sample `i`.
    fn labels(&self, i: usize) -> Result<(Targets, BevGrid), KittiError> {
        let sample = self.samples[i];
        let data = &self.sequences[sample.sequence];
        let seq = &data.sequence;
        let t = sample.frame;
        let plan = data.tags.as_ref().and_then(|tags| {
            tags[t]
                .expert
                .as_ref()
                .and_then(|expert| expert.plan.as_ref())
        });
        let targets = match plan {
            Some(plan) => targets_from_plan(&data.ego_poses, t, plan),
            None => targets_at(&data.ego_poses, t),
        }
        .ok_or_else(|| KittiError::layout(&seq.root, format!("frame {t} has no targets")))?;
        let bev = if data.has_bev {
            sidecar::read_bev(&sidecar::bev_path(&seq.root, t))?
        } else {
            self.bev_from_scans(data, t)?
        };
        Ok((targets, bev))
    }

    /// Sample `i` with its window and motion history reaching back to those
    /// of frame `earliest` of its drive (its own frame t for a plain sample).
    fn load_reaching_back(
        &self,
        i: usize,
        earliest: usize,
        camera_delay: usize,
        lidar_delay: usize,
    ) -> Result<SampleData, KittiError> {
        let sample = self.samples[i];
        let data = &self.sequences[sample.sequence];
        let seq = &data.sequence;
        let t = sample.frame;
        let (targets, bev) = self.labels(i)?;
        let window = *self.window.history_of(earliest).start()..=t;
        let frames = (earliest + 1)
            .saturating_sub(MOTIONS + 1)
            .min(*window.start())..=t;
        let history = frames
            .clone()
            .map(|k| {
                let in_window = window.contains(&k);
                Ok(FrameData {
                    index: k,
                    stamp_secs: seq.times.secs[k],
                    image: if in_window && self.reads_images {
                        seq.read_image(k.saturating_sub(camera_delay))?
                    } else {
                        Observation::Missing
                    },
                    scan: if self.reads_scans {
                        seq.read_scan(k.saturating_sub(lidar_delay))?
                    } else {
                        Observation::Missing
                    },
                    projection: if in_window {
                        colour_projection(seq, k)?
                    } else {
                        None
                    },
                })
            })
            .collect::<Result<Vec<_>, KittiError>>()?;
        let past_motion = frames
            .map(|k| match k {
                0 => [0.0; 6],
                k => relative_pose_vector(&(data.ego_poses[k - 1].inverse() * data.ego_poses[k])),
            })
            .collect();
        Ok(SampleData {
            sequence: seq.name.clone(),
            frame: t,
            window_frames: window.clone().count(),
            history,
            targets,
            bev,
            tags: self.tags(&sample).cloned(),
            past_motion,
            registered_motion: None,
        })
    }

    fn bev_from_scans(&self, data: &SequenceData, t: usize) -> Result<BevGrid, KittiError> {
        let seq = &data.sequence;
        let first = t.saturating_sub(BEV_FRAMES_AROUND);
        let last = (t + BEV_FRAMES_AROUND).min(seq.len() - 1);
        let mut scans = Vec::new();
        for k in first..=last {
            if let Observation::Present(scan) = seq.read_scan(k)? {
                let pose = data.ego_poses[t].inverse() * data.ego_poses[k];
                scans.push((pose, scan));
            }
        }
        Ok(occupancy_from_scans(scans.iter().map(|(p, s)| (*p, s))))
    }
}

/// Whether the ego swerves off its line on purpose (`swerving` of a frame,
/// of `frames`) at frame `t` or within the horizon of its targets: a future
/// that no sensor explains, so sample `t` is no example to learn from.
pub fn swerve_onset_ahead(swerving: impl Fn(usize) -> bool, frames: usize, t: usize) -> bool {
    (t..frames.min(t + HORIZON + 1)).any(swerving)
}

/// Opens a sample set from a config file's `[dataset]` table, with the root
/// overridden when given.
pub fn open_from_config(
    config_path: &Path,
    root: Option<&Path>,
    part: Part,
) -> Result<SampleSet, KittiError> {
    let text = std::fs::read_to_string(config_path).map_err(|e| KittiError::io(config_path, e))?;
    let mut config = DatasetConfig::from_toml(config_path, &text)?;
    if let Some(root) = root {
        config.root = root.to_path_buf();
    }
    SampleSet::open(&config, part)
}
