//! The batch of tensors the networks read: [`NavBatch`] stacks samples of
//! `T` frames ([`NavSample`]) into [`FrameTensors`], frame-major, and their
//! motion priors into [`PriorTensors`].

use burn::prelude::*;
use fusenav_core::nav::BEV;
use fusenav_points::{
    BEV_HISTOGRAM_CHANNELS, GEOMETRY_FEATURES, IMAGE_QUALITY_FEATURES, LIDAR_QUALITY_FEATURES,
    POINT_FEATURES,
};

use crate::error::ModelError;
use crate::input::{FrameInput, NavSample, IMAGE_HEIGHT, IMAGE_WIDTH};
use crate::prior::{Motions, PriorTensors};

/// One set-abstraction level of every frame.
#[derive(Clone, Debug)]
pub struct LevelTensors {
    /// `[F, M * K]` indices into the previous level's `[F, P]` set, per frame.
    pub neighbour_index: Tensor<2, Int>,
    /// `[F, M, K]` 1 for a real neighbour.
    pub neighbour_mask: Tensor<3>,
    /// `[F, M, K, GEOMETRY_FEATURES]`.
    pub geometry: Tensor<4>,
    /// `[F, M, 3]` ego metres.
    pub centre_xyz: Tensor<3>,
    /// `[F, M]`.
    pub centre_mask: Tensor<2>,
}

/// The tensors of `F` frames; in a [`NavBatch`], its `rows` say which
/// frame is step `t` of sample `b`.
#[derive(Clone, Debug)]
pub struct FrameTensors {
    /// `[F, 3, 128, 416]` normalised.
    pub images: Tensor<4>,
    /// `[F]` 1 when the frame has an image.
    pub image_present: Tensor<1>,
    /// `[F, IMAGE_QUALITY_FEATURES]`.
    pub image_quality: Tensor<2>,
    /// `[F, 3, 4]` of the resized image.
    pub pixel_from_velo: Tensor<3>,
    /// `[F, P, POINT_FEATURES]` sampled points.
    pub points: Tensor<3>,
    /// `[F, P]`.
    pub point_mask: Tensor<2>,
    pub levels: Vec<LevelTensors>,
    /// `[F]` 1 when the scan has points in range.
    pub lidar_present: Tensor<1>,
    /// `[F, LIDAR_QUALITY_FEATURES]`.
    pub lidar_quality: Tensor<2>,
    /// `[F, 2, 64, 64]`, for the TransFuser-style peer.
    pub bev_histogram: Tensor<4>,
}

/// A batch of `B` samples of `T` frames each.
#[derive(Clone, Debug)]
pub struct NavBatch {
    /// The distinct frames of the batch; `rows` says which each sample reads.
    pub frames: FrameTensors,
    /// `[B * T]`: the row of `frames` that is step `t` of sample `b`, at
    /// `b * T + t`.
    pub rows: Vec<usize>,
    pub batch: usize,
    pub steps: usize,
    /// `[B, 2]` ego metres.
    pub goal: Tensor<2>,
    pub prior: PriorTensors,
}

impl NavBatch {
    /// Stacks samples that all have the same number of frames and the same
    /// preprocessing sizes.
    pub fn from_samples(samples: &[NavSample], device: &Device) -> Result<Self, ModelError> {
        Self::sharing_frames(samples, &vec![false; samples.len()], device)
    }

