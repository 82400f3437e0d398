//! The streaming pipeline: a sensor thread (file reads, decoding and
//! preprocessing) and the policy on a rayon pool of its own, driven from the
//! calling thread, joined by a bounded queue so that the two work on
//! different frames. Two threads, not three: on the 2-core target a third
//! busy stage only takes time slices from the network (bench/README.md, How
//! the runtime uses the two cores).

use std::sync::mpsc::{sync_channel, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use fusenav_core::nav::Decision;
use fusenav_core::Pose;
use fusenav_data::targets::pose_from_relative_vector;
use fusenav_data::FrameData;
use fusenav_kitti::sequence::{colour_projection, Sequence};
use fusenav_kitti::Observation;
use serde::Serialize;

use crate::policy::{Policy, Preprocess};
use crate::stats::{percentiles, Percentiles};

#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Pace frames at the sequence's timestamps and drop those that come
    /// while the pipeline is busy; otherwise run as fast as possible.
    pub realtime: bool,
    /// Frames the queue between the sensor thread and the network holds.
    pub queue_depth: usize,
    /// Frames left out of the FPS and latency statistics.
    pub warmup_frames: usize,
    /// Frames of history the policy's temporal module wants (to report a
    /// sequence shorter than one window).
    pub history: usize,
    /// Threads of the policy's step (its rayon pool): by default one per
    /// core less the sensor thread's, so 1 on 2 cores, where a second
    /// worker mostly waits and wakes.
    pub network_threads: usize,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            realtime: false,
            queue_depth: 2,
            warmup_frames: 20,
            history: 4,
            network_threads: default_network_threads(),
        }
    }
}

/// One per core less the sensor thread's, at least 1.
pub fn default_network_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get().saturating_sub(1).max(1))
}

