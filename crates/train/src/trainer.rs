//! The training loop: epochs over a seeded order of the training samples,
//! prepared on loader threads; Adam with warm-up + cosine annealing,
//! gradient clipping and weight decay; validation each epoch (loss, NA, ADE,
//! LP@1); atomic checkpoints of the last and the best epoch; resumption with
//! the same optimiser state, schedule position and data order; early
//! stopping; a stop with a clear message on a non-finite loss.
//!
//! Run folder: `config.toml`, `metrics.jsonl` (one line an epoch), `curves.png`,
//! `checkpoints/last/` (network, optimiser, state) and `checkpoints/best/`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use fusenav_data::augment::augment;
use fusenav_data::loader::Loader;
use fusenav_data::SampleSet;
use fusenav_eval::charts::{line_chart, Panel, Series};
use fusenav_eval::{evaluate, EvalOptions};
use fusenav_kitti::dataset::Part;
use fusenav_model::NavBatch;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::batch::{prepare, split, Prepared, TargetTensors};
use crate::config::TrainConfig;
use crate::loss::losses;
use crate::network::Network;
use crate::predictor::NetworkPredictor;
use crate::schedule::learning_rate;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("{path}: {what}")]
    Config { path: PathBuf, what: String },
    #[error(transparent)]
    Data(#[from] fusenav_kitti::KittiError),
    #[error("model: {0}")]
    Model(String),
    #[error("{path}: {what}")]
    Checkpoint { path: PathBuf, what: String },
    #[error("sample: {0}")]
    Sample(String),
    #[error("the loss became {value} at step {step} (epoch {epoch}); the last good checkpoint is kept in {checkpoint}")]
    NonFinite {
        step: usize,
        epoch: usize,
        value: f32,
        checkpoint: PathBuf,
    },
    #[error("stopped after {steps} steps as asked (a simulated crash)")]
    Interrupted { steps: usize },
    #[error("evaluation: {0}")]
    Eval(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

pub struct TrainOptions {
    pub run_dir: PathBuf,
    /// Continue from `run_dir/checkpoints/last`.
    pub resume: bool,
    /// The device to train on (autodiff is added here).
    pub device: Device,
    /// Further devices for data parallelism: each batch is split over
    /// `device` and these, each runs its share on a replica of the network,
    /// and the gradients are summed on `device` (batch norm statistics stay
    /// per device, as in PyTorch's DDP without SyncBatchNorm).
    pub replicas: Vec<Device>,
    /// Stop after this many optimiser steps of this process, without a
    /// checkpoint of the unfinished epoch: a crash, for tests.
    pub stop_after_steps: Option<usize>,
}

/// Reported after every optimiser step.
pub struct StepProgress {
    pub epoch: usize,
    pub step_in_epoch: usize,
    pub steps_in_epoch: usize,
    pub loss: f32,
    pub learning_rate: f64,
    pub samples_per_sec: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochLog {
    pub epoch: usize,
    pub steps: usize,
    pub train_loss: f64,
    /// waypoints, command, pose translation, pose rotation, BEV.
    pub train_parts: [f64; 5],
    pub val_loss: f64,
    pub val_na: f64,
    pub val_ade_m: f64,
    pub val_fde_m: f64,
    pub val_lp1_m: Option<f64>,
    pub val_command_accuracy: f64,
    pub learning_rate: f64,
    pub samples_per_sec: f64,
    /// Share of the epoch the step waited for data.
    pub data_wait_share: f64,
    pub seconds: f64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct State {
    next_epoch: usize,
    global_step: usize,
    best_val_loss: Option<f64>,
    best_epoch: Option<usize>,
    epochs_since_best: usize,
    history: Vec<EpochLog>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub enum StopReason {
    MaxEpochs,
    EarlyStopping,
    TimeBudget,
}

#[derive(Clone, Debug, Serialize)]
pub struct TrainReport {
    pub run_dir: PathBuf,
    pub stop: StopReason,
    pub best_epoch: Option<usize>,
    pub best_val_loss: Option<f64>,
    pub history: Vec<EpochLog>,
    pub parameters: usize,
}

const STATE_FILE: &str = "state.json";
const OPTIMIZER_FILE: &str = "optimizer.bin";

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn scalar(t: Tensor<1>) -> f32 {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .unwrap_or(f32::NAN)
}

/// Replaces folder `target` by `staging` so that a crash at any point
/// leaves a complete `target` or a complete `target.old`.
fn replace_dir(staging: &Path, target: &Path) -> Result<(), TrainError> {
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
    let json = serde_json::to_vec_pretty(value).map_err(|e| TrainError::Checkpoint {
        path: path.to_path_buf(),
        what: e.to_string(),
    })?;
    fusenav_core::atomic::write(path, &json).map_err(io(path))
}

fn save_checkpoint(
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
    let bytes = optim.into_bytes().map_err(|e| TrainError::Checkpoint {
        path: optimizer_path.clone(),
        what: e.to_string(),
    })?;
    fusenav_core::atomic::write(&optimizer_path, &bytes).map_err(io(&optimizer_path))?;
    write_json(&staging.join(STATE_FILE), state)?;
    replace_dir(&staging, dir)
}

fn load_checkpoint(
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
        .map_err(|e| TrainError::Checkpoint {
            path: optimizer_path.clone(),
            what: e.to_string(),
        })?;
    let state_path = dir.join(STATE_FILE);
    let text = std::fs::read_to_string(&state_path).map_err(io(&state_path))?;
    let state = serde_json::from_str(&text).map_err(|e| TrainError::Checkpoint {
        path: state_path.clone(),
        what: e.to_string(),
    })?;
    Ok((network, optim, state))
}

/// One optimiser step on `network`.
fn optimise(
    network: Network,
    optim: &mut ModuleOptimizer,
    lr: f64,
    grads: GradientsParams,
) -> Network {
    match network {
        Network::Fusion {
            model,
            config,
            variant,
        } => Network::Fusion {
            model: optim.step(lr, model, grads),
            config,
            variant,
        },
        Network::Transfuser { model, config } => Network::Transfuser {
            model: optim.step(lr, model, grads),
            config,
        },
    }
}

/// The loss (weighted total, then its parts) of one batch and its gradients
/// on `device`. With replicas, the batch is split into one share a device,
/// each share's loss is weighted by its share of the samples, and the
/// replicas run in threads.
fn batch_gradients(
    network: &Network,
    batch: Vec<Prepared>,
    device: &Device,
    replicas: &[Device],
    weights: &crate::config::LossWeights,
) -> Result<(f32, [f32; 5], GradientsParams), TrainError> {
    let size = batch.len();
    let one = |network: &Network, batch: Vec<Prepared>, device: &Device| {
        let share = batch.len() as f64 / size as f64;
        let (inputs, targets) = split(batch);
        let nav = NavBatch::from_samples(&inputs, device)
            .map_err(|e| TrainError::Model(e.to_string()))?;
        let loss = losses(
            &network.forward(&nav),
            &TargetTensors::new(&targets, device),
            weights,
        );
        let value = scalar(loss.total.clone()) * share as f32;
        let parts = loss.parts.map(|p| scalar(p) * share as f32);
        Ok::<_, TrainError>((value, parts, network.gradients(loss.total * share)))
    };
    if replicas.is_empty() {
        return one(network, batch, device);
    }
    let devices: Vec<&Device> = std::iter::once(device).chain(replicas).collect();
    let per_device = size.div_ceil(devices.len());
    let mut batch = batch;
    let mut shares = Vec::new();
    while !batch.is_empty() {
        let rest = batch.split_off(per_device.min(batch.len()));
        shares.push(std::mem::replace(&mut batch, rest));
    }
    let results: Vec<Result<_, TrainError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = shares
            .into_iter()
            .zip(&devices)
            .map(|(share, &d)| {
                let replica = network.fork(d);
                scope.spawn(move || one(&replica, share, d))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join().unwrap_or_else(|_| {
                    Err(TrainError::Model("a replica's thread panicked".into()))
                })
            })
            .collect()
    });
    let mut value = 0.0;
    let mut parts = [0.0f32; 5];
    let mut grads = Vec::with_capacity(results.len());
    for result in results {
        let (v, p, g) = result?;
        value += v;
        parts.iter_mut().zip(p).for_each(|(sum, x)| *sum += x);
        grads.push(g);
    }
    Ok((value, parts, network.sum_gradients(grads, device)))
}

/// The sample order of an epoch: a shuffle seeded by the run seed and the epoch.
fn epoch_order(samples: usize, limit: Option<usize>, seed: u64, epoch: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..samples).collect();
    order.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(
        seed ^ (epoch as u64 + 1).wrapping_mul(0x2545_F491_4F6C_DD1D),
    ));
    order.truncate(limit.unwrap_or(samples).min(samples));
    order
}

/// Trains as `config` says; `progress` sees every step.
pub fn train(
    config: &TrainConfig,
    options: &TrainOptions,
    progress: &mut dyn FnMut(&StepProgress),
) -> Result<TrainReport, TrainError> {
    let recipe = &config.recipe;
    let device = options.device.clone().autodiff();
    let replicas: Vec<Device> = options
        .replicas
        .iter()
        .map(|d| d.clone().autodiff())
        .collect();
    device.seed(recipe.seed);
    std::fs::create_dir_all(&options.run_dir).map_err(io(&options.run_dir))?;
    let config_path = options.run_dir.join("config.toml");
    let text = toml::to_string_pretty(config).map_err(|e| TrainError::Config {
        path: config_path.clone(),
        what: e.to_string(),
    })?;
    fusenav_core::atomic::write(&config_path, text.as_bytes()).map_err(io(&config_path))?;

    let train_set = Arc::new(SampleSet::open(&config.dataset, Part::Train)?);
    let val_set = Arc::new(SampleSet::open(&config.dataset, Part::Val)?);
    if train_set.is_empty() {
        return Err(TrainError::Sample(format!(
            "{}: the training part has no sample (each needs {} frames before it and {} after)",
            config.dataset.root.display(),
            config.dataset.window.history - 1,
            config.dataset.window.horizon
        )));
    }

    let last_dir = options.run_dir.join("checkpoints/last");
    let best_dir = options.run_dir.join("checkpoints/best");
    let new_optimizer = || {
        AdamConfig::new()
            .with_weight_decay(Some(burn::optim::decay::WeightDecayConfig::new(
                recipe.weight_decay,
            )))
            .with_grad_clipping(Some(
                burn::optim::grad_clipping::GradientClippingConfig::Norm(recipe.grad_clip_norm),
            ))
            .init()
    };
    let (mut network, mut optim, mut state) = if options.resume {
        load_checkpoint(&last_dir, &device, new_optimizer())?
    } else {
        (
            Network::new(&config.model, &device)?,
            new_optimizer(),
            State::default(),
        )
    };
    let preprocess = network.preprocess_config();
    let steps_needed = network.steps();
    let train_samples = recipe
        .max_train_samples
        .unwrap_or(train_set.len())
        .min(train_set.len());
    let steps_per_epoch = train_samples.div_ceil(recipe.batch_size.max(1));
    let total_steps = steps_per_epoch * recipe.max_epochs;
    let started = Instant::now();
    let mut steps_this_run = 0;
    let mut stop = StopReason::MaxEpochs;

    for epoch in state.next_epoch..recipe.max_epochs {
        if let Some(budget) = recipe.time_budget_minutes {
            if started.elapsed().as_secs_f64() > budget * 60.0 {
                stop = StopReason::TimeBudget;
                break;
            }
        }
        // Dropout and the like draw from the device's generator: seeding it
        // per epoch makes a resumed epoch draw what the original drew.
        for (i, d) in std::iter::once(&device).chain(&replicas).enumerate() {
            d.seed(recipe.seed.wrapping_add(epoch as u64 + 1) ^ ((i as u64) << 48));
        }
        let epoch_started = Instant::now();
        let order = epoch_order(
            train_set.len(),
            recipe.max_train_samples,
            recipe.seed,
            epoch,
        );
        let loader = {
            let (set, augment_config, preprocess, seed) = (
                train_set.clone(),
                config.augment.clone(),
                preprocess.clone(),
                recipe.seed,
            );
            Loader::spawn(
                order,
                recipe.workers,
                2 * recipe.batch_size,
                move |position, index| {
                    let mut sample = set.load(index).map_err(|e| e.to_string())?;
                    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
                        seed ^ ((epoch as u64) << 32 | position as u64)
                            .wrapping_mul(0x9E37_79B9_7F4A_7C15),
                    );
                    augment(&mut sample, &augment_config, &mut rng);
                    let mut prepared = prepare(&sample, steps_needed, &preprocess)?;
                    if rng.random_bool(augment_config.prior_dropout_prob.clamp(0.0, 1.0)) {
                        prepared.input.motion_prior = None;
                    }
                    Ok(prepared)
                },
            )
        };
        let mut loader = loader;
        let mut sums = [0.0f64; 6];
        let mut seen = 0usize;
        let mut step_in_epoch = 0;
        let mut lr = recipe.learning_rate;
        loop {
            let batch: Vec<Prepared> = loader
                .by_ref()
                .take(recipe.batch_size.max(1))
                .collect::<Result<_, String>>()
                .map_err(TrainError::Sample)?;
            if batch.is_empty() {
                break;
            }
            let step_started = Instant::now();
            let size = batch.len();
            let (value, parts, grads) =
                batch_gradients(&network, batch, &device, &replicas, &config.loss)?;
            if !value.is_finite() {
                return Err(TrainError::NonFinite {
                    step: state.global_step,
                    epoch,
                    value,
                    checkpoint: last_dir,
                });
            }
            lr = learning_rate(
                state.global_step,
                total_steps,
                recipe.learning_rate,
                recipe.min_learning_rate,
                recipe.warmup_steps,
            );
            sums[0] += f64::from(value) * size as f64;
            for (sum, part) in sums[1..].iter_mut().zip(parts) {
                *sum += f64::from(part) * size as f64;
            }
            network = optimise(network, &mut optim, lr, grads);
            seen += size;
            step_in_epoch += 1;
            state.global_step += 1;
            steps_this_run += 1;
            progress(&StepProgress {
                epoch,
                step_in_epoch,
                steps_in_epoch: steps_per_epoch,
                loss: value,
                learning_rate: lr,
                samples_per_sec: size as f64 / step_started.elapsed().as_secs_f64().max(1e-9),
            });
            if options
                .stop_after_steps
                .is_some_and(|n| steps_this_run >= n)
            {
                return Err(TrainError::Interrupted {
                    steps: steps_this_run,
                });
            }
        }
        let waited = loader.waited().as_secs_f64();
        drop(loader);
        let train_seconds = epoch_started.elapsed().as_secs_f64();

        let plain_device = options.device.clone();
        let mut predictor = NetworkPredictor::new(&network, &plain_device, recipe.batch_size)
            .with_loss(config.loss.clone());
        let eval_options = EvalOptions {
            max_samples: recipe.max_val_samples,
            workers: recipe.workers,
            ..EvalOptions::default()
        };
        let result = evaluate(
            val_set.clone(),
            &mut predictor,
            &eval_options,
            &mut |_, _| {},
        )
        .map_err(|e| TrainError::Eval(e.to_string()))?;
        let summary = result
            .overall()
            .ok_or_else(|| TrainError::Eval("the validation part has no sample".into()))?;
        let val_loss = predictor.mean_loss().unwrap_or(f64::NAN);
        let n = seen.max(1) as f64;
        let log = EpochLog {
            epoch,
            steps: step_in_epoch,
            train_loss: sums[0] / n,
            train_parts: std::array::from_fn(|i| sums[i + 1] / n),
            val_loss,
            val_na: summary.navigation.na,
            val_ade_m: summary.navigation.ade_m,
            val_fde_m: summary.navigation.fde_m,
            val_lp1_m: summary.lp1_m,
            val_command_accuracy: summary.navigation.command_accuracy,
            learning_rate: lr,
            samples_per_sec: seen as f64 / train_seconds.max(1e-9),
            data_wait_share: waited / train_seconds.max(1e-9),
            seconds: epoch_started.elapsed().as_secs_f64(),
        };
        state.history.push(log);
        state.next_epoch = epoch + 1;
        let improved = state.best_val_loss.is_none_or(|best| val_loss < best);
        if improved {
            state.best_val_loss = Some(val_loss);
            state.best_epoch = Some(epoch);
            state.epochs_since_best = 0;
            let staging = best_dir.with_extension("partial");
            if staging.exists() {
                std::fs::remove_dir_all(&staging).map_err(io(&staging))?;
            }
            network.valid().save(&staging)?;
            replace_dir(&staging, &best_dir)?;
        } else {
            state.epochs_since_best += 1;
        }
        save_checkpoint(&last_dir, &network, &optim, &state)?;
        write_metrics(&options.run_dir, &state.history)?;
        write_curves(&options.run_dir, &state.history)?;
        if state.epochs_since_best >= recipe.patience {
            stop = StopReason::EarlyStopping;
            break;
        }
    }
    Ok(TrainReport {
        run_dir: options.run_dir.clone(),
        stop,
        best_epoch: state.best_epoch,
        best_val_loss: state.best_val_loss,
        parameters: network.num_params(),
        history: state.history,
    })
}