    /// [`NavBatch::from_samples`], where a sample whose `follows` is true
    /// is the one before it one frame later, its first `T - 1` frames that
    /// sample's last (consecutive samples of a drive, augmented alike): they
    /// are stacked once, and a network encodes them once. The flag of the
    /// first sample is ignored.
    pub fn sharing_frames(
        samples: &[NavSample],
        follows: &[bool],
        device: &Device,
    ) -> Result<Self, ModelError> {
        let steps = samples
            .first()
            .map(|s| s.frames.len())
            .ok_or(ModelError::EmptyBatch)?;
        if steps == 0 || samples.iter().any(|s| s.frames.len() != steps) {
            return Err(ModelError::RaggedSteps);
        }
        let mut frames: Vec<&FrameInput> = Vec::with_capacity(samples.len() * steps);
        let mut rows = Vec::with_capacity(samples.len() * steps);
        for (b, sample) in samples.iter().enumerate() {
            if b > 0 && follows.get(b).copied().unwrap_or(false) {
                rows.extend_from_within(rows.len() - steps + 1..);
                rows.push(frames.len());
                frames.push(&sample.frames[steps - 1]);
            } else {
                rows.extend(frames.len()..frames.len() + steps);
                frames.extend(&sample.frames);
            }
        }
        let goals: Vec<[f32; 2]> = samples.iter().map(|s| s.goal).collect();
        let goal: Vec<f32> = goals.iter().flatten().copied().collect();
        let motions: Vec<Motions> = samples.iter().map(|s| s.motions).collect();
        Ok(Self {
            frames: FrameTensors::from_frames(&frames, device)?,
            rows,
            batch: samples.len(),
            steps,
            goal: Tensor::from_data(TensorData::new(goal, [samples.len(), 2]), device),
            prior: PriorTensors::new(&motions, &goals, device),
        })
    }

    /// The rows of steps `steps` of every sample, sample-major.
    pub fn rows_of(&self, steps: std::ops::Range<usize>) -> Vec<usize> {
        (0..self.batch)
            .flat_map(|b| steps.clone().map(move |t| self.rows[b * self.steps + t]))
            .collect()
    }

    /// The frames of step `t` of every sample.
    pub fn step(&self, t: usize) -> FrameTensors {
        self.window(t..t + 1)
    }

    /// The frames of steps `steps` of every sample, sample-major.
    pub fn window(&self, steps: std::ops::Range<usize>) -> FrameTensors {
        self.frames
            .select(index_tensor(&self.rows_of(steps), &self.goal.device()))
    }
}

/// Rows as an index tensor.
pub fn index_tensor(rows: &[usize], device: &Device) -> Tensor<1, Int> {
    let rows: Vec<i64> = rows.iter().map(|&r| r as i64).collect();
    let count = rows.len();
    Tensor::from_data(TensorData::new(rows, [count]), device)
}