/// The pool the network's steps run on (`fusenav run`, and the timings of
/// `fusenav model summary`).
pub fn network_pool(threads: usize) -> Result<rayon::ThreadPool, rayon::ThreadPoolBuildError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .thread_name(|i| format!("fusenav-network-{i}"))
        .build()
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameStatus {
    /// Both sensors were read.
    Ok,
    /// One sensor was missing, empty or unreadable: the other carried the frame.
    Degraded,
    /// Neither sensor could be used: no decision, the temporal state holds.
    Skipped,
    /// Real-time mode: the frame came while the pipeline was busy.
    Dropped,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StageLatency {
    pub read_ms: f64,
    pub preprocess_ms: f64,
    pub model_ms: f64,
    /// From the start of the frame's read to its decision.
    pub total_ms: f64,
}

/// One line of the runtime's output.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameOutput {
    pub index: usize,
    pub stamp_secs: f64,
    pub status: FrameStatus,
    /// What was wrong with this frame's input, each naming the file.
    pub faults: Vec<String>,
    pub decision: Option<Decision>,
    /// The integrated ego pose `velo_0_from_velo_t`, row-major 3x4.
    pub pose: [f64; 12],
    pub latency: StageLatency,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct RunSummary {
    pub frames: usize,
    pub ok: usize,
    pub degraded: usize,
    pub skipped: usize,
    pub dropped: usize,
    pub faults: usize,
    /// Frames whose timestamp was not after the previous one's, or (real-time
    /// mode) too far past it to wait for.
    pub time_faults: usize,
    /// Frames that ran with less than the full history (the start of the
    /// sequence, or all of a sequence shorter than one window).
    pub partial_history_frames: usize,
    pub wall_secs: f64,
    /// 1000 / median interval between decisions, after the warm-up; None
    /// when no two decisions came after it (a sequence too short to measure).
    pub fps: Option<f64>,
    pub read: Percentiles,
    pub preprocess: Percentiles,
    pub model: Percentiles,
    pub total: Percentiles,
    #[serde(skip)]
    pub trajectory: Vec<Pose>,
}

/// What the network's side needs of a frame it did not read. The decoded
/// image and scan (3 MB a frame) stay on the sensor thread and are freed by
/// the thread that allocated them: handed over, they cost the allocator
/// fresh pages.
struct ReadFrame {
    index: usize,
    stamp_secs: f64,
    both_present: bool,
    faults: Vec<String>,
    started: Instant,
    read_ms: f64,
    /// Real-time mode: the frame's due time could not be waited for.
    pacing_fault: bool,
    /// Frames dropped (real-time mode) since the previous message.
    dropped_before: Vec<DroppedFrame>,
}

/// A frame dropped in real-time mode, with its pacing fault if it had one.
type DroppedFrame = (usize, f64, Option<String>);

enum Prepared<I> {
    Frame {
        read: ReadFrame,
        input: Option<I>,
        preprocess_ms: f64,
    },
    End {
        dropped_before: Vec<DroppedFrame>,
    },
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("writing the output: {0}")]
    Sink(#[from] std::io::Error),
    #[error("a pipeline thread stopped: {0}")]
    Thread(String),
    #[error("starting the network's threads: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// Reads one frame, turning every problem into a fault that names the file.
pub fn read_frame(sequence: &Sequence, index: usize) -> (FrameData, Vec<String>) {
    let files = &sequence.frames[index];
    let mut faults = Vec::new();
    let image = match sequence.read_image(index) {
        Ok(Observation::Missing) => {
            faults.push(format!("{}: missing image", files.image.display()));
            Observation::Missing
        }
        Ok(image) => image,
        Err(e) => {
            faults.push(e.to_string());
            Observation::Missing
        }
    };
    let scan = match sequence.read_scan(index) {
        Ok(Observation::Missing) => {
            faults.push(format!("{}: missing scan", files.scan.display()));
            Observation::Missing
        }
        Ok(Observation::Empty) => {
            faults.push(format!("{}: empty scan", files.scan.display()));
            Observation::Empty
        }
        Ok(scan) => scan,
        Err(e) => {
            faults.push(e.to_string());
            Observation::Missing
        }
    };
    let projection = colour_projection(sequence, index).unwrap_or_else(|e| {
        faults.push(e.to_string());
        None
    });
    let frame = FrameData {
        index,
        stamp_secs: sequence.times.secs[index],
        image,
        scan,
        projection,
    };
    (frame, faults)
}

/// The longest step forward of the clock that real-time pacing waits for:
/// KITTI's frames come 0.1 s apart, so a timestamp a minute past the
/// previous frame's is a broken clock, and waiting for it would stall the
/// stream (a stamp of 1e18 s would wait for 30 billion years).
pub const MAX_PACED_STEP_SECS: f64 = 60.0;

/// The instant `secs` after `start`, if the clock can represent it (a
/// finite but huge stamp, 1e19 s, cannot).
fn due_at(start: Instant, secs: f64) -> Option<Instant> {
    Duration::try_from_secs_f64(secs)
        .ok()
        .and_then(|d| start.checked_add(d))
}

/// Reads and preprocesses every frame in order and hands it on; in real-time
/// mode frames wait for their timestamps and one that finds the queue full
/// is dropped (after its preprocessing, which keeps the motion prior's
/// previous scan current). A timestamp the clock cannot reach (or more than
/// [`MAX_PACED_STEP_SECS`] ahead) is a fault of its frame, read at once,
/// and does not move the clock.
fn sensors<P: Preprocess>(
    sequence: &Sequence,
    prep: &mut P,
    options: &RunOptions,
    out: SyncSender<Prepared<P::Input>>,
) {
    let start = Instant::now();
    let first_stamp = sequence.times.secs.first().copied().unwrap_or(0.0);
    let mut due_secs: f64 = 0.0;
    let mut dropped = Vec::new();
    for index in 0..sequence.len() {
        let stamp = sequence.times.secs[index];
        let mut pacing_fault = None;
        if options.realtime {
            // Out-of-order stamps never move the clock back.
            let wanted = stamp - first_stamp;
            if wanted > due_secs {
                let step = wanted - due_secs;
                match due_at(start, wanted).filter(|_| step <= MAX_PACED_STEP_SECS) {
                    Some(_) => due_secs = wanted,
                    None => {
                        pacing_fault = Some(format!(
                            "frame {index}: timestamp {stamp:e} s is {step:e} s past the previous frame's; \
                             real-time pacing cannot wait for it (at most {MAX_PACED_STEP_SECS} s), read at once"
                        ))
                    }
                }
            }
            if let Some(wait) =
                due_at(start, due_secs).and_then(|due| due.checked_duration_since(Instant::now()))
            {
                std::thread::sleep(wait);
            }
        }
        let started = Instant::now();
        let (frame, mut faults) = read_frame(sequence, index);
        faults.extend(pacing_fault.clone());
        let read_ms = ms(started);
        let prepared_at = Instant::now();
        let present = [
            frame.image.present().is_some(),
            frame.scan.present().is_some(),
        ];
        let input = if present.contains(&true) {
            prep.prepare(&frame)
                .map_err(|e| faults.push(format!("frame {index}: {e}")))
                .ok()
        } else {
            None
        };
        let message = Prepared::Frame {
            read: ReadFrame {
                index,
                stamp_secs: frame.stamp_secs,
                both_present: present == [true, true],
                faults,
                started,
                read_ms,
                pacing_fault: pacing_fault.is_some(),
                dropped_before: std::mem::take(&mut dropped),
            },
            input,
            preprocess_ms: ms(prepared_at),
        };
        if options.realtime {
            match out.try_send(message) {
                Ok(()) => {}
                Err(TrySendError::Full(Prepared::Frame { read, .. })) => {
                    dropped = read.dropped_before;
                    dropped.push((index, stamp, pacing_fault));
                }
                Err(_) => return,
            }
        } else if out.send(message).is_err() {
            return;
        }
    }
    let _ = out.send(Prepared::End {
        dropped_before: dropped,
    });
}

fn rows(pose: &Pose) -> [f64; 12] {
    fusenav_core::se3::pose_to_rows(pose)
}

/// Streams `sequence` through `policy`, calling `sink` with every frame's
/// output in frame order. Faults in the input never stop the run; an error
/// of the sink does.
pub fn run<P, Q>(
    sequence: &Sequence,
    prep: &mut P,
    policy: &mut Q,
    options: &RunOptions,
    sink: &mut dyn FnMut(&FrameOutput) -> std::io::Result<()>,
) -> Result<RunSummary, RunError>
where
    P: Preprocess,
    Q: Policy<Input = P::Input> + Send,
{
    let pool = network_pool(options.network_threads)?;
    let (prep_tx, prep_rx) = sync_channel(options.queue_depth.max(1));
    let started = Instant::now();
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .name("fusenav-sensors".into())
            .spawn_scoped(scope, || sensors(sequence, prep, options, prep_tx))
            .map_err(|e| RunError::Thread(format!("starting the sensor thread: {e}")))?;
        let mut driver = Driver::new(sequence, options);
        let result = loop {
            match prep_rx.recv() {
                Ok(Prepared::Frame {
                    read,
                    input,
                    preprocess_ms,
                }) => {
                    if let Err(e) = driver.frame(read, input, preprocess_ms, &pool, policy, sink) {
                        break Err(RunError::Sink(e));
                    }
                }
                Ok(Prepared::End { dropped_before }) => {
                    break driver
                        .dropped(&dropped_before, sink)
                        .map_err(RunError::Sink);
                }
                Err(_) => break Err(RunError::Thread("the sensor thread ended early".into())),
            }
        };
        // Let the sensor thread end: a dropped receiver unblocks its sends.
        drop(prep_rx);
        result.map(|()| driver.finish(started))
    })
}

