//! The trainable networks behind one type: the fusion network (any variant)
//! or the TransFuser-style peer, with the config that built it. A checkpoint
//! folder holds `network.json` (which kind), the model's `config.json` and
//! its `model.bpk`.

use std::path::Path;

use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::prelude::*;
use fusenav_model::checkpoint;
use fusenav_model::{
    FusionNet, FusionNetConfig, NavBatch, NavModel, NavOutput, TransFuser, TransFuserConfig,
    Variant,
};
use fusenav_points::PreprocessConfig;
use serde::{Deserialize, Serialize};

use crate::config::{ModelChoice, ModelKind};
use crate::trainer::TrainError;

pub const NETWORK_FILE: &str = "network.json";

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

fn checkpoint_error(path: &Path, e: impl ToString) -> TrainError {
    TrainError::Checkpoint {
        path: path.to_path_buf(),
        what: e.to_string(),
    }
}

impl Network {
    pub fn new(choice: &ModelChoice, device: &Device) -> Result<Self, TrainError> {
        Ok(match choice.kind {
            ModelKind::Fusion => {
                let variant = Variant::from_name(&choice.variant).ok_or_else(|| {
                    let names: Vec<&str> = Variant::ALL.iter().map(|v| v.name()).collect();
                    TrainError::Model(format!(
                        "unknown variant `{}`; known: {}",
                        choice.variant,
                        names.join(", ")
                    ))
                })?;
                let config = FusionNetConfig {
                    motion_prior: choice.motion_prior,
                    ..FusionNetConfig::variant(variant)
                };
                let model = config
                    .init(device)
                    .map_err(|e| TrainError::Model(e.to_string()))?;
                Network::Fusion {
                    model,
                    config,
                    variant,
                }
            }
            ModelKind::Transfuser => {
                let config = TransFuserConfig::new();
                config
                    .validate()
                    .map_err(|e| TrainError::Model(e.to_string()))?;
                Network::Transfuser {
                    model: config.init(device),
                    config,
                }
            }
        })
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

    /// Frames of history each sample needs.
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

    pub fn num_params(&self) -> usize {
        match self {
            Network::Fusion { model, .. } => model.num_params(),
            Network::Transfuser { model, .. } => model.num_params(),
        }
    }

    /// The gradients of `loss` (a function of this network's outputs) by parameter.
    pub fn gradients(&self, loss: Tensor<1>) -> GradientsParams {
        let grads = loss.backward();
        match self {
            Network::Fusion { model, .. } => GradientsParams::from_grads(grads, model),
            Network::Transfuser { model, .. } => GradientsParams::from_grads(grads, model),
        }
    }

    /// A replica on `device` (autodiff kept), for data-parallel training.
    pub fn fork(&self, device: &Device) -> Self {
        self.map_model(|m| m.clone().fork(device), |m| m.clone().fork(device))
    }

    /// The same network with its model replaced, configuration kept.
    fn map_model(
        &self,
        fusion: impl FnOnce(&FusionNet) -> FusionNet,
        transfuser: impl FnOnce(&TransFuser) -> TransFuser,
    ) -> Self {
        match self {
            Network::Fusion {
                model,
                config,
                variant,
            } => Network::Fusion {
                model: fusion(model),
                config: config.clone(),
                variant: *variant,
            },
            Network::Transfuser { model, config } => Network::Transfuser {
                model: transfuser(model),
                config: config.clone(),
            },
        }
    }

    /// The sum of the replicas' gradients, on `device` (this network's).
    pub fn sum_gradients(&self, parts: Vec<GradientsParams>, device: &Device) -> GradientsParams {
        fn sum<M: Module>(
            model: &M,
            parts: Vec<GradientsParams>,
            device: &Device,
        ) -> GradientsParams {
            let mut total = GradientsAccumulator::<M>::new();
            for part in parts {
                total.accumulate(model, part.to_device(device, model));
            }
            total.grads()
        }
        match self {
            Network::Fusion { model, .. } => sum(model, parts, device),
            Network::Transfuser { model, .. } => sum(model, parts, device),
        }
    }

    /// The same network without autodiff or training flags, for evaluation.
    pub fn valid(&self) -> Self {
        self.map_model(|m| m.valid(), |m| m.valid())
    }

    /// Writes the checkpoint folder (each file atomically).
    pub fn save(&self, dir: &Path) -> Result<(), TrainError> {
        let info_path = dir.join(NETWORK_FILE);
        let json =
            serde_json::to_vec_pretty(&self.info()).map_err(|e| checkpoint_error(&info_path, e))?;
        fusenav_core::atomic::write(&info_path, &json)
            .map_err(|e| checkpoint_error(&info_path, e))?;
        match self {
            Network::Fusion { model, config, .. } => checkpoint::save(model, config, dir),
            Network::Transfuser { model, config } => checkpoint::save(model, config, dir),
        }
        .map_err(|e| TrainError::Model(e.to_string()))
    }

    /// Loads a checkpoint folder written by [`Network::save`].
    pub fn load(dir: &Path, device: &Device) -> Result<Self, TrainError> {
        let info_path = dir.join(NETWORK_FILE);
        let text =
            std::fs::read_to_string(&info_path).map_err(|e| checkpoint_error(&info_path, e))?;
        let info: NetworkInfo =
            serde_json::from_str(&text).map_err(|e| checkpoint_error(&info_path, e))?;
        let model_error = |e: fusenav_model::ModelError| TrainError::Model(e.to_string());
        Ok(match info.kind {
            ModelKind::Fusion => {
                let variant = Variant::from_name(&info.variant).ok_or_else(|| {
                    checkpoint_error(&info_path, format!("unknown variant `{}`", info.variant))
                })?;
                let (model, config) =
                    checkpoint::load::<FusionNetConfig>(dir, device).map_err(model_error)?;
                Network::Fusion {
                    model,
                    config,
                    variant,
                }
            }
            ModelKind::Transfuser => {
                let (model, config) =
                    checkpoint::load::<TransFuserConfig>(dir, device).map_err(model_error)?;
                Network::Transfuser { model, config }
            }
        })
    }
}
