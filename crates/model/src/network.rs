//! The trained networks behind one type: the fusion network (any variant)
//! or the TransFuser-style peer, with the config that built it. Training,
//! evaluation and the runtime all load, run and save a `Network`. A
//! checkpoint folder holds `network.json` (which kind), the model's
//! `config.json` and its `model.bpk`.

use std::path::Path;

use burn::prelude::*;
use fusenav_points::PreprocessConfig;
use serde::{Deserialize, Serialize};

use crate::batch::NavBatch;
use crate::checkpoint;
use crate::config::{FusionNetConfig, Variant};
use crate::error::ModelError;
use crate::light_head::LightHeadConfig;
use crate::model::FusionNet;
use crate::output::{NavModel, NavOutput};
use crate::prior::WaypointBase;
use crate::transfuser::{TransFuser, TransFuserConfig};

pub const NETWORK_FILE: &str = "network.json";

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// The paper's fusion network (any [`Variant`]).
    Fusion,
    /// The TransFuser-style peer.
    Transfuser,
}

// One network exists at a time; boxing the larger variant would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Network {
    Fusion {
        model: FusionNet,
        config: FusionNetConfig,
        variant: Variant,
    },
    Transfuser {
        model: TransFuser,
        config: TransFuserConfig,
    },
}

/// What `network.json` says.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetworkInfo {
    pub kind: ModelKind,
    pub variant: String,
}