/// The calling thread's side: decisions, the integrated pose, statistics.
struct Driver {
    pose: Pose,
    last_motion: Pose,
    summary: RunSummary,
    non_increasing: Vec<usize>,
    history: usize,
    warmup: usize,
    decided_at: Vec<Instant>,
    stage_times: [Vec<f64>; 4],
}

impl Driver {
    fn new(sequence: &Sequence, options: &RunOptions) -> Self {
        Self {
            pose: Pose::identity(),
            last_motion: Pose::identity(),
            summary: RunSummary {
                time_faults: sequence.times.non_increasing.len(),
                ..RunSummary::default()
            },
            non_increasing: sequence.times.non_increasing.clone(),
            history: options.history,
            warmup: options.warmup_frames,
            decided_at: Vec::new(),
            stage_times: Default::default(),
        }
    }

    fn dropped(
        &mut self,
        frames: &[DroppedFrame],
        sink: &mut dyn FnMut(&FrameOutput) -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        for (index, stamp_secs, pacing_fault) in frames {
            self.advance(&self.last_motion.clone());
            self.summary.dropped += 1;
            self.summary.frames += 1;
            let faults: Vec<String> = pacing_fault.iter().cloned().collect();
            self.summary.faults += faults.len();
            self.summary.time_faults += faults.len();
            sink(&FrameOutput {
                index: *index,
                stamp_secs: *stamp_secs,
                status: FrameStatus::Dropped,
                faults,
                decision: None,
                pose: rows(&self.pose),
                latency: StageLatency::default(),
            })?;
        }
        Ok(())
    }

