//! The training loop: epochs over a seeded order of the training samples,
//! prepared on loader threads; Adam with warm-up + cosine annealing,
//! gradient clipping and weight decay; validation each epoch (loss, NA, ADE,
//! LP@1); atomic checkpoints of the last and the best epoch, and of the
//! run every few minutes within an epoch; resumption with the same
//! optimiser state, schedule position, data order and random draws; early
//! stopping; a stop with a clear message on a non-finite loss.
//!
//! Run folder: `config.toml`, `metrics.jsonl` (one line an epoch), `curves.png`,
//! `checkpoints/last/` (network, optimiser, state) and `checkpoints/best/`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::prelude::*;
use fusenav_data::augment::{corrupt, Augmentation};
use fusenav_data::loader::Loader;
use fusenav_data::SampleSet;
use fusenav_eval::{evaluate, EvalOptions};
use fusenav_kitti::dataset::{Part, Sample};
use fusenav_model::Network;
use fusenav_points::PreprocessConfig;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::batch::{prepare_run, MotionCache, Prepared, MOTIONS_FILE};
use crate::checkpoint::{load_checkpoint, replace_dir, save_checkpoint, EpochTotals, State};
use crate::config::{TrainConfig, TrainedParameters};
use crate::error::{checkpoint, io, TrainError};
use crate::log::{write_curves, write_metrics, EpochLog};
use crate::loss::LOSS_PARTS;
use crate::schedule::learning_rate;
use crate::step::{batch_gradients, optimise};
use crate::validation::ValidationPredictor;

pub struct TrainOptions {
    pub run_dir: PathBuf,
    /// Continue from `run_dir/checkpoints/last`.
    pub resume: bool,
    /// A fresh run (epoch 0, a new optimiser and schedule) from this saved
    /// network's weights: a fine-tune. Its kind and variant must be the config's.
    pub init_from: Option<PathBuf>,
    /// The device to train on (autodiff is added here).
    pub device: Device,
    /// Further devices for data parallelism: each batch is split over
    /// `device` and these, each runs its share on a replica of the network,
    /// and the gradients are summed on `device` (batch norm statistics stay
    /// per device, as in PyTorch's DDP without SyncBatchNorm).
    pub replicas: Vec<Device>,
    /// Stop after this many optimiser steps of this process, as a crash
    /// would (the last checkpoint is the last one the recipe's
    /// `checkpoint_minutes` wrote): for tests.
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

/// Shuffled blocks are taken this many at a time, their samples shuffled
/// together: a batch draws from that many stretches of driving.
const BLOCKS_IN_FLIGHT: usize = 32;

/// The sample order of an epoch: a shuffle seeded by the run seed and the
/// epoch, of runs of `run` consecutive samples (in sequence and frame
/// order) that stay together. With `block` > 1 the runs are cut into blocks
/// of about that many samples, the blocks shuffled, and each run of
/// [`BLOCKS_IN_FLIGHT`] blocks shuffled together: the frames that the
/// neighbouring samples of a block share (each is in a dozen windows) are
/// read while still in the page cache, where a plain shuffle reads every
/// frame a dozen times from disk once the dataset outgrows the memory.
fn epoch_order(
    samples: usize,
    limit: Option<usize>,
    seed: u64,
    epoch: usize,
    block: usize,
    run: usize,
) -> Vec<usize> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
        seed ^ (epoch as u64 + 1).wrapping_mul(0x2545_F491_4F6C_DD1D),
    );
    let run = run.max(1);
    let runs = samples.div_ceil(run);
    let mut order: Vec<usize> = if block <= run {
        let mut order: Vec<usize> = (0..runs).collect();
        order.shuffle(&mut rng);
        order
    } else {
        let runs_a_block = block / run;
        let mut blocks: Vec<usize> = (0..runs.div_ceil(runs_a_block)).collect();
        blocks.shuffle(&mut rng);
        blocks
            .chunks(BLOCKS_IN_FLIGHT)
            .flat_map(|group| {
                let mut indices: Vec<usize> = group
                    .iter()
                    .flat_map(|&b| b * runs_a_block..((b + 1) * runs_a_block).min(runs))
                    .collect();
                indices.shuffle(&mut rng);
                indices
            })
            .collect()
    };
    order = order
        .into_iter()
        .flat_map(|r| r * run..((r + 1) * run).min(samples))
        .collect();
    order.truncate(limit.unwrap_or(samples).min(samples));
    order
}

