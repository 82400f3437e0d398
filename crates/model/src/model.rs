//! The fusion network: image and point branches, cross-modal fusion, the
//! temporal module and the decision head, wired as in the paper's Fig. 1.
//! The fused features reach the head both directly (the fast path) and
//! through the temporal module.

use burn::prelude::*;

use crate::batch::{FrameTensors, NavBatch, PriorTensors};
use crate::config::FusionNetConfig;
use crate::error::ModelError;
use crate::fusion::{BranchDims, CrossModalFusion, FusedFrame};
use crate::head::DecisionHead;
use crate::image_branch::{ImageBranch, ImageFeatures};
use crate::output::{NavModel, NavOutput};
use crate::point_branch::{PointBranch, PointFeatures};
use crate::temporal::{TemporalModule, TemporalState};

#[derive(Module, Debug)]
pub struct FusionNet {
    pub image: Option<ImageBranch>,
    pub points: Option<PointBranch>,
    pub fusion: CrossModalFusion,
    pub temporal: Option<TemporalModule>,
    pub head: DecisionHead,
}

/// The streaming state of a [`FusionNet`] (None before the first frame).
#[derive(Clone, Debug, Default)]
pub struct StreamState {
    temporal: Option<TemporalState>,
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
                self.uses_motion_prior(),
                device,
            ),
        })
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
        let image = self.encode_image(frames);
        let points = self.encode_points(frames);
        self.fusion.forward(image.as_ref(), points.as_ref(), frames)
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
                fused.global,
                None,
                batch.goal.clone(),
                &batch.prior,
                fused.bev,
            );
            return NavOutput::new(head, fused.reliability, fused.fusion_weights);
        };
        let fused = self.encode(&batch.frames);
        let [_, d] = fused.global.dims();
        let window = t.min(temporal.steps);
        let globals = fused
            .global
            .clone()
            .reshape([b, t, d])
            .slice([0..b, t - window..t, 0..d]);
        let tokens = temporal.tokens(fused.bev.clone());
        let [_, n, _] = tokens.dims();
        let tokens = tokens
            .reshape([b, t, n, d])
            .slice([0..b, t - window..t, 0..n, 0..d]);
        let context = temporal.forward(globals, tokens);
        let last = |x: Tensor<2>| {
            let [_, c] = x.dims();
            x.reshape([b, t, c])
                .slice([0..b, t - 1..t, 0..c])
                .squeeze_dim(1)
        };
        let [_, _, h, w] = fused.bev.dims();
        let bev = fused
            .bev
            .reshape([b, t, d, h, w])
            .slice([0..b, t - 1..t, 0..d, 0..h, 0..w])
            .squeeze_dim(1);
        let head = self.head.forward(
            last(fused.global),
            Some(context),
            batch.goal.clone(),
            &batch.prior,
            bev,
        );
        NavOutput::new(head, last(fused.reliability), last(fused.fusion_weights))
    }

    /// The streaming form: one new frame per sample, the state carried over.
    /// On the frames of a window it gives what [`FusionNet::forward`] gives.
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
                (Some(context), Some(next))
            }
            None => (None, None),
        };
        let head = self
            .head
            .forward(fused.global, context, goal, prior, fused.bev);
        (
            NavOutput::new(head, fused.reliability, fused.fusion_weights),
            StreamState { temporal },
        )
    }
}

impl NavModel for FusionNet {
    fn predict(&self, batch: &NavBatch) -> NavOutput {
        self.forward(batch)
    }
}