    fn advance(&mut self, motion: &Pose) {
        self.pose *= motion;
        self.summary.trajectory.push(self.pose);
    }

    fn frame<I: Send>(
        &mut self,
        mut read: ReadFrame,
        input: Option<I>,
        preprocess_ms: f64,
        pool: &rayon::ThreadPool,
        policy: &mut (impl Policy<Input = I> + Send),
        sink: &mut dyn FnMut(&FrameOutput) -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        self.dropped(&std::mem::take(&mut read.dropped_before), sink)?;
        let index = read.index;
        if self.non_increasing.contains(&index) {
            read.faults.push(format!(
                "frame {index}: timestamp is not after the previous frame's"
            ));
        }
        let model_started = Instant::now();
        // On a worker of the network's pool: the backend's parallel loops
        // then start there, not by waking a pool from this thread.
        let decision = match input.map(|input| pool.install(|| policy.step(input))) {
            Some(Ok(decision)) => Some(decision),
            Some(Err(e)) => {
                read.faults.push(format!("frame {index}: {e}"));
                None
            }
            None => None,
        };
        let model_ms = ms(model_started);
        let status = match &decision {
            None => FrameStatus::Skipped,
            Some(_) if read.both_present => FrameStatus::Ok,
            Some(_) => FrameStatus::Degraded,
        };
        // The first frame has no motion before it; a skipped frame keeps the last.
        let motion = match &decision {
            Some(d) if self.summary.frames > 0 => pose_from_relative_vector(&d.relative_pose),
            Some(_) => Pose::identity(),
            None => self.last_motion,
        };
        if self.summary.frames == 0 {
            self.summary.trajectory.push(self.pose);
        } else {
            self.advance(&motion);
        }
        self.last_motion = motion;
        let latency = StageLatency {
            read_ms: read.read_ms,
            preprocess_ms,
            model_ms,
            total_ms: ms(read.started),
        };
        let s = &mut self.summary;
        s.frames += 1;
        s.faults += read.faults.len();
        s.time_faults += usize::from(read.pacing_fault);
        s.partial_history_frames += usize::from(index + 1 < self.history);
        match status {
            FrameStatus::Ok => s.ok += 1,
            FrameStatus::Degraded => s.degraded += 1,
            _ => s.skipped += 1,
        }
        if decision.is_some() {
            self.decided_at.push(Instant::now());
            if self.decided_at.len() > self.warmup {
                for (times, v) in self.stage_times.iter_mut().zip([
                    latency.read_ms,
                    latency.preprocess_ms,
                    latency.model_ms,
                    latency.total_ms,
                ]) {
                    times.push(v);
                }
            }
        }
        sink(&FrameOutput {
            index,
            stamp_secs: read.stamp_secs,
            status,
            faults: read.faults,
            decision,
            pose: rows(&self.pose),
            latency,
        })
    }

    fn finish(mut self, started: Instant) -> RunSummary {
        let intervals: Vec<f64> = self
            .decided_at
            .windows(2)
            .skip(self.warmup)
            .map(|w| (w[1] - w[0]).as_secs_f64() * 1e3)
            .collect();
        let median = percentiles(&intervals).p50_ms;
        let s = &mut self.summary;
        s.wall_secs = started.elapsed().as_secs_f64();
        s.fps = (median > 0.0).then(|| 1e3 / median);
        let [read, preprocess, model, total] = self.stage_times.map(|t| percentiles(&t));
        (s.read, s.preprocess, s.model, s.total) = (read, preprocess, model, total);
        self.summary
    }
}
