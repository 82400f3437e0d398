//! Checkpoints that a crash never tears: a folder holding the network
//! (`network.json`, `config.json`, `model.bpk`), the optimiser's state and
//! the loop's state, written under a staging name and swapped in whole.

use std::path::Path;

use burn::optim::ModuleOptimizer;
use burn::prelude::*;
use fusenav_model::Network;
use serde::{Deserialize, Serialize};

use crate::error::{checkpoint, io, TrainError};
use crate::log::EpochLog;

/// Where the loop stands after an epoch, or within one.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct State {
    pub next_epoch: usize,
    pub global_step: usize,
    pub best_val_loss: Option<f64>,
    pub best_epoch: Option<usize>,
    pub epochs_since_best: usize,
    pub history: Vec<EpochLog>,
    /// The sums so far of epoch `next_epoch` where the checkpoint was
    /// taken within it.
    #[serde(default)]
    pub epoch_in_progress: Option<EpochTotals>,
}

/// The sums of an epoch's training.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct EpochTotals {
    /// Weighted total, then each part, summed over samples.
    pub sums: Vec<f64>,
    pub samples: usize,
    pub steps: usize,
    pub learning_rate: f64,
    pub waited_secs: f64,
    pub train_secs: f64,
}

const STATE_FILE: &str = "state.json";
const OPTIMIZER_FILE: &str = "optimizer.bin";

/// Replaces folder `target` by `staging` so that a crash at any point
/// leaves a complete `target` or a complete `target.old`.
pub fn replace_dir(staging: &Path, target: &Path) -> Result<(), TrainError> {
    let old = target.with_extension("old");
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(io(&old))?;
    }
    if target.exists() {
        std::fs::rename(target, &old).map_err(io(target))?;
    }
    std::fs::rename(staging, target).map_err(io(target))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(io(&old))?;
    }
    Ok(())
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), TrainError> {
    let json = serde_json::to_vec_pretty(value).map_err(|e| checkpoint(path, e))?;
    fusenav_core::atomic::write(path, &json).map_err(io(path))
}

pub fn save_checkpoint(
    dir: &Path,
    network: &Network,
    optim: &ModuleOptimizer,
    state: &State,
) -> Result<(), TrainError> {
    let staging = dir.with_extension("partial");
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(io(&staging))?;
    }
    network.save(&staging)?;
    let optimizer_path = staging.join(OPTIMIZER_FILE);
    let bytes = optim
        .into_bytes()
        .map_err(|e| checkpoint(&optimizer_path, e))?;
    fusenav_core::atomic::write(&optimizer_path, &bytes).map_err(io(&optimizer_path))?;
    write_json(&staging.join(STATE_FILE), state)?;
    replace_dir(&staging, dir)
}

pub fn load_checkpoint(
    dir: &Path,
    device: &Device,
    optim: ModuleOptimizer,
) -> Result<(Network, ModuleOptimizer, State), TrainError> {
    // A crash between the two renames of `replace_dir` leaves `last.old`.
    let dir = if dir.exists() {
        dir.to_path_buf()
    } else {
        dir.with_extension("old")
    };
    let network = Network::load(&dir, device)?;
    let optimizer_path = dir.join(OPTIMIZER_FILE);
    let bytes = std::fs::read(&optimizer_path).map_err(io(&optimizer_path))?;
    let optim = optim
        .from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes))
        .map_err(|e| checkpoint(&optimizer_path, e))?;
    let state_path = dir.join(STATE_FILE);
    let text = std::fs::read_to_string(&state_path).map_err(io(&state_path))?;
    let state = serde_json::from_str(&text).map_err(|e| checkpoint(&state_path, e))?;
    Ok((network, optim, state))
}
