//! The top configuration: every module's config nested, and the switches
//! of the ablations (docs/metrics.md) and single-modality variants.

use burn::prelude::*;

use crate::error::ModelError;
use crate::fusion::{FusionConfig, SCORE_SHARPNESS};
use crate::head::HeadConfig;
use crate::image_branch::ImageBranchConfig;
use crate::light_head::LightHeadConfig;
use crate::point_branch::PointBranchConfig;
use crate::prior::MOTIONS;
use crate::temporal::TemporalConfig;

#[derive(Config, Debug)]
pub struct FusionNetConfig {
    #[config(default = "ImageBranchConfig::new()")]
    pub image: ImageBranchConfig,
    #[config(default = "PointBranchConfig::new()")]
    pub points: PointBranchConfig,
    #[config(default = "FusionConfig::new()")]
    pub fusion: FusionConfig,
    #[config(default = "TemporalConfig::new()")]
    pub temporal: TemporalConfig,
    #[config(default = "HeadConfig::new()")]
    pub head: HeadConfig,
    /// Whether the camera / LiDAR branch exists (camera-only and LiDAR-only variants).
    #[config(default = true)]
    pub camera: bool,
    #[config(default = true)]
    pub lidar: bool,
    /// Ablation (d).
    #[config(default = true)]
    pub temporal_module: bool,
    /// Whether the head reads the LiDAR motion prior (with the LiDAR branch only).
    #[config(default = true)]
    pub motion_prior: bool,
    /// How many motions the head reads (1..=[`MOTIONS`]): the prior, then
    /// the changes of motion over the frames before; None reads the prior
    /// only, as the checkpoints written before this field.
    pub motion_history: Option<usize>,
    /// Whether the waypoints build on the accelerated extrapolation of the
    /// motions ([`crate::prior::accelerated_positions`]) rather than on
    /// constant velocity; None (constant velocity) in checkpoints written
    /// before this field.
    pub accelerated_base: Option<bool>,
    /// Whether that accelerated base follows the arc to the goal point
    /// rather than the motions' turn
    /// ([`crate::prior::WaypointBase::AcceleratedOnGoalArc`]); None (no) in
    /// checkpoints written before this field.
    pub goal_arc_base: Option<bool>,
    /// The traffic-light head ([`crate::light_head`]), with the camera
    /// branch only; None in checkpoints written before it and in networks
    /// trained without it.
    pub light_head: Option<LightHeadConfig>,
}

/// The motions a network of `motion_history` reads.
pub(crate) fn motions_read(motion_history: Option<usize>) -> usize {
    motion_history.unwrap_or(1)
}

pub(crate) fn check_motion_history(motion_history: Option<usize>) -> Result<(), ModelError> {
    check_sizes(&[("motion_history", motions_read(motion_history))], MOTIONS)
}

/// The widest layer (channels, feature, hidden and feed-forward sizes, head
/// counts) a config may ask for: the shipped networks are at most 128
/// wide. A checkpoint's `config.json` asking for more is refused before
/// `init` allocates its weights (4294967296 channels had the process killed
/// for memory).
pub const MAX_WIDTH: usize = 1024;
/// The most Transformer layers and temporal steps a config may ask for.
pub const MAX_DEPTH: usize = 64;
/// The most points a config may sample (an HDL-64E scan has about 120k),
/// and the most neighbours a centre may group.
pub const MAX_POINTS: usize = 1 << 20;
pub const MAX_NEIGHBOURS: usize = 1024;

/// Checks named sizes against `1..=max`.
pub(crate) fn check_sizes(sizes: &[(&str, usize)], max: usize) -> Result<(), ModelError> {
    match sizes.iter().find(|(_, v)| !(1..=max).contains(v)) {
        Some((name, value)) => Err(ModelError::Config(format!(
            "{name} is {value}, outside 1..={max}"
        ))),
        None => Ok(()),
    }
}

/// The variants the experiments compare (docs/metrics.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Variant {
    Full,
    /// (a) the image CNN without the Transformer.
    NoTransformer,
    /// (b) fixed sampling, ego-frame offsets, max-pool.
    PlainPointNet,
    /// (c) concatenation, no reliability weighting.
    FixedFusion,
    /// (d) the current frame only.
    NoTemporal,
    CameraOnly,
    LidarOnly,
}

