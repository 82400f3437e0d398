//! Save and load: the module record in burn's burnpack format (`model.bpk`)
//! with the config that built the model beside it (`config.json`), so that
//! loading rebuilds the very architecture the weights belong to.

use std::path::{Path, PathBuf};

use burn::config::Config;
use burn::prelude::*;

use crate::config::FusionNetConfig;
use crate::error::ModelError;
use crate::model::FusionNet;
use crate::transfuser::{TransFuser, TransFuserConfig};

pub const RECORD_FILE: &str = "model.bpk";
pub const CONFIG_FILE: &str = "config.json";

/// A config that builds a model, for the checkpoint functions.
pub trait ModelConfig: Config {
    type Model: Module;
    fn build(&self, device: &Device) -> Result<Self::Model, ModelError>;
}

impl ModelConfig for FusionNetConfig {
    type Model = FusionNet;
    fn build(&self, device: &Device) -> Result<FusionNet, ModelError> {
        self.init(device)
    }
}

impl ModelConfig for TransFuserConfig {
    type Model = TransFuser;
    fn build(&self, device: &Device) -> Result<TransFuser, ModelError> {
        self.validate()?;
        Ok(self.init(device))
    }
}

fn error(path: &Path, reason: impl ToString) -> ModelError {
    ModelError::Checkpoint {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// Writes `dir/model.bpk` and `dir/config.json` (creating `dir`), each to a
/// temporary name first, so that a crash leaves no half-written file.
pub fn save<C: ModelConfig>(model: &C::Model, config: &C, dir: &Path) -> Result<(), ModelError> {
    let config_path = dir.join(CONFIG_FILE);
    let json = serde_json::to_vec_pretty(config).map_err(|e| error(&config_path, e))?;
    fusenav_core::atomic::write(&config_path, &json).map_err(|e| error(&config_path, e))?;
    let record_path = dir.join(RECORD_FILE);
    let bytes = model
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| error(&record_path, e))?;
    fusenav_core::atomic::write(&record_path, &bytes).map_err(|e| error(&record_path, e))
}

/// Rebuilds the model from `dir/config.json` and loads `dir/model.bpk` into it.
pub fn load<C: ModelConfig>(dir: &Path, device: &Device) -> Result<(C::Model, C), ModelError> {
    let config_path: PathBuf = dir.join(CONFIG_FILE);
    let config = C::load(&config_path).map_err(|e| error(&config_path, e))?;
    let record_path = dir.join(RECORD_FILE);
    // The config comes from a file: one that `build` refuses names it.
    let model = config
        .build(device)
        .map_err(|e| match e {
            ModelError::Config(reason) => error(&config_path, reason),
            e => e,
        })?
        .try_load_file(&record_path)
        .map_err(|e| error(&record_path, e))?;
    Ok((model, config))
}
