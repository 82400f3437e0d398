//! The fusion network: image and point branches, cross-modal fusion, the
//! temporal module and the decision head, wired as in the paper's Fig. 1.
//! The fused features reach the head both directly (the fast path) and
//! through the temporal module.

use std::collections::hash_map::Entry;
use std::collections::HashMap;

use burn::prelude::*;

use crate::batch::{index_tensor, FrameTensors, NavBatch};
use crate::config::{motions_read, FusionNetConfig};
use crate::error::ModelError;
use crate::fusion::{BranchDims, CrossModalFusion, FusedFrame};
use crate::head::DecisionHead;
use crate::image_branch::{ImageBranch, ImageFeatures};
use crate::light_head::LightHead;
use crate::output::{NavModel, NavOutput};
use crate::point_branch::{PointBranch, PointFeatures};
use crate::prior::{PriorTensors, WaypointBase};
use crate::temporal::{TemporalModule, TemporalState};

#[derive(Module, Debug)]
pub struct FusionNet {
    pub image: Option<ImageBranch>,
    pub points: Option<PointBranch>,
    pub fusion: CrossModalFusion,
    pub temporal: Option<TemporalModule>,
    pub head: DecisionHead,
    pub light: Option<LightHead>,
}

/// The streaming state of a [`FusionNet`] (default before the first frame).
#[derive(Clone, Debug, Default)]
pub struct StreamState {
    temporal: TemporalState,
}

impl FusionNetConfig {
    pub fn init(&self, device: &Device) -> Result<FusionNet, ModelError> {
        self.validate()?;
        let dims = BranchDims {
            image: self.camera.then_some(self.image.feature_dim),
            points: self
                .lidar
                .then(|| (self.points.widths[0][1], self.points.output_dim())),
        };
        let dim = self.fusion.dim;
        Ok(FusionNet {
            image: self.camera.then(|| self.image.init(device)),
            points: self.lidar.then(|| self.points.init(device)),
            fusion: self.fusion.init(dims, device),
            temporal: self
                .temporal_module
                .then(|| self.temporal.init(dim, device)),
            head: self.head.init(
                dim,
                self.temporal_module.then_some(dim),
                self.uses_motion_prior()
                    .then(|| motions_read(self.motion_history)),
                WaypointBase::from_flags(self.accelerated_base, self.goal_arc_base),
                device,
            ),
            light: self.init_light_head(device),
        })
    }

    /// The light head of [`FusionNetConfig::light_head`], if it has one.
    pub fn init_light_head(&self, device: &Device) -> Option<LightHead> {
        self.light_head
            .as_ref()
            .map(|l| l.init(self.image.feature_dim, self.fusion.dim, device))
    }
}

impl FusionNet {
    /// # Shapes
    /// `images [F, 3, 128, 416]` -> image features of `F` frames
    pub fn encode_image(&self, frames: &FrameTensors) -> Option<ImageFeatures> {
        self.image
            .as_ref()
            .map(|b| b.forward(frames.images.clone()))
    }

    /// # Shapes
    /// points and levels of `F` frames -> point features of `F` frames
    pub fn encode_points(&self, frames: &FrameTensors) -> Option<PointFeatures> {
        self.points.as_ref().map(|b| b.forward(frames))
    }

    /// Both branches and the fusion, frame by frame.
    ///
    /// # Shapes
    /// `F` frames -> [`FusedFrame`] of `F` frames
    pub fn encode(&self, frames: &FrameTensors) -> FusedFrame {
        encode_with(
            self.image.as_ref(),
            self.points.as_ref(),
            &self.fusion,
            self.light.as_ref(),
            frames,
        )
    }

    /// The reliability scorers' logits and the sensors' presence at each
    /// sample's current frame, the branches run in validation mode (their
    /// batch norms on the running statistics, no graph): the scorers'
    /// parameters are the only ones the logits depend on, a calibration's
    /// step costs the branches' inference alone. None without scorers.
    ///
    /// # Shapes
    /// `B` samples -> (`[B, 2]` camera, LiDAR logits, `[B, 2]` presence)
    pub fn current_reliability_logits(&self, batch: &NavBatch) -> Option<(Tensor<2>, Tensor<2>)> {
        let scorers = self.fusion.reliability()?;
        let frames = batch.step(batch.steps - 1);
        let image = self.image.as_ref()?.valid().forward(frames.images.clone());
        let points = self.points.as_ref()?.valid().forward(&frames);
        let constant = |t: Tensor<2>| t.without_autodiff().autodiff();
        let logits = scorers.logits(&frames, constant(image.global), constant(points.global));
        let presence = Tensor::stack::<2>(vec![frames.image_present, frames.lidar_present], 1);
        Some((logits, presence))
    }

    /// [`FusionNet::encode`] without recording gradients (layers keep their
    /// training behaviour). Call it after a tracked `encode`: that forward
    /// initialises burn's lazy parameters, which `no_grad` on a clone would
    /// otherwise switch off in the original too.
    fn encode_without_grad(&self, frames: &FrameTensors) -> FusedFrame {
        let image = self.image.clone().map(Module::no_grad);
        let points = self.points.clone().map(Module::no_grad);
        let fusion = self.fusion.clone().no_grad();
        let light = self.light.clone().map(Module::no_grad);
        encode_with(
            image.as_ref(),
            points.as_ref(),
            &fusion,
            light.as_ref(),
            frames,
        )
    }

