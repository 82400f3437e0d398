//! The whole run: every sequence of a config, frame by frame, with progress
//! reports that may stop it; a later run resumes where it stopped.

use std::ops::ControlFlow;
use std::path::Path;
use std::sync::mpsc::{channel, sync_channel};
use std::time::Instant;

use crate::config::SynthConfig;
use crate::error::{Result, SynthError};
use crate::sequence::{FrameOutput, SequenceRenderer};
use crate::writer::SequenceWriter;

/// Reported after each frame, written or found done.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress<'a> {
    pub sequence: &'a str,
    pub frame: usize,
    pub frames_in_sequence: usize,
    /// Frames done over the whole run, and of how many.
    pub done: usize,
    pub total: usize,
    /// True when the frame was already on disk from an earlier run.
    pub resumed: bool,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Summary {
    pub sequences: usize,
    pub frames_written: usize,
    pub frames_resumed: usize,
    /// Bytes of the frame files written by this run.
    pub bytes_written: u64,
    pub seconds: f64,
}

impl Summary {
    pub fn frames_per_second(&self) -> f64 {
        self.frames_written as f64 / self.seconds.max(1e-9)
    }
}

/// Generates every sequence of `config` under `out_root` (`sequences/`,
/// `poses/`). `progress` sees each frame once its files are complete;
/// returning `Break` stops the run with [`SynthError::Interrupted`] once the
/// frames already rendered are written (at most two more).
///
/// Writing runs on a thread of its own, one frame behind the rendering:
/// the atomic writes wait on the disk (fsync), and the cores should not.
pub fn generate(
    config: &SynthConfig,
    out_root: &Path,
    progress: &mut dyn FnMut(Progress) -> ControlFlow<()>,
) -> Result<Summary> {
    config.validate().map_err(|what| SynthError::Config {
        path: out_root.join("(config)"),
        what,
    })?;
    let started = Instant::now();
    let mut tally = Tally {
        summary: Summary::default(),
        done: 0,
        total: config.total_frames(),
        progress,
    };
    for sequence in &config.sequences {
        let renderer = SequenceRenderer::new(config, sequence)?;
        let records: Vec<_> = (0..renderer.len())
            .map(|i| renderer.record(i, &renderer.scene(i)))
            .collect();
        let writer = SequenceWriter::open(out_root, &renderer, &records)?;
        if generate_sequence(&renderer, &writer, &mut tally)?.is_break() {
            return Err(SynthError::Interrupted {
                frames_done: tally.done,
            });
        }
        tally.summary.sequences += 1;
    }
    tally.summary.seconds = started.elapsed().as_secs_f64();
    Ok(tally.summary)
}

/// Counts frames and passes each to the caller's progress callback.
struct Tally<'p> {
    summary: Summary,
    done: usize,
    total: usize,
    progress: &'p mut dyn FnMut(Progress) -> ControlFlow<()>,
}

impl Tally<'_> {
    /// `bytes` is `None` for a frame found done on disk.
    fn frame(
        &mut self,
        sequence: &SequenceRenderer,
        index: usize,
        bytes: Option<u64>,
    ) -> ControlFlow<()> {
        match bytes {
            Some(bytes) => {
                self.summary.frames_written += 1;
                self.summary.bytes_written += bytes;
            }
            None => self.summary.frames_resumed += 1,
        }
        self.done += 1;
        (self.progress)(Progress {
            sequence: &sequence.sequence.id,
            frame: index,
            frames_in_sequence: sequence.len(),
            done: self.done,
            total: self.total,
            resumed: bytes.is_none(),
        })
    }
}

fn generate_sequence(
    renderer: &SequenceRenderer,
    writer: &SequenceWriter,
    tally: &mut Tally,
) -> Result<ControlFlow<()>> {
    std::thread::scope(|scope| {
        let (to_writer, frames) = sync_channel::<(usize, FrameOutput)>(1);
        let (to_main, written) = channel::<(usize, Result<u64>)>();
        scope.spawn(move || {
            for (index, frame) in frames {
                if to_main
                    .send((index, writer.write_frame(index, &frame)))
                    .is_err()
                {
                    break;
                }
            }
        });
        let mut in_flight = 0;
        for index in 0..renderer.len() {
            if writer.frame_done(index) {
                // Keep the reports in frame order: finish what is being written first.
                while in_flight > 0 {
                    let (i, result) = written.recv().map_err(|_| writer_gone(renderer))?;
                    in_flight -= 1;
                    if tally.frame(renderer, i, Some(result?)).is_break() {
                        return Ok(ControlFlow::Break(()));
                    }
                }
                if tally.frame(renderer, index, None).is_break() {
                    return Ok(ControlFlow::Break(()));
                }
                continue;
            }
            to_writer
                .send((index, renderer.frame(index)))
                .map_err(|_| writer_gone(renderer))?;
            in_flight += 1;
            while let Ok((i, result)) = written.try_recv() {
                in_flight -= 1;
                if tally.frame(renderer, i, Some(result?)).is_break() {
                    return Ok(ControlFlow::Break(()));
                }
            }
        }
        drop(to_writer);
        for (i, result) in written {
            if tally.frame(renderer, i, Some(result?)).is_break() {
                return Ok(ControlFlow::Break(()));
            }
        }
        Ok(ControlFlow::Continue(()))
    })
}

fn writer_gone(renderer: &SequenceRenderer) -> SynthError {
    SynthError::sequence(
        &renderer.sequence.id,
        "the writer thread stopped unexpectedly",
    )
}