/// `metrics.jsonl`, one line an epoch, rewritten whole (atomically) each epoch.
fn write_metrics(run_dir: &Path, history: &[EpochLog]) -> Result<(), TrainError> {
    let path = run_dir.join("metrics.jsonl");
    let mut text = String::new();
    for log in history {
        let line = serde_json::to_string(log).map_err(|e| TrainError::Checkpoint {
            path: path.clone(),
            what: e.to_string(),
        })?;
        text.push_str(&line);
        text.push('\n');
    }
    fusenav_core::atomic::write(&path, text.as_bytes()).map_err(io(&path))
}

/// `curves.png`: the losses and the validation metrics by epoch.
pub fn write_curves(run_dir: &Path, history: &[EpochLog]) -> Result<(), TrainError> {
    let path = run_dir.join("curves.png");
    let series = |name: &str, value: &dyn Fn(&EpochLog) -> f64| Series {
        name: name.into(),
        points: history.iter().map(|e| (e.epoch as f64, value(e))).collect(),
    };
    let panel = |title: &str, y_label: &str, series: Vec<Series>| Panel {
        title: title.into(),
        x_label: "epoch".into(),
        y_label: y_label.into(),
        series,
    };
    let chart = line_chart(&[
        panel(
            "loss",
            "weighted total",
            vec![
                series("train", &|e| e.train_loss),
                series("validation", &|e| e.val_loss),
            ],
        ),
        panel(
            "validation waypoints",
            "metres",
            vec![
                series("ADE", &|e| e.val_ade_m),
                series("FDE", &|e| e.val_fde_m),
            ],
        ),
        panel(
            "validation accuracy",
            "%",
            vec![
                series("NA", &|e| 100.0 * e.val_na),
                series("command", &|e| 100.0 * e.val_command_accuracy),
            ],
        ),
    ])
    .map_err(|what| TrainError::Checkpoint {
        path: path.clone(),
        what,
    })?;
    fusenav_kitti::image::write_png(&path, &chart).map_err(|e| TrainError::Checkpoint {
        path: path.clone(),
        what: e.to_string(),
    })
}

/// The epochs logged in a run folder.
pub fn read_metrics(run_dir: &Path) -> Result<Vec<EpochLog>, TrainError> {
    let path = run_dir.join("metrics.jsonl");
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            serde_json::from_str(l).map_err(|e| TrainError::Checkpoint {
                path: path.clone(),
                what: e.to_string(),
            })
        })
        .collect()
}