impl FrameTensors {
    pub fn from_frames(frames: &[&FrameInput], device: &Device) -> Result<Self, ModelError> {
        let first = frames.first().ok_or(ModelError::EmptyBatch)?;
        let f = frames.len();
        let p = first.points.valid.len();
        let shapes: Vec<(usize, usize)> = first
            .points
            .levels
            .iter()
            .map(|l| (l.centre_valid.len(), l.neighbours.k))
            .collect();
        for frame in frames {
            let other: Vec<(usize, usize)> = frame
                .points
                .levels
                .iter()
                .map(|l| (l.centre_valid.len(), l.neighbours.k))
                .collect();
            if frame.points.valid.len() != p
                || other != shapes
                || frame.image.len() != 3 * IMAGE_HEIGHT * IMAGE_WIDTH
            {
                return Err(ModelError::MixedSizes);
            }
        }
        let flags = |values: &[bool], out: &mut Vec<f32>| {
            out.extend(values.iter().map(|&v| if v { 1.0f32 } else { 0.0 }))
        };
        // Concatenates what `pick` writes for each frame.
        let gather = |pick: &dyn Fn(&FrameInput, &mut Vec<f32>)| {
            let mut out = Vec::new();
            frames.iter().for_each(|fr| pick(fr, &mut out));
            out
        };
        let levels = shapes
            .iter()
            .enumerate()
            .map(|(l, &(m, k))| {
                let index: Vec<i64> = frames
                    .iter()
                    .flat_map(|fr| {
                        fr.points.levels[l]
                            .neighbours
                            .index
                            .iter()
                            .map(|&i| i64::from(i))
                    })
                    .collect();
                LevelTensors {
                    neighbour_index: Tensor::from_data(TensorData::new(index, [f, m * k]), device),
                    neighbour_mask: floats(
                        gather(&|fr, out| flags(&fr.points.levels[l].neighbours.valid, out)),
                        [f, m, k],
                        device,
                    ),
                    geometry: floats(
                        gather(&|fr, out| out.extend_from_slice(&fr.points.levels[l].geometry)),
                        [f, m, k, GEOMETRY_FEATURES],
                        device,
                    ),
                    centre_xyz: floats(
                        gather(&|fr, out| {
                            out.extend(fr.points.levels[l].centre_xyz.iter().flatten())
                        }),
                        [f, m, 3],
                        device,
                    ),
                    centre_mask: floats(
                        gather(&|fr, out| flags(&fr.points.levels[l].centre_valid, out)),
                        [f, m],
                        device,
                    ),
                }
            })
            .collect();
        let cells = BEV.cells;
        Ok(Self {
            images: floats(
                gather(&|fr, out| out.extend_from_slice(&fr.image)),
                [f, 3, IMAGE_HEIGHT, IMAGE_WIDTH],
                device,
            ),
            image_present: floats(
                gather(&|fr, out| flags(&[fr.image_present], out)),
                [f],
                device,
            ),
            image_quality: floats(
                gather(&|fr, out| out.extend_from_slice(&fr.image_quality)),
                [f, IMAGE_QUALITY_FEATURES],
                device,
            ),
            pixel_from_velo: floats(
                gather(&|fr, out| out.extend_from_slice(&fr.pixel_from_velo)),
                [f, 3, 4],
                device,
            ),
            points: floats(
                gather(&|fr, out| out.extend_from_slice(&fr.points.features)),
                [f, p, POINT_FEATURES],
                device,
            ),
            point_mask: floats(
                gather(&|fr, out| flags(&fr.points.valid, out)),
                [f, p],
                device,
            ),
            levels,
            lidar_present: floats(
                gather(&|fr, out| flags(&[fr.lidar_present], out)),
                [f],
                device,
            ),
            lidar_quality: floats(
                gather(&|fr, out| out.extend_from_slice(&fr.points.quality.features())),
                [f, LIDAR_QUALITY_FEATURES],
                device,
            ),
            bev_histogram: floats(
                gather(&|fr, out| out.extend_from_slice(&fr.points.bev_histogram)),
                [f, BEV_HISTOGRAM_CHANNELS, cells, cells],
                device,
            ),
        })
    }

    pub fn len(&self) -> usize {
        self.images.dims()[0]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The frames at `rows`.
    pub fn select(&self, rows: Tensor<1, Int>) -> Self {
        let pick = |t: Tensor<2>| t.select(0, rows.clone());
        Self {
            images: self.images.clone().select(0, rows.clone()),
            image_present: self.image_present.clone().select(0, rows.clone()),
            image_quality: pick(self.image_quality.clone()),
            pixel_from_velo: self.pixel_from_velo.clone().select(0, rows.clone()),
            points: self.points.clone().select(0, rows.clone()),
            point_mask: pick(self.point_mask.clone()),
            levels: self
                .levels
                .iter()
                .map(|l| LevelTensors {
                    neighbour_index: l.neighbour_index.clone().select(0, rows.clone()),
                    neighbour_mask: l.neighbour_mask.clone().select(0, rows.clone()),
                    geometry: l.geometry.clone().select(0, rows.clone()),
                    centre_xyz: l.centre_xyz.clone().select(0, rows.clone()),
                    centre_mask: pick(l.centre_mask.clone()),
                })
                .collect(),
            lidar_present: self.lidar_present.clone().select(0, rows.clone()),
            lidar_quality: pick(self.lidar_quality.clone()),
            bev_histogram: self.bev_histogram.clone().select(0, rows),
        }
    }
}

fn floats<const D: usize>(values: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(values, shape), device)
}