impl Variant {
    pub const ALL: [Variant; 7] = [
        Variant::Full,
        Variant::NoTransformer,
        Variant::PlainPointNet,
        Variant::FixedFusion,
        Variant::NoTemporal,
        Variant::CameraOnly,
        Variant::LidarOnly,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Variant::Full => "full",
            Variant::NoTransformer => "no-transformer",
            Variant::PlainPointNet => "plain-pointnet",
            Variant::FixedFusion => "fixed-fusion",
            Variant::NoTemporal => "no-temporal",
            Variant::CameraOnly => "camera-only",
            Variant::LidarOnly => "lidar-only",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.name() == name)
    }

    /// `base` with this variant's switches applied.
    pub fn apply(self, mut base: FusionNetConfig) -> FusionNetConfig {
        match self {
            Variant::Full => {}
            Variant::NoTransformer => base.image.transformer = false,
            Variant::PlainPointNet => {
                base.points.adaptive_sampling = false;
                base.points.local_frames = false;
                base.points.attention_pooling = false;
            }
            Variant::FixedFusion => base.fusion.adaptive = false,
            Variant::NoTemporal => base.temporal_module = false,
            Variant::CameraOnly => base.lidar = false,
            Variant::LidarOnly => base.camera = false,
        }
        base
    }
}

impl FusionNetConfig {
    pub fn variant(variant: Variant) -> Self {
        variant.apply(Self::new())
    }

    /// With the reliability options of every network created now; the
    /// configs of older checkpoints lack them and keep their behaviour.
    pub fn with_current_reliability(mut self) -> Self {
        self.fusion.reliability.scaled_lidar_quality = Some(true);
        self.fusion.reliability.lidar_roughness = Some(true);
        self.fusion.score_sharpness = Some(SCORE_SHARPNESS);
        self
    }

    /// The prior is LiDAR odometry: a camera-only model has none.
    pub fn uses_motion_prior(&self) -> bool {
        self.motion_prior && self.lidar
    }

    /// Checks what `init` would otherwise panic on, or allocate without
    /// bound for (a checkpoint's `config.json` is read from a file).
    pub fn validate(&self) -> Result<(), ModelError> {
        let p = &self.points;
        let (image, l) = (&self.image, &self.image.level_channels);
        let mut widths = vec![
            ("image.stem_channels", image.stem_channels),
            ("image.level_channels[0]", l[0]),
            ("image.level_channels[1]", l[1]),
            ("image.level_channels[2]", l[2]),
            ("image.feature_dim", image.feature_dim),
            ("image.transformer_heads", image.transformer_heads),
            ("image.transformer_ff", image.transformer_ff),
            ("fusion.dim", self.fusion.dim),
            ("fusion.reliability.hidden", self.fusion.reliability.hidden),
            ("temporal.hidden", self.temporal.hidden),
            ("temporal.heads", self.temporal.heads),
            ("head.hidden", self.head.hidden),
            ("head.bev_channels", self.head.bev_channels),
        ];
        widths.extend(p.widths.iter().flatten().map(|&w| ("points.widths", w)));
        widths.extend(
            self.light_head
                .as_ref()
                .map(|l| ("light_head.channels", l.channels)),
        );
        check_sizes(&widths, MAX_WIDTH)?;
        check_sizes(
            &[
                ("image.transformer_layers", image.transformer_layers.max(1)),
                ("temporal.steps", self.temporal.steps),
            ],
            MAX_DEPTH,
        )?;
        check_sizes(&[("points.budget", p.budget)], MAX_POINTS)?;
        check_sizes(&[("points.neighbours", p.neighbours)], MAX_NEIGHBOURS)?;
        // burn's Dropout takes a probability in [0, 1).
        if !(0.0..1.0).contains(&image.dropout) {
            return Err(ModelError::Config(format!(
                "image.dropout is {}, outside [0, 1)",
                image.dropout
            )));
        }
        if let Some(sharpness) = self.fusion.score_sharpness {
            if !(sharpness.is_finite() && (0.1..=10.0).contains(&sharpness)) {
                return Err(ModelError::Config(format!(
                    "fusion.score_sharpness is {sharpness}, outside [0.1, 10]"
                )));
            }
        }
        if !(self.camera || self.lidar) {
            return Err(ModelError::Config(
                "at least one of camera and lidar must be on".into(),
            ));
        }
        if self.light_head.is_some() && !self.camera {
            return Err(ModelError::Config(
                "the light head reads the camera, which is off".into(),
            ));
        }
        if p.centres.len() != p.radii_m.len()
            || p.centres.len() != p.widths.len()
            || p.centres.is_empty()
        {
            return Err(ModelError::Config(format!(
                "points: {} centre counts, {} radii and {} widths must match (at least one level)",
                p.centres.len(),
                p.radii_m.len(),
                p.widths.len()
            )));
        }
        if self.image.feature_dim % self.image.transformer_heads != 0
            || self.fusion.dim % self.temporal.heads != 0
        {
            return Err(ModelError::Config(
                "attention widths must divide by their head counts".into(),
            ));
        }
        if self.temporal.steps == 0 || self.head.bev_channels < 2 {
            return Err(ModelError::Config(
                "temporal steps and BEV channels must be positive".into(),
            ));
        }
        check_motion_history(self.motion_history)?;
        p.preprocess_config().validate()?;
        Ok(())
    }
}