/// For each position of `order`, whether its sample is the one before it
/// one frame later within a run of `run` (the window shifted by a frame).
fn follows_previous(order: &[usize], samples: &[Sample], run: usize) -> Vec<bool> {
    (0..order.len())
        .map(|p| {
            let index = order[p];
            p > 0
                && index % run != 0
                && order[p - 1] + 1 == index
                && samples[index - 1].sequence == samples[index].sequence
                && samples[index - 1].frame + 1 == samples[index].frame
        })
        .collect()
}

/// The samples of an epoch in order, from a loader of runs of them.
struct EpochSamples {
    loader: Loader<Result<Vec<Prepared>, String>>,
    run: std::vec::IntoIter<Prepared>,
}

impl EpochSamples {
    /// Time spent waiting for the loader so far.
    fn waited(&self) -> std::time::Duration {
        self.loader.waited()
    }
}

impl Iterator for EpochSamples {
    type Item = Result<Prepared, String>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(sample) = self.run.next() {
                return Some(Ok(sample));
            }
            match self.loader.next()? {
                Ok(run) => self.run = run.into_iter(),
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

/// The saved network of `dir`, refused unless it is the kind and variant
/// that `config` trains (any variant for a calibration of the scorers).
fn initial_weights(
    dir: &Path,
    config: &TrainConfig,
    device: &Device,
) -> Result<Network, TrainError> {
    let network = Network::load(dir, device)?;
    let info = network.info();
    let model = &config.model;
    // A calibration of the scorers takes the saved network whatever its variant.
    let same_variant = model.kind == fusenav_model::ModelKind::Transfuser
        || info.variant == model.variant
        || config.recipe.trained_parameters == TrainedParameters::Reliability;
    if info.kind != model.kind || !same_variant {
        return Err(checkpoint(
            dir,
            format!(
                "holds a {:?} network of variant {}, the config trains {:?} {}",
                info.kind, info.variant, model.kind, model.variant
            ),
        ));
    }
    Ok(network)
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
    write_config(config, options)?;
    let train_set = SampleSet::open(&config.dataset, Part::Train)?;
    let val_set = SampleSet::open(&config.dataset, Part::Val)?;
    if train_set.is_empty() {
        return Err(TrainError::NoSamples(format!(
            "{}: each needs {} frames before it and {} after",
            config.dataset.root.display(),
            config.dataset.window.history - 1,
            config.dataset.window.horizon
        )));
    }
    let last_dir = options.run_dir.join("checkpoints/last");
    let best_dir = options.run_dir.join("checkpoints/best");
    let (mut network, mut optim, mut state) = if options.resume {
        load_checkpoint(&last_dir, &device, new_optimizer(config))?
    } else {
        let network = match &options.init_from {
            Some(dir) => initial_weights(dir, config, &device)?,
            None => config.model.network(&device)?,
        };
        let network = if config.model.light_head {
            network.with_light_head(&device)?
        } else {
            network
        };
        (network, new_optimizer(config), State::default())
    };
    if recipe.trained_parameters == TrainedParameters::Reliability && !network.has_scorers() {
        return Err(TrainError::Config {
            path: options.run_dir.join("config.toml"),
            what: format!(
                "recipe.trained_parameters = \"reliability\" trains the reliability scorers \
                 alone, and this {} network has none",
                network.info().variant
            ),
        });
    }
    // A sensor the network does not read is not loaded.
    let [train_set, val_set] = [train_set, val_set]
        .map(|set| Arc::new(set.reading(network.reads_camera(), network.reads_lidar())));
    let train_samples = recipe
        .max_train_samples
        .unwrap_or(train_set.len())
        .min(train_set.len());
    let steps_per_epoch = train_samples.div_ceil(recipe.batch_size.max(1));
    let mut run = Run {
        config,
        options,
        device,
        replicas,
        steps_per_epoch,
        total_steps: steps_per_epoch * recipe.max_epochs,
        steps_this_run: 0,
        last_dir,
        motions: Arc::new(MotionCache::new(network.preprocess_config().registration)),
    };
    run.motions.load(&train_set, &run.motions_path())?;
    let started = Instant::now();
    let mut stop = StopReason::MaxEpochs;
    for epoch in state.next_epoch..recipe.max_epochs {
        if let Some(budget) = recipe.time_budget_minutes {
            if started.elapsed().as_secs_f64() > budget * 60.0 {
                stop = StopReason::TimeBudget;
                break;
            }
        }
        let epoch_started = Instant::now();
        let (trained, totals) =
            run.train_epoch(network, &mut optim, &mut state, &train_set, epoch, progress)?;
        network = trained;
        let log = run.validate(&network, &val_set, epoch, &totals, epoch_started)?;
        let val_loss = log.val_loss;
        state.history.push(log);
        state.next_epoch = epoch + 1;
        if state.best_val_loss.is_none_or(|best| val_loss < best) {
            state.best_val_loss = Some(val_loss);
            state.best_epoch = Some(epoch);
            state.epochs_since_best = 0;
            save_best(&network, &best_dir)?;
        } else {
            state.epochs_since_best += 1;
        }
        save_checkpoint(&run.last_dir, &network, &optim, &state)?;
        run.motions.save(&train_set, &run.motions_path())?;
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

/// The run folder's `config.toml`: what the run was asked to do.
fn write_config(config: &TrainConfig, options: &TrainOptions) -> Result<(), TrainError> {
    std::fs::create_dir_all(&options.run_dir).map_err(io(&options.run_dir))?;
    let path = options.run_dir.join("config.toml");
    let text = toml::to_string_pretty(config).map_err(|e| checkpoint(&path, e))?;
    fusenav_core::atomic::write(&path, text.as_bytes()).map_err(io(&path))
}

/// Adam with the recipe's weight decay and gradient clipping.
pub fn new_optimizer(config: &TrainConfig) -> ModuleOptimizer {
    let recipe = &config.recipe;
    AdamConfig::new()
        .with_weight_decay(Some(burn::optim::decay::WeightDecayConfig::new(
            recipe.weight_decay,
        )))
        .with_grad_clipping(Some(
            burn::optim::grad_clipping::GradientClippingConfig::Norm(recipe.grad_clip_norm),
        ))
        .init()
}

/// The network of the best epoch, in evaluation mode.
fn save_best(network: &Network, best_dir: &std::path::Path) -> Result<(), TrainError> {
    let staging = best_dir.with_extension("partial");
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(io(&staging))?;
    }
    network.valid().save(&staging)?;
    replace_dir(&staging, best_dir)
}

/// What one run of the loop keeps across epochs.
struct Run<'a> {
    config: &'a TrainConfig,
    options: &'a TrainOptions,
    /// The first device, with autodiff, and the replicas'.
    device: Device,
    replicas: Vec<Device>,
    steps_per_epoch: usize,
    total_steps: usize,
    steps_this_run: usize,
    last_dir: PathBuf,
    /// The training set's registered motions, kept across epochs.
    motions: Arc<MotionCache>,
}

impl Run<'_> {
    fn motions_path(&self) -> PathBuf {
        self.options.run_dir.join(MOTIONS_FILE)
    }

    /// The samples of an epoch from position `start` of its order, loaded,
    /// augmented and prepared on worker threads a run of consecutive samples
    /// at a time: a run's frames are read, corrupted, augmented and prepared
    /// once for all its windows, so that the frames its samples share in a
    /// batch are the ones each would have seen. A run that `start` cuts is
    /// prepared whole, as the epoch from its beginning prepared it.
    fn loader(
        &self,
        train_set: &Arc<SampleSet>,
        epoch: usize,
        start: usize,
        steps: usize,
        preprocess: PreprocessConfig,
    ) -> EpochSamples {
        let recipe = &self.config.recipe;
        let order = epoch_order(
            train_set.len(),
            recipe.max_train_samples,
            recipe.seed,
            epoch,
            recipe.shuffle_block,
            recipe.consecutive_samples,
        );
        let run = recipe.consecutive_samples.max(1);
        let follows = follows_previous(&order, train_set.samples(), run);
        let mut runs: Vec<std::ops::Range<usize>> = Vec::new();
        for (p, &follows) in follows.iter().enumerate() {
            match runs.last_mut() {
                Some(last) if follows => last.end = p + 1,
                _ => runs.push(p..p + 1),
            }
        }
        let first = runs.partition_point(|r| r.end <= start);
        runs.drain(..first);
        let cut = runs.first().map_or(0, |r| start.saturating_sub(r.start));
        let (set, augment_config, seed) =
            (train_set.clone(), self.config.augment.clone(), recipe.seed);
        let motions = self.motions.clone();
        let loader = Loader::spawn(
            (0..runs.len()).collect(),
            recipe.workers,
            (2 * recipe.batch_size).div_ceil(run),
            move |position, _| {
                let positions = runs[position].clone();
                let first = order[positions.start];
                let indices = first..first + positions.len();
                let mut samples = set.load_run(indices.clone()).map_err(|e| e.to_string())?;
                motions.fill(&set, first, &mut samples.span);
                let draws = |stream: u64, key: usize| {
                    rand_chacha::ChaCha8Rng::seed_from_u64(
                        seed ^ ((epoch as u64) << 40 | stream << 32 | key as u64)
                            .wrapping_mul(0x9E37_79B9_7F4A_7C15),
                    )
                };
                let mut health = corrupt(&mut samples.span, &augment_config, &mut draws(1, first));
                let mut rng = draws(2, first);
                let augmentation = Augmentation::draw(&augment_config, &mut rng);
                augmentation.apply_to_run(&mut samples, &mut rng);
                let kept = augmentation.lidar_health_factor();
                health.iter_mut().for_each(|h| h[1] *= kept);
                let mut prepared = prepare_run(&samples, &health, steps, &preprocess)
                    .map_err(|e| e.to_string())?;
                let dropout = augment_config.prior_dropout_prob.clamp(0.0, 1.0);
                for (sample, index) in prepared.iter_mut().zip(indices) {
                    if draws(3, index).random_bool(dropout) {
                        sample.input.motions = Default::default();
                    }
                }
                if position == 0 {
                    prepared.drain(..cut.min(prepared.len()));
                }
                Ok(prepared)
            },
        );
        EpochSamples {
            loader,
            run: Vec::new().into_iter(),
        }
    }

    /// The optimiser steps of one epoch.
    fn train_epoch(
        &mut self,
        mut network: Network,
        optim: &mut ModuleOptimizer,
        state: &mut State,
        train_set: &Arc<SampleSet>,
        epoch: usize,
        progress: &mut dyn FnMut(&StepProgress),
    ) -> Result<(Network, EpochTotals), TrainError> {
        let recipe = &self.config.recipe;
        let started = Instant::now();
        let mut totals = state.epoch_in_progress.take().unwrap_or(EpochTotals {
            sums: vec![0.0; LOSS_PARTS + 1],
            learning_rate: recipe.learning_rate,
            ..EpochTotals::default()
        });
        // A checkpoint written before a loss part came in sums fewer.
        totals.sums.resize(LOSS_PARTS + 1, 0.0);
        // The epoch's data wait and time so far, a resumed run's included.
        let (waited_before, trained_before) = (totals.waited_secs, totals.train_secs);
        let account = |totals: &mut EpochTotals, waited: std::time::Duration| {
            totals.waited_secs = waited_before + waited.as_secs_f64();
            totals.train_secs = trained_before + started.elapsed().as_secs_f64();
        };
        let mut loader = self.loader(
            train_set,
            epoch,
            totals.samples,
            network.steps(),
            network.preprocess_config(),
        );
        let mut last_checkpoint = Instant::now();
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
            // Dropout and the like draw from the device's generator: seeding
            // it per step makes a resumed run draw what the original drew.
            for (i, d) in std::iter::once(&self.device)
                .chain(&self.replicas)
                .enumerate()
            {
                d.seed(recipe.seed.wrapping_add(state.global_step as u64 + 1) ^ ((i as u64) << 48));
            }
            let size = batch.len();
            let (value, parts, grads) = batch_gradients(
                &network,
                batch,
                &self.device,
                &self.replicas,
                &self.config.loss,
                recipe.trained_parameters,
            )?;
            if !value.is_finite() {
                return Err(TrainError::NonFinite {
                    step: state.global_step,
                    epoch,
                    value,
                    checkpoint: self.last_dir.clone(),
                });
            }
            let lr = learning_rate(
                state.global_step,
                self.total_steps,
                recipe.learning_rate,
                recipe.min_learning_rate,
                recipe.warmup_steps,
            );
            totals.sums[0] += f64::from(value) * size as f64;
            for (sum, part) in totals.sums[1..].iter_mut().zip(parts) {
                *sum += f64::from(part) * size as f64;
            }
            network = optimise(network, optim, lr, grads);
            totals.learning_rate = lr;
            totals.samples += size;
            totals.steps += 1;
            state.global_step += 1;
            self.steps_this_run += 1;
            progress(&StepProgress {
                epoch,
                step_in_epoch: totals.steps,
                steps_in_epoch: self.steps_per_epoch,
                loss: value,
                learning_rate: lr,
                samples_per_sec: size as f64 / step_started.elapsed().as_secs_f64().max(1e-9),
            });
            if last_checkpoint.elapsed().as_secs_f64() >= recipe.checkpoint_minutes * 60.0 {
                account(&mut totals, loader.waited());
                state.epoch_in_progress = Some(totals.clone());
                save_checkpoint(&self.last_dir, &network, optim, state)?;
                self.motions.save(train_set, &self.motions_path())?;
                state.epoch_in_progress = None;
                last_checkpoint = Instant::now();
            }
            if self
                .options
                .stop_after_steps
                .is_some_and(|n| self.steps_this_run >= n)
            {
                return Err(TrainError::Interrupted {
                    steps: self.steps_this_run,
                });
            }
        }
        account(&mut totals, loader.waited());
        Ok((network, totals))
    }