    /// The global features and BEV maps of the history steps `steps` of
    /// every sample (sample-major), without gradients. A history frame that
    /// is another sample's current frame (consecutive samples sharing
    /// frames, [`NavBatch::sharing_frames`]) takes that encoding, detached;
    /// the others are encoded once each.
    fn encode_history(
        &self,
        batch: &NavBatch,
        current: &FusedFrame,
        current_rows: &[usize],
        steps: std::ops::Range<usize>,
    ) -> (Tensor<2>, Tensor<4>) {
        let device = batch.goal.device();
        let rows = batch.rows_of(steps);
        // Position of each needed frame in [current frames, the others].
        let mut at: HashMap<usize, usize> = current_rows
            .iter()
            .enumerate()
            .map(|(i, &row)| (row, i))
            .collect();
        let mut others = Vec::new();
        for &row in &rows {
            if let Entry::Vacant(slot) = at.entry(row) {
                slot.insert(current_rows.len() + others.len());
                others.push(row);
            }
        }
        if others.len() == rows.len() {
            let history =
                self.encode_without_grad(&batch.frames.select(index_tensor(&rows, &device)));
            return (history.global, history.bev);
        }
        let mut global = vec![current.global.clone().detach()];
        let mut bev = vec![current.bev.clone().detach()];
        if !others.is_empty() {
            let encoded =
                self.encode_without_grad(&batch.frames.select(index_tensor(&others, &device)));
            global.push(encoded.global);
            bev.push(encoded.bev);
        }
        let pick: Vec<usize> = rows.iter().map(|row| at[row]).collect();
        let pick = index_tensor(&pick, &device);
        (
            Tensor::cat(global, 0).select(0, pick.clone()),
            Tensor::cat(bev, 0).select(0, pick),
        )
    }

    /// The batched form: predictions for the last frame of each sample, from
    /// its window of `T` frames (the last `temporal.steps` of them are used;
    /// without the temporal module, the last frame only).
    ///
    /// # Shapes
    /// `B` samples of `T` frames -> [`NavOutput`] of `B`
    pub fn forward(&self, batch: &NavBatch) -> NavOutput {
        let (b, t) = (batch.batch, batch.steps);
        let Some(temporal) = &self.temporal else {
            let fused = self.encode(&batch.step(t - 1));
            let head = self.head.forward(
                fused.global.clone(),
                None,
                batch.goal.clone(),
                &batch.prior,
                fused.bev.clone(),
            );
            return NavOutput::of_frame(head, fused);
        };
        let window = t.min(temporal.steps);
        // History frames are encoded without gradients: the encoders learn
        // from the current frame, the temporal module from all of them, and
        // a training step costs less than half of backpropagating through
        // every frame.
        let current_rows = batch.rows_of(t - 1..t);
        let current = self.encode(&batch.step(t - 1));
        let history = (window > 1)
            .then(|| self.encode_history(batch, &current, &current_rows, t - window..t - 1));
        let [_, d] = current.global.dims();
        let current_tokens = temporal.tokens(current.bev.clone());
        let [_, n, _] = current_tokens.dims();
        let mut globals = Vec::with_capacity(2);
        let mut tokens = Vec::with_capacity(2);
        if let Some((global, bev)) = history {
            globals.push(global.reshape([b, window - 1, d]));
            tokens.push(temporal.tokens(bev).reshape([b, window - 1, n, d]));
        }
        globals.push(current.global.clone().reshape([b, 1, d]));
        tokens.push(current_tokens.reshape([b, 1, n, d]));
        let context = temporal.forward(Tensor::cat(globals, 1), Tensor::cat(tokens, 1));
        let head = self.head.forward(
            current.global.clone(),
            Some(context),
            batch.goal.clone(),
            &batch.prior,
            current.bev.clone(),
        );
        NavOutput::of_frame(head, current)
    }

    /// The streaming form: one new frame per sample, the last frames'
    /// features carried over. At every frame it gives what
    /// [`FusionNet::forward`] gives on the window of the last `T` frames.
    ///
    /// # Shapes
    /// `frames` of `B` samples (one each), `goal [B, 2]`, `prior` of `B` ->
    /// [`NavOutput`] of `B`
    pub fn step(
        &self,
        frames: &FrameTensors,
        goal: Tensor<2>,
        prior: &PriorTensors,
        state: StreamState,
    ) -> (NavOutput, StreamState) {
        let fused = self.encode(frames);
        let (context, temporal) = match &self.temporal {
            Some(module) => {
                let tokens = module.tokens(fused.bev.clone());
                let (context, next) = module.step(fused.global.clone(), tokens, state.temporal);
                (Some(context), next)
            }
            None => (None, TemporalState::default()),
        };
        let head = self.head.forward(
            fused.global.clone(),
            context,
            goal,
            prior,
            fused.bev.clone(),
        );
        (NavOutput::of_frame(head, fused), StreamState { temporal })
    }
}

/// Both branches and the fusion of `frames`, and what the light head
/// reads in them added to the fused features.
fn encode_with(
    image: Option<&ImageBranch>,
    points: Option<&PointBranch>,
    fusion: &CrossModalFusion,
    light: Option<&LightHead>,
    frames: &FrameTensors,
) -> FusedFrame {
    let image = image.map(|b| b.forward(frames.images.clone()));
    let points = points.map(|b| b.forward(frames));
    let fused = fusion.forward(image.as_ref(), points.as_ref(), frames);
    match (light, image) {
        (Some(head), Some(image)) => {
            let [f, _] = fused.reliability.dims();
            let camera_score = fused.reliability.clone().slice([0..f, 0..1]).reshape([f]);
            let reading = head.forward(&image.levels, camera_score);
            FusedFrame {
                global: fused.global + reading.embedding,
                light_logits: Some(reading.logits),
                ..fused
            }
        }
        _ => fused,
    }
}

impl NavModel for FusionNet {
    fn predict(&self, batch: &NavBatch) -> NavOutput {
        self.forward(batch)
    }
}
