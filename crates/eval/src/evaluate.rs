//! Runs a predictor over a sample set and keeps one result a frame; every
//! metric is then computed over whichever frames a table asks for.

use std::collections::BTreeMap;
use std::sync::Arc;

use fusenav_core::nav::Waypoints;
use fusenav_core::Pose;
use fusenav_data::corrupt::Corruption;
use fusenav_data::loader::Loader;
use fusenav_data::targets::pose_from_relative_vector;
use fusenav_data::{SampleLabels, SampleRun, SampleSet};
use fusenav_kitti::dataset::Sample;
use fusenav_kitti::sidecar::FrameRecord;
use fusenav_metrics::bev::{BevIou, BevIouSummary};
use fusenav_metrics::navigation::{ade, fde, NavigationScores, NavigationSummary, NA_THRESHOLD_M};
use fusenav_metrics::odometry::{
    absolute_trajectory_error, relative_errors, segment_errors_of_poses, RelativeErrors,
};
use rand::SeedableRng;
use serde::Serialize;

use fusenav_core::nav::Decision;
use fusenav_data::Predictor;

use crate::baseline::Baseline;

/// LP's window (docs/metrics.md): about one second at 10 Hz.
pub const LP_WINDOW: usize = 10;

#[derive(Clone, Debug)]
pub struct EvalOptions {
    pub corruption: Option<(Corruption, u8)>,
    /// Seeds the corruptions (each run of samples gets its own stream from it).
    pub seed: u64,
    /// Evaluate only the first this many samples.
    pub max_samples: Option<usize>,
    /// Threads that read and corrupt samples ahead of the predictor.
    pub workers: usize,
    /// Consecutive samples of a drive are read, corrupted and handed to the
    /// predictor in runs of at most this many (and at most a batch), the
    /// frames their windows share read once.
    pub consecutive: usize,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            corruption: None,
            seed: 0,
            max_samples: None,
            workers: 2,
            consecutive: 8,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct FrameResult {
    pub sequence: String,
    pub frame: usize,
    /// Kept once per frame in the results files, not once per model.
    #[serde(skip)]
    pub tags: Option<FrameRecord>,
    pub ade_m: f64,
    pub fde_m: f64,
    pub command_pred: usize,
    pub command_true: usize,
    pub prediction: Decision,
    pub waypoints_true: Waypoints,
    /// Whether the true past motion explains the path: the constant-
    /// acceleration baseline is within NA's threshold. Where it is not, the
    /// driver's decision is one only the scene can tell.
    pub extrapolable: bool,
    /// LP at this frame (W = 10 and W = 1), when the W frames before it were predicted.
    pub lp_m: Option<f64>,
    pub lp1_m: Option<f64>,
    #[serde(skip)]
    pub bev: Option<BevIou>,
    /// The health of (camera, LiDAR) at frame t after the corruption, the
    /// reliability scores' training target (1, 1 on clean frames).
    pub health: [f32; 2],
}

#[derive(Clone, Debug, Serialize)]
pub struct SequenceOdometry {
    pub sequence: String,
    /// The frame of the first pose of the estimate (the frame before the
    /// first predicted one); the estimate covers `frames` frames from it.
    pub first_frame: usize,
    pub frames: usize,
    pub relative: Option<RelativeErrors>,
    pub ate_m: f64,
    /// The estimated ego trajectory (chained predictions from the first
    /// ground-truth pose) and the ground truth it is scored against.
    #[serde(skip)]
    pub estimate: Vec<Pose>,
    #[serde(skip)]
    pub ground_truth: Vec<Pose>,
}

#[derive(Clone, Debug, Serialize)]
pub struct EvalResult {
    pub predictor: String,
    pub corruption: Option<(String, u8)>,
    pub frames: Vec<FrameResult>,
    pub odometry: Vec<SequenceOdometry>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Frames, NA, ADE, FDE and the command scores.
    #[serde(flatten)]
    pub navigation: NavigationSummary,
    pub lp_m: Option<f64>,
    pub lp1_m: Option<f64>,
    pub bev: Option<BevIouSummary>,
    /// Mean (camera, LiDAR) fusion weights, for models that report them.
    pub fusion_weights: Option<[f64; 2]>,
    /// Mean (camera, LiDAR) reliability scores, for models that report them.
    pub reliability: Option<[f64; 2]>,
    /// Mean (camera, LiDAR) health of the frames.
    pub health: [f64; 2],
}

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Data(#[from] fusenav_kitti::KittiError),
    #[error("{predictor}: {message}")]
    Predictor { predictor: String, message: String },
    #[error("{predictor} returned {found} predictions for {expected} samples")]
    Count {
        predictor: String,
        found: usize,
        expected: usize,
    },
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// The mean of (camera, LiDAR) pairs; `None` for none.
fn pair_mean(pairs: impl Iterator<Item = [f32; 2]>) -> Option<[f64; 2]> {
    let (sum, n) = pairs.fold(([0.0; 2], 0usize), |(s, n), p| {
        ([s[0] + f64::from(p[0]), s[1] + f64::from(p[1])], n + 1)
    });
    (n > 0).then(|| sum.map(|v| v / n as f64))
}

impl EvalResult {
    /// The paper's metrics over the frames `keep` selects; `None` if none.
    pub fn summary(&self, keep: impl Fn(&FrameResult) -> bool) -> Option<Summary> {
        let frames: Vec<&FrameResult> = self.frames.iter().filter(|f| keep(f)).collect();
        let mut scores = NavigationScores::default();
        let mut bev: Option<BevIou> = None;
        for f in &frames {
            scores.add(
                &f.prediction.waypoints,
                &f.waypoints_true,
                f.command_pred,
                f.command_true,
            );
            if let Some(b) = &f.bev {
                bev.get_or_insert_with(BevIou::default).merge(b);
            }
        }
        let nav = scores.summary()?;
        Some(Summary {
            navigation: nav,
            lp_m: mean(frames.iter().filter_map(|f| f.lp_m)),
            lp1_m: mean(frames.iter().filter_map(|f| f.lp1_m)),
            bev: bev.map(|b| b.summary()),
            fusion_weights: pair_mean(frames.iter().filter_map(|f| f.prediction.fusion_weights)),
            reliability: pair_mean(frames.iter().filter_map(|f| f.prediction.reliability)),
            health: pair_mean(frames.iter().map(|f| f.health)).unwrap_or([1.0, 1.0]),
        })
    }

    pub fn overall(&self) -> Option<Summary> {
        self.summary(|_| true)
    }

    /// t_rel / r_rel over all sequences' segments together.
    pub fn pooled_relative_errors(&self) -> Option<RelativeErrors> {
        let segments: Vec<_> = self
            .odometry
            .iter()
            .flat_map(|o| segment_errors_of_poses(&o.ground_truth, &o.estimate))
            .collect();
        relative_errors(&segments)
    }
}

/// The samples `indices` (consecutive) read as one run under the corruption
/// of `options`, and the health of (camera, LiDAR) at each frame of its span.
/// A corruption that delays a stream reads a run of one sample.
fn corrupted_run(
    set: &SampleSet,
    indices: std::ops::Range<usize>,
    options: &EvalOptions,
) -> Result<(SampleRun, Vec<[f32; 2]>), fusenav_kitti::KittiError> {
    let Some((corruption, severity)) = options.corruption else {
        let run = set.load_run(indices)?;
        let health = vec![[1.0, 1.0]; run.span.history.len()];
        return Ok((run, health));
    };
    let mut run = match corruption.delays(severity) {
        (0, 0) => set.load_run(indices.clone())?,
        (camera_delay, lidar_delay) => {
            SampleRun::of_sample(set.load_delayed(indices.start, camera_delay, lidar_delay)?)
        }
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
        options.seed ^ (indices.start as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
    );
    let health = corruption.apply_to_window(&mut run.span.history, severity, &mut rng);
    Ok((run, health))
}

/// `samples` cut into runs of at most `longest` consecutive frames of a drive.
fn runs_of(samples: &[Sample], longest: usize) -> Vec<std::ops::Range<usize>> {
    let mut runs: Vec<std::ops::Range<usize>> = Vec::new();
    for i in 0..samples.len() {
        match runs.last_mut() {
            Some(run)
                if run.len() < longest
                    && samples[i - 1].sequence == samples[i].sequence
                    && samples[i - 1].frame + 1 == samples[i].frame =>
            {
                run.end = i + 1
            }
            _ => runs.push(i..i + 1),
        }
    }
    runs
}

/// Evaluates `predictor` on `set`; `progress(done, total)` after each batch.
pub fn evaluate(
    set: Arc<SampleSet>,
    predictor: &mut dyn Predictor,
    options: &EvalOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<EvalResult, EvalError> {
    let total = options.max_samples.map_or(set.len(), |m| m.min(set.len()));
    let batch_size = predictor.batch_size().max(1);
    let delayed = options
        .corruption
        .is_some_and(|(c, severity)| c.delays(severity) != (0, 0));
    let longest = if delayed {
        1
    } else {
        options.consecutive.clamp(1, batch_size)
    };
    let runs = runs_of(&set.samples()[..total], longest);
    // Runs in order, as many to a predictor call as its batch holds.
    let mut batches: Vec<usize> = Vec::new();
    let mut filled = batch_size;
    for run in &runs {
        if filled + run.len() > batch_size {
            batches.push(0);
            filled = 0;
        }
        filled += run.len();
        *batches.last_mut().expect("a batch was opened") += 1;
    }
    let mut loader = {
        let (set, options) = (set.clone(), options.clone());
        let lookahead = 2 * batches.iter().max().copied().unwrap_or(1);
        Loader::spawn(
            (0..runs.len()).collect(),
            options.workers,
            lookahead,
            move |_, r| corrupted_run(&set, runs[r].clone(), &options),
        )
    };
    let name = predictor.name();
    let mut frames = Vec::with_capacity(total);
    for runs_in_batch in batches {
        let (batch, healths): (Vec<SampleRun>, Vec<Vec<[f32; 2]>>) = loader
            .by_ref()
            .take(runs_in_batch)
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .unzip();
        let predictions =
            predictor
                .predict_runs(&batch)
                .map_err(|message| EvalError::Predictor {
                    predictor: name.clone(),
                    message,
                })?;
        let expected: usize = batch.iter().map(|run| run.members.len()).sum();
        if predictions.len() != expected {
            return Err(EvalError::Count {
                predictor: name,
                found: predictions.len(),
                expected,
            });
        }
        let mut predictions = predictions.into_iter();
        for (run, health) in batch.iter().zip(&healths) {
            for (j, prediction) in predictions.by_ref().take(run.members.len()).enumerate() {
                let health = health.get(run.current_of(j)).copied().unwrap_or([1.0, 1.0]);
                frames.push(frame_result(&run.labels_of(j), prediction, health));
            }
        }
        progress(frames.len(), total);
    }
    let odometry = score_motion(&set, &mut frames);
    Ok(EvalResult {
        predictor: name,
        corruption: options.corruption.map(|(c, s)| (c.name().to_string(), s)),
        frames,
        odometry,
    })
}

fn frame_result(sample: &SampleLabels, prediction: Decision, health: [f32; 2]) -> FrameResult {
    let bev = prediction.bev.as_ref().map(|cells| {
        let truth: Vec<u8> = sample.bev.cells.iter().map(|&c| c as u8).collect();
        let mut iou = BevIou::default();
        iou.add(cells, &truth);
        iou
    });
    FrameResult {
        sequence: sample.sequence.to_string(),
        frame: sample.frame,
        tags: sample.tags.cloned(),
        ade_m: ade(&prediction.waypoints, &sample.targets.waypoints),
        fde_m: fde(&prediction.waypoints, &sample.targets.waypoints),
        command_pred: prediction.command,
        command_true: sample.targets.command.index(),
        waypoints_true: sample.targets.waypoints,
        extrapolable: ade(
            &Baseline::ConstantAcceleration.predict_one(sample).waypoints,
            &sample.targets.waypoints,
        ) < NA_THRESHOLD_M,
        prediction,
        lp_m: None,
        lp1_m: None,
        bev,
        health,
    }
}

/// Per-frame LP and per-sequence odometry from the predicted relative poses.
fn score_motion(set: &SampleSet, frames: &mut [FrameResult]) -> Vec<SequenceOdometry> {
    // sequence name -> (frame -> position in `frames`), and its ground truth.
    let mut by_sequence: BTreeMap<String, (BTreeMap<usize, usize>, &[Pose])> = BTreeMap::new();
    for (position, (frame, sample)) in frames.iter().zip(set.samples()).enumerate() {
        let entry = by_sequence
            .entry(frame.sequence.clone())
            .or_insert_with(|| (BTreeMap::new(), set.ego_poses(sample)));
        entry.0.insert(frame.frame, position);
    }
    let mut odometry = Vec::new();
    for (sequence, (positions, truth)) in by_sequence {
        let motions: BTreeMap<usize, Pose> = positions
            .iter()
            .map(|(&t, &p)| {
                (
                    t,
                    pose_from_relative_vector(&frames[p].prediction.relative_pose),
                )
            })
            .collect();
        let motion = |t: usize| motions.get(&t).copied();
        for (&t, &p) in &positions {
            let lp = |window: usize| -> Option<f64> {
                let start = t.checked_sub(window)?;
                let mut pose = truth[start];
                for k in start + 1..=t {
                    pose *= motion(k)?;
                }
                Some((pose.translation.vector - truth[t].translation.vector).norm())
            };
            frames[p].lp_m = lp(LP_WINDOW);
            frames[p].lp1_m = lp(1);
        }
        // The longest run of consecutive predicted frames, chained from the
        // ground truth before it.
        let keys: Vec<usize> = positions.keys().copied().collect();
        let mut best = (0, 0);
        let mut start = 0;
        for i in 1..=keys.len() {
            if i == keys.len() || keys[i] != keys[i - 1] + 1 {
                if i - start > best.1 - best.0 {
                    best = (start, i);
                }
                start = i;
            }
        }
        if best.1 == best.0 || keys[best.0] == 0 {
            continue;
        }
        let first = keys[best.0];
        let last = keys[best.1 - 1];
        let ground_truth = truth[first - 1..=last].to_vec();
        let mut estimate = vec![ground_truth[0]];
        for t in first..=last {
            let next = estimate[estimate.len() - 1] * motion(t).unwrap_or_else(Pose::identity);
            estimate.push(next);
        }
        odometry.push(SequenceOdometry {
            sequence,
            first_frame: first - 1,
            frames: estimate.len(),
            relative: relative_errors(&segment_errors_of_poses(&ground_truth, &estimate)),
            ate_m: absolute_trajectory_error(&ground_truth, &estimate),
            estimate,
            ground_truth,
        });
    }
    odometry
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_hold_consecutive_frames_of_one_drive_and_at_most_the_longest() {
        // Drive 0: frames 3..=9; drive 1: frames 3, 4, then 6, 7 (a frame left out).
        let mut samples: Vec<Sample> = (3..=9).map(|frame| Sample { sequence: 0, frame }).collect();
        samples.extend([3, 4, 6, 7].map(|frame| Sample { sequence: 1, frame }));
        assert_eq!(runs_of(&samples, 4), [0..4, 4..7, 7..9, 9..11]);
        assert_eq!(
            runs_of(&samples, 1),
            (0..11).map(|i| i..i + 1).collect::<Vec<_>>()
        );
        assert_eq!(runs_of(&samples[..2], 8), vec![0..2]);
        assert!(runs_of(&[], 8).is_empty());
    }
}