    /// The validation of an epoch on the plain device, and its log line.
    fn validate(
        &self,
        network: &Network,
        val_set: &Arc<SampleSet>,
        epoch: usize,
        totals: &EpochTotals,
        epoch_started: Instant,
    ) -> Result<EpochLog, TrainError> {
        let recipe = &self.config.recipe;
        let mut predictor = ValidationPredictor::new(
            network,
            &self.options.device,
            recipe.batch_size,
            self.config.loss.clone(),
        );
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
        )?;
        let summary = result.overall().ok_or(TrainError::NoValidationSamples)?;
        let n = totals.samples.max(1) as f64;
        let train_secs = totals.train_secs.max(1e-9);
        Ok(EpochLog {
            epoch,
            steps: totals.steps,
            train_loss: totals.sums[0] / n,
            train_parts: totals.sums[1..].iter().map(|sum| sum / n).collect(),
            val_loss: predictor.mean_loss().unwrap_or(f64::NAN),
            val_na: summary.navigation.na,
            val_ade_m: summary.navigation.ade_m,
            val_fde_m: summary.navigation.fde_m,
            val_lp1_m: summary.lp1_m,
            val_command_accuracy: summary.navigation.command_accuracy,
            val_light_accuracy: predictor.light_accuracy(),
            learning_rate: totals.learning_rate,
            samples_per_sec: totals.samples as f64 / train_secs,
            data_wait_share: totals.waited_secs / train_secs,
            seconds: epoch_started.elapsed().as_secs_f64(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_block_shuffle_is_a_permutation_that_draws_from_few_stretches_at_a_time() {
        let (samples, block) = (10_000, 16);
        let plain = epoch_order(samples, None, 7, 0, 1, 1);
        let blocked = epoch_order(samples, None, 7, 0, block, 1);
        for order in [&plain, &blocked] {
            let mut sorted = order.to_vec();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..samples).collect::<Vec<_>>());
        }
        assert_ne!(
            blocked,
            epoch_order(samples, None, 7, 1, block, 1),
            "per epoch"
        );
        // Each run of in-flight blocks holds just those blocks' samples,
        // a plain shuffle's as many positions hold samples from everywhere.
        let window = BLOCKS_IN_FLIGHT * block;
        let stretches = |order: &[usize]| {
            let mut b: Vec<usize> = order[..window].iter().map(|i| i / block).collect();
            b.sort_unstable();
            b.dedup();
            b.len()
        };
        assert_eq!(stretches(&blocked), BLOCKS_IN_FLIGHT);
        assert!(
            stretches(&plain) > 4 * BLOCKS_IN_FLIGHT,
            "{}",
            stretches(&plain)
        );
        // Yet a batch mixes them.
        let mut first_batch: Vec<usize> = blocked[..16].iter().map(|i| i / block).collect();
        first_batch.sort_unstable();
        first_batch.dedup();
        assert!(first_batch.len() > 8, "{first_batch:?}");
        assert_eq!(epoch_order(samples, Some(100), 7, 0, block, 1).len(), 100);
    }

    #[test]
    fn runs_of_consecutive_samples_stay_together_and_follow_only_within_a_drive() {
        // Two drives of 10 and 7 samples; drive 1 skips a frame after its third.
        let samples: Vec<Sample> = (0..10)
            .map(|frame| Sample { sequence: 0, frame })
            .chain([0, 1, 2, 4, 5, 6, 7].map(|frame| Sample { sequence: 1, frame }))
            .collect();
        let run = 4;
        for block in [1, 12] {
            let order = epoch_order(samples.len(), None, 7, 0, block, run);
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..samples.len()).collect::<Vec<_>>());
            for chunk in order.chunk_by(|a, b| a + 1 == *b && b % run != 0) {
                assert_eq!(chunk[0] % run, 0, "{order:?}");
                assert!(chunk.len() == run || chunk[0] == 16, "{order:?}");
            }
            let follows = follows_previous(&order, &samples, run);
            for (p, &index) in order.iter().enumerate() {
                // Runs start at 0, 4, 8 (drive 0), 12 (frames 2, 4, 5, 6 of
                // drive 1: not consecutive after 2) and 16.
                let expected = index % run != 0 && index != 10 && index != 13;
                assert_eq!(follows[p], expected, "sample {index} at {p}");
            }
        }
        assert_ne!(
            epoch_order(samples.len(), None, 7, 0, 1, run),
            epoch_order(samples.len(), None, 7, 1, 1, run),
            "per epoch"
        );
    }
}