fn checkpoint_error(path: &Path, reason: impl ToString) -> ModelError {
    ModelError::Checkpoint {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

fn variant_named(name: &str) -> Result<Variant, ModelError> {
    Variant::from_name(name).ok_or_else(|| ModelError::UnknownVariant {
        name: name.into(),
        known: Variant::ALL
            .iter()
            .map(|v| v.name())
            .collect::<Vec<_>>()
            .join(", "),
    })
}

impl Network {
    /// A freshly initialised network; `variant` and `motion_prior` apply to
    /// the fusion network only, `motion_history` (how many motions it
    /// reads, [`crate::prior::MOTIONS`] at most) and `base` (what the
    /// waypoints build on) to both.
    pub fn new(
        kind: ModelKind,
        variant: &str,
        motion_prior: bool,
        motion_history: usize,
        base: WaypointBase,
        device: &Device,
    ) -> Result<Self, ModelError> {
        let (accelerated_base, goal_arc_base) = base.flags();
        Ok(match kind {
            ModelKind::Fusion => {
                let variant = variant_named(variant)?;
                let config = FusionNetConfig {
                    motion_prior,
                    motion_history: Some(motion_history),
                    accelerated_base: Some(accelerated_base),
                    goal_arc_base: Some(goal_arc_base),
                    ..FusionNetConfig::variant(variant)
                }
                .with_current_reliability();
                Network::Fusion {
                    model: config.init(device)?,
                    config,
                    variant,
                }
            }
            ModelKind::Transfuser => {
                let config = TransFuserConfig::new()
                    .with_motion_history(Some(motion_history))
                    .with_accelerated_base(Some(accelerated_base))
                    .with_goal_arc_base(Some(goal_arc_base));
                config.validate()?;
                Network::Transfuser {
                    model: config.init(device),
                    config,
                }
            }
        })
    }

    /// The same network with a traffic-light head ([`crate::light_head`]),
    /// freshly initialised where it had none; a network without a camera
    /// branch, or the TransFuser-style peer, cannot have one.
    pub fn with_light_head(self, device: &Device) -> Result<Self, ModelError> {
        match self {
            Network::Fusion {
                mut model,
                mut config,
                variant,
            } if config.camera => {
                if model.light.is_none() {
                    config.light_head = Some(LightHeadConfig::new());
                    model.light = config.init_light_head(device);
                }
                Ok(Network::Fusion {
                    model,
                    config,
                    variant,
                })
            }
            other => Err(ModelError::Config(format!(
                "a light head reads the camera's features, and {} has no camera branch \
                 of the fusion network",
                other.name()
            ))),
        }
    }

    /// Whether the network reads the traffic lights' state with its light head.
    pub fn has_light_head(&self) -> bool {
        matches!(self, Network::Fusion { model, .. } if model.light.is_some())
    }

    pub fn info(&self) -> NetworkInfo {
        match self {
            Network::Fusion { variant, .. } => NetworkInfo {
                kind: ModelKind::Fusion,
                variant: variant.name().into(),
            },
            Network::Transfuser { .. } => NetworkInfo {
                kind: ModelKind::Transfuser,
                variant: "transfuser".into(),
            },
        }
    }

    /// A short name for tables: the variant, or `transfuser`.
    pub fn name(&self) -> String {
        self.info().variant
    }

    /// Whether the network scores each sensor's reliability (the adaptive
    /// fusion of both sensors).
    pub fn has_scorers(&self) -> bool {
        match self {
            Network::Fusion { model, .. } => model.fusion.reliability().is_some(),
            Network::Transfuser { .. } => false,
        }
    }

    /// Whether the network reads the camera (every variant but LiDAR-only).
    pub fn reads_camera(&self) -> bool {
        match self {
            Network::Fusion { config, .. } => config.camera,
            Network::Transfuser { .. } => true,
        }
    }

    /// Whether the network reads the LiDAR (every variant but camera-only).
    pub fn reads_lidar(&self) -> bool {
        match self {
            Network::Fusion { config, .. } => config.lidar,
            Network::Transfuser { .. } => true,
        }
    }

    /// Frames of history each prediction reads (the temporal window).
    pub fn steps(&self) -> usize {
        match self {
            Network::Fusion { config, .. } if config.temporal_module => config.temporal.steps,
            _ => 1,
        }
    }

    pub fn preprocess_config(&self) -> PreprocessConfig {
        match self {
            Network::Fusion { config, .. } => config.points.preprocess_config(),
            Network::Transfuser { .. } => PreprocessConfig::default(),
        }
    }

    pub fn forward(&self, batch: &NavBatch) -> NavOutput {
        match self {
            Network::Fusion { model, .. } => model.forward(batch),
            Network::Transfuser { model, .. } => model.predict(batch),
        }
    }

    /// [`FusionNet::current_reliability_logits`]; None without scorers.
    pub fn current_reliability_logits(&self, batch: &NavBatch) -> Option<(Tensor<2>, Tensor<2>)> {
        match self {
            Network::Fusion { model, .. } => model.current_reliability_logits(batch),
            Network::Transfuser { .. } => None,
        }
    }

    pub fn num_params(&self) -> usize {
        match self {
            Network::Fusion { model, .. } => model.num_params(),
            Network::Transfuser { model, .. } => model.num_params(),
        }
    }

    /// A replica on `device` (autodiff kept), for data-parallel training.
    pub fn fork(&self, device: &Device) -> Self {
        self.clone()
            .map_model(|m| m.fork(device), |m| m.fork(device))
    }

    /// The same network without autodiff or training flags, for inference.
    pub fn valid(&self) -> Self {
        self.clone().map_model(|m| m.valid(), |m| m.valid())
    }

    /// The same network with its model replaced, configuration kept.
    pub fn map_model(
        self,
        fusion: impl FnOnce(FusionNet) -> FusionNet,
        transfuser: impl FnOnce(TransFuser) -> TransFuser,
    ) -> Self {
        match self {
            Network::Fusion {
                model,
                config,
                variant,
            } => Network::Fusion {
                model: fusion(model),
                config,
                variant,
            },
            Network::Transfuser { model, config } => Network::Transfuser {
                model: transfuser(model),
                config,
            },
        }
    }

    /// Writes the checkpoint folder (each file atomically).
    pub fn save(&self, dir: &Path) -> Result<(), ModelError> {
        let info_path = dir.join(NETWORK_FILE);
        let json =
            serde_json::to_vec_pretty(&self.info()).map_err(|e| checkpoint_error(&info_path, e))?;
        fusenav_core::atomic::write(&info_path, &json)
            .map_err(|e| checkpoint_error(&info_path, e))?;
        // burn 0.22's batch norm keeps a training step's update of its running
        // statistics aside until they are synchronised, and a record does not
        // synchronise them: `valid` does, so what is saved is what validation uses.
        match self.valid() {
            Network::Fusion { model, config, .. } => checkpoint::save(&model, &config, dir),
            Network::Transfuser { model, config } => checkpoint::save(&model, &config, dir),
        }
    }

    /// Loads a checkpoint folder written by [`Network::save`].
    pub fn load(dir: &Path, device: &Device) -> Result<Self, ModelError> {
        let info_path = dir.join(NETWORK_FILE);
        let text =
            std::fs::read_to_string(&info_path).map_err(|e| checkpoint_error(&info_path, e))?;
        let info: NetworkInfo =
            serde_json::from_str(&text).map_err(|e| checkpoint_error(&info_path, e))?;
        Ok(match info.kind {
            ModelKind::Fusion => {
                let variant =
                    variant_named(&info.variant).map_err(|e| checkpoint_error(&info_path, e))?;
                let (model, config) = checkpoint::load::<FusionNetConfig>(dir, device)?;
                Network::Fusion {
                    model,
                    config,
                    variant,
                }
            }
            ModelKind::Transfuser => {
                let (model, config) = checkpoint::load::<TransFuserConfig>(dir, device)?;
                Network::Transfuser { model, config }
            }
        })
    }
}
