//! Training on a tiny generated dataset: the loss falls, a run killed
//! mid-epoch resumes to the same curve as an uninterrupted one (from the
//! epoch's start or from a checkpoint within it), a
//! non-finite loss stops the run naming the step and keeps the checkpoint.

mod common;

use burn::module::{ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::prelude::*;
use fusenav_data::SampleSet;
use fusenav_kitti::dataset::Part;
use fusenav_model::prior::MOTIONS;
use fusenav_model::{FusionNetConfig, NavSample, Network, Variant};
use fusenav_train::batch::{prepare, Prepared};
use fusenav_train::config::TrainedParameters;
use fusenav_train::log::read_metrics;
use fusenav_train::step::batch_gradients;
use fusenav_train::TrainError;
use fusenav_train::{train, TrainConfig, TrainOptions};

/// burn's random generator is global to the process: two trainings at once
/// would draw from it in turns, so these tests run one at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn options(
    run_dir: &std::path::Path,
    resume: bool,
    stop_after_steps: Option<usize>,
) -> TrainOptions {
    TrainOptions {
        run_dir: run_dir.to_path_buf(),
        resume,
        init_from: None,
        device: Device::flex(),
        replicas: Vec::new(),
        stop_after_steps,
    }
}

/// This test's turn at the trainer, a scratch folder with a tiny generated
/// dataset in `data/`, and the config that trains on it.
fn tiny_run() -> (
    std::sync::MutexGuard<'static, ()>,
    tempfile::TempDir,
    TrainConfig,
) {
    let guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    common::tiny_dataset(&data);
    let config = common::tiny_config(&data);
    (guard, dir, config)
}

/// The validation loss of the network that `config` trains at a rate of 0.
fn untrained_val_loss(config: &TrainConfig, dir: &std::path::Path) -> f64 {
    let mut frozen = config.clone();
    frozen.recipe.learning_rate = 0.0;
    frozen.recipe.min_learning_rate = 0.0;
    frozen.recipe.max_epochs = 1;
    train(
        &frozen,
        &options(&dir.join("frozen"), false, None),
        &mut |_| {},
    )
    .unwrap()
    .history[0]
        .val_loss
}

#[test]
fn resumed_run_matches_an_uninterrupted_one() {
    let (_guard, dir, config) = tiny_run();

    let whole = dir.path().join("whole");
    let report = train(&config, &options(&whole, false, None), &mut |_| {}).unwrap();
    assert_eq!(report.history.len(), 2);
    let curves = image::open(whole.join("curves.png")).expect("a curves chart");
    assert!(curves.width() > 1000 && curves.height() > 300);
    let steps_per_epoch = report.history[0].steps;
    assert_eq!(steps_per_epoch, 4, "8 samples in batches of 2");
    // The light head learns from the generator's labels and is scored.
    let light = &report.history[0];
    assert!(light.train_parts[6] > 0.0, "{:?}", light.train_parts);
    assert!(light
        .val_light_accuracy
        .is_some_and(|a| (0.0..=1.0).contains(&a)));

    // Killed one step into the second epoch: only epoch 0 was checkpointed.
    let killed = dir.path().join("killed");
    let err = train(
        &config,
        &options(&killed, false, Some(steps_per_epoch + 1)),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(matches!(err, TrainError::Interrupted { .. }), "{err}");
    assert_eq!(read_metrics(&killed).unwrap().len(), 1);
    train(&config, &options(&killed, true, None), &mut |_| {}).unwrap();

    // Killed two steps into the second epoch by a run that checkpoints
    // after every step: it resumes from within the epoch.
    let mut every_step = config.clone();
    every_step.recipe.checkpoint_minutes = 0.0;
    let killed_within = dir.path().join("killed_within");
    train(
        &every_step,
        &options(&killed_within, false, Some(steps_per_epoch + 2)),
        &mut |_| {},
    )
    .unwrap_err();
    let state: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(killed_within.join("checkpoints/last/state.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(state["next_epoch"], 1);
    assert_eq!(state["epoch_in_progress"]["steps"], 2, "{state}");
    train(
        &every_step,
        &options(&killed_within, true, None),
        &mut |_| {},
    )
    .unwrap();

    let a = read_metrics(&whole).unwrap();
    for resumed in [&killed, &killed_within] {
        let b = read_metrics(resumed).unwrap();
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.steps, y.steps);
            assert!(
                (x.train_loss - y.train_loss).abs() < 1e-5,
                "{}, epoch {}: {} vs {}",
                resumed.display(),
                x.epoch,
                x.train_loss,
                y.train_loss
            );
            assert!(
                (x.val_loss - y.val_loss).abs() < 1e-5,
                "{}, epoch {}: {} vs {}",
                resumed.display(),
                x.epoch,
                x.val_loss,
                y.val_loss
            );
        }
    }
    // Learning happens: the loss on the fixed validation samples ends below
    // that of the network trained at a rate of 0 (the training loss, over
    // shuffled batches, is too noisy to say; so is the validation loss from
    // one epoch of 4 steps to the next).
    let untrained = untrained_val_loss(&config, dir.path());
    assert!(
        a[1].val_loss < untrained,
        "the loss falls from {untrained}: {a:?}"
    );
    // The best checkpoint loads back as a network.
    let network = Network::load(&whole.join("checkpoints/best"), &Device::flex()).unwrap();
    assert_eq!(network.name(), "full");
}

/// Batches of runs of consecutive samples, which share frames: a run killed
/// within an epoch resumes to the same curve, and the validation, on
/// single samples, is that of the network trained.
#[test]
fn batches_of_consecutive_samples_resume_to_the_same_curve() {
    let (_guard, dir, mut config) = tiny_run();
    config.recipe.consecutive_samples = 2;
    config.recipe.checkpoint_minutes = 0.0;
    let whole = dir.path().join("whole");
    let report = train(&config, &options(&whole, false, None), &mut |_| {}).unwrap();
    assert_eq!(report.history[0].steps, 4, "8 samples in batches of 2");
    let killed = dir.path().join("killed");
    train(&config, &options(&killed, false, Some(6)), &mut |_| {}).unwrap_err();
    train(&config, &options(&killed, true, None), &mut |_| {}).unwrap();
    let (a, b) = (
        read_metrics(&whole).unwrap(),
        read_metrics(&killed).unwrap(),
    );
    assert_eq!(a.len(), 2);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x.train_loss - y.train_loss).abs() < 1e-5, "{a:?}\n{b:?}");
        assert!((x.val_loss - y.val_loss).abs() < 1e-5, "{a:?}\n{b:?}");
    }
    let mut single = config.clone();
    single.recipe.consecutive_samples = 1;
    let other = train(
        &single,
        &options(&dir.path().join("single"), false, None),
        &mut |_| {},
    )
    .unwrap();
    assert!(
        (other.history[0].train_loss - a[0].train_loss).abs() > 1e-6,
        "the runs are batched alike"
    );
}

#[test]
fn a_fine_tune_starts_a_fresh_run_from_the_saved_weights() {
    let (_guard, dir, mut config) = tiny_run();
    config.recipe.max_epochs = 1;
    let base = dir.path().join("base");
    let trained = train(&config, &options(&base, false, None), &mut |_| {}).unwrap();

    // At a learning rate of 0 only the batch-norm statistics move: the
    // fine-tune's validation loss is the saved model's, a fresh start's is not.
    config.recipe.learning_rate = 0.0;
    config.recipe.min_learning_rate = 0.0;
    let from = |run: &str, init: Option<&std::path::Path>| TrainOptions {
        init_from: init.map(|p| p.to_path_buf()),
        ..options(&dir.path().join(run), false, None)
    };
    let best = base.join("checkpoints/best");
    let tuned = train(&config, &from("tuned", Some(&best)), &mut |_| {}).unwrap();
    let fresh = train(&config, &from("fresh", None), &mut |_| {}).unwrap();
    assert_eq!(tuned.history[0].epoch, 0, "a new run, not a resumed one");
    let (base, tuned, fresh) = (
        trained.history[0].val_loss,
        tuned.history[0].val_loss,
        fresh.history[0].val_loss,
    );
    assert!(
        (tuned - base).abs() < (fresh - base).abs(),
        "saved {base}, fine-tuned {tuned}, fresh {fresh}"
    );

    // Weights of another kind of network are refused, naming the folder.
    config.model.kind = fusenav_model::ModelKind::Transfuser;
    let err = train(&config, &from("peer", Some(&best)), &mut |_| {}).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("checkpoints/best") && text.contains("Transfuser"),
        "{text}"
    );

    // A calibration of the scorers takes the saved network whatever variant
    // the config names: the run's network is the saved full one. At a rate
    // of 0 it is the saved one: the frozen branches' batch norms kept their
    // running statistics.
    config.model.kind = fusenav_model::ModelKind::Fusion;
    config.model.variant = "no-temporal".into();
    config.recipe.trained_parameters = TrainedParameters::Reliability;
    let calibrated = train(&config, &from("calibrated", Some(&best)), &mut |_| {}).unwrap();
    assert_eq!(calibrated.history.len(), 1);
    let saved = Network::load(
        &dir.path().join("calibrated/checkpoints/best"),
        &Device::flex(),
    )
    .unwrap();
    assert_eq!(saved.info().variant, "full");
    // Inference on the batch norms' running statistics: the same plan.
    let plan = |dir: &std::path::Path| {
        let network = Network::load(dir, &Device::flex()).unwrap();
        let (_, batch) = full_network_and_batch(&config, &Device::flex());
        let (nav, _) = fusenav_train::batch::split(batch, &Device::flex()).unwrap();
        let waypoints = network.forward(&nav).waypoints;
        waypoints.into_data().try_to_vec::<f32>().unwrap()
    };
    assert_eq!(
        plan(&dir.path().join("calibrated/checkpoints/best")),
        plan(&best),
        "the calibration at a rate of 0 changed the network"
    );
}

#[test]
fn a_non_finite_loss_stops_the_run_and_keeps_the_last_checkpoint() {
    let (_guard, dir, mut config) = tiny_run();
    config.recipe.max_epochs = 1;
    let run = dir.path().join("run");
    train(&config, &options(&run, false, None), &mut |_| {}).unwrap();
    let checkpoint = run.join("checkpoints/last/model.bpk");
    let before = std::fs::read(&checkpoint).unwrap();

    config.recipe.max_epochs = 3;
    config.recipe.learning_rate = 1e12;
    config.recipe.min_learning_rate = 1e12;
    let err = train(&config, &options(&run, true, None), &mut |_| {}).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, TrainError::NonFinite { .. }), "{text}");
    assert!(
        text.contains("at step") && text.contains("checkpoints/last"),
        "{text}"
    );
    assert_eq!(
        std::fs::read(&checkpoint).unwrap(),
        before,
        "the last good checkpoint is untouched"
    );
}

#[test]
fn data_parallel_training_splits_each_batch_over_the_devices() {
    let (_guard, dir, config) = tiny_run();
    let single = train(
        &config,
        &options(&dir.path().join("one"), false, None),
        &mut |_| {},
    )
    .unwrap();
    // Two replicas of the flex device: the split, the threads and the
    // gradient sum run as they would on two GPUs.
    let two = TrainOptions {
        replicas: vec![Device::flex()],
        ..options(&dir.path().join("two"), false, None)
    };
    let parallel = train(&config, &two, &mut |_| {}).unwrap();
    let (a, b) = (&single.history, &parallel.history);
    assert_eq!(a.len(), b.len());
    assert_eq!(a[0].steps, b[0].steps, "the same optimiser steps");
    // On the validation frames (the training loss of 8 augmented samples
    // moves with the draws of the augmentations more than 4 steps lower it),
    // against the network trained at a rate of 0: from one epoch of 4 steps
    // to the next, the loss is as noisy.
    let untrained = untrained_val_loss(&config, dir.path());
    assert!(
        b[1].val_loss < untrained,
        "the loss falls from {untrained}: {a:?} {b:?}"
    );
    // Batch norm sees each device's share alone, so the curves are close, not equal.
    for (x, y) in a.iter().zip(b) {
        assert!(
            (x.train_loss - y.train_loss).abs() < 0.25 * x.train_loss,
            "{x:?} {y:?}"
        );
    }
    Network::load(&dir.path().join("two/checkpoints/best"), &Device::flex()).unwrap();
}

/// The gradients of a batch split over two replicas are the share-weighted
/// sum of the same two shares' gradients computed one after another on one
/// device, to float rounding: a dropped, doubled or unweighted replica
/// fails it (the end-to-end test above only bounds the loss curves).
#[test]
fn data_parallel_gradients_are_the_weighted_sum_of_the_shares() {
    let (_guard, _dir, config) = tiny_run();
    let device = Device::flex().autodiff();
    let (network, batch) = full_network_and_batch(&config, &device);
    let weights = &config.loss;
    let gradients = |batch: &[Prepared], replicas: &[Device]| {
        batch_gradients(
            &network,
            batch.to_vec(),
            &device,
            replicas,
            weights,
            Default::default(),
        )
        .unwrap()
    };
    let (loss, _, split) = gradients(&batch, &[Device::flex().autodiff()]);
    let (first_loss, _, first) = gradients(&batch[..2], &[]);
    let (second_loss, _, second) = gradients(&batch[2..], &[]);
    let expected_loss = 0.5 * (first_loss + second_loss);
    assert!(
        (loss - expected_loss).abs() <= 1e-5 * expected_loss.abs(),
        "{loss} against {expected_loss}"
    );
    let Network::Fusion { model, .. } = &network else {
        unreachable!()
    };
    let mut compare = CompareGradients {
        split,
        shares: [first, second],
        compared: 0,
        worst: (0.0, String::new()),
    };
    model.visit(&mut compare);
    assert!(
        compare.compared > 50,
        "{} parameters compared",
        compare.compared
    );
    assert!(
        compare.worst.0 < 1e-4,
        "largest relative difference {} in {}",
        compare.worst.0,
        compare.worst.1
    );
}

/// A freshly initialised full network without dropout (so that two
/// forwards differentiate the same function) and a batch of 4 of the
/// config's training samples prepared for it.
fn full_network_and_batch(config: &TrainConfig, device: &Device) -> (Network, Vec<Prepared>) {
    let mut net_config = FusionNetConfig::variant(Variant::Full).with_motion_history(Some(MOTIONS));
    net_config.image.dropout = 0.0;
    let network = Network::Fusion {
        model: net_config.init(device).unwrap(),
        config: net_config.clone(),
        variant: Variant::Full,
    };
    let set = SampleSet::open(&config.dataset, Part::Train).unwrap();
    let preprocess = network.preprocess_config();
    let batch: Vec<Prepared> = (0..4)
        .map(|i| {
            prepare(
                &set.load(i).unwrap(),
                net_config.temporal.steps,
                &preprocess,
            )
            .unwrap()
        })
        .collect();
    (network, batch)
}

/// `trained_parameters = "reliability"` takes the gradients of the
/// reliability scorers and of nothing else, and `train` refuses a network
/// without scorers before its first step.
#[test]
fn training_the_reliability_alone_takes_only_the_scorers_gradients() {
    let (_guard, dir, config) = tiny_run();
    let device = Device::flex().autodiff();
    let (network, batch) = full_network_and_batch(&config, &device);
    let Network::Fusion { model, .. } = &network else {
        unreachable!()
    };
    let with_gradients = |trained: TrainedParameters| {
        let (_, _, grads) =
            batch_gradients(&network, batch.clone(), &device, &[], &config.loss, trained).unwrap();
        let mut ids = ParamIds::having(grads);
        model.visit(&mut ids);
        ids.ids
    };
    let mut scorers = ParamIds::default();
    model.fusion.reliability().unwrap().visit(&mut scorers);
    assert!(scorers.ids.len() >= 8, "{:?}", scorers.ids);
    assert_eq!(with_gradients(TrainedParameters::Reliability), scorers.ids);
    assert!(with_gradients(TrainedParameters::All).len() > 10 * scorers.ids.len());

    let mut fixed = config.clone();
    fixed.model.variant = "fixed-fusion".into();
    fixed.recipe.trained_parameters = TrainedParameters::Reliability;
    let error = train(
        &fixed,
        &options(&dir.path().join("fixed"), false, None),
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        error.contains("config.toml") && error.contains("fixed-fusion network has none"),
        "{error}"
    );
}

/// The parameters a module holds (with a gradient in `grads`, where given).
#[derive(Default)]
struct ParamIds {
    grads: Option<GradientsParams>,
    ids: Vec<String>,
}

impl ParamIds {
    fn having(grads: GradientsParams) -> Self {
        Self {
            grads: Some(grads),
            ids: Vec::new(),
        }
    }
}

impl ModuleVisitor for ParamIds {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let held = self
            .grads
            .as_ref()
            .is_none_or(|g| g.get::<D>(param.id).is_some());
        if held {
            self.ids.push(param.id.to_string());
        }
    }
}

/// Per parameter: the largest difference between the split gradient and
/// the mean of the shares', relative to the largest entry of the latter.
struct CompareGradients {
    split: GradientsParams,
    shares: [GradientsParams; 2],
    compared: usize,
    worst: (f32, String),
}

impl ModuleVisitor for CompareGradients {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let [first, second] = &self.shares;
        let split = self.split.get::<D>(param.id);
        let (Some(a), Some(b)) = (first.get::<D>(param.id), second.get::<D>(param.id)) else {
            assert!(
                split.is_none(),
                "{}: a split gradient the shares lack",
                param.id
            );
            return;
        };
        let split = split.unwrap_or_else(|| panic!("{}: no split gradient", param.id));
        let expected = (a + b) * 0.5;
        let scale = expected.clone().abs().max().into_scalar::<f32>().max(1e-12);
        let difference = (split - expected).abs().max().into_scalar::<f32>();
        let relative = if difference.is_nan() {
            f32::INFINITY
        } else {
            difference / scale
        };
        self.compared += 1;
        if relative > self.worst.0 {
            self.worst = (relative, param.id.to_string());
        }
    }
}

/// Consecutive samples read, augmented and prepared together are the
/// samples prepared apart, to the bit, with the motions registered from the
/// scans or read from the cache: a training batch of runs sees what its
/// samples would have shown one by one.
#[test]
fn a_run_prepared_together_is_its_samples_prepared_apart() {
    use fusenav_data::augment::{augment, AugmentConfig, Augmentation};
    use fusenav_train::batch::{prepare_run, MotionCache};
    use rand::SeedableRng;
    let dir = tempfile::tempdir().unwrap();
    common::tiny_dataset(dir.path());
    let config = common::tiny_config(dir.path());
    let set = SampleSet::open(&config.dataset, Part::Train).unwrap();
    let preprocess = fusenav_points::PreprocessConfig::default();
    let steps = config.dataset.window.history;
    // The geometric augmentations and the shading only: the noise is drawn
    // per scan, and a run draws it once for a frame its samples share.
    let geometric = AugmentConfig {
        flip_prob: 1.0,
        brightness_contrast_prob: 1.0,
        rotate_prob: 1.0,
        scale_prob: 1.0,
        ..AugmentConfig::none()
    };
    let consecutive = |i: usize| {
        let (first, sample) = (set.samples()[i], set.samples()[i + 3]);
        sample.sequence == first.sequence && sample.frame == first.frame + 3
    };
    let start = (0..set.len() - 3)
        .find(|&i| consecutive(i))
        .expect("four consecutive samples");
    let samples = start..start + 4;
    let cache = MotionCache::new(preprocess.registration.clone());
    for cached in [false, true] {
        let mut run = set.load_run(samples.clone()).unwrap();
        if cached {
            cache.fill(&set, samples.start, &mut run.span);
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let augmentation = Augmentation::draw(&geometric, &mut rng);
        augmentation.apply_to_run(&mut run, &mut rng);
        let health = vec![[0.5, 1.0]; run.span.history.len()];
        let together = prepare_run(&run, &health, steps, &preprocess).unwrap();
        assert_eq!(together.len(), samples.len());
        for (j, i) in samples.clone().enumerate() {
            let mut alone = set.load(i).unwrap();
            if cached {
                cache.fill(&set, i, &mut alone);
            }
            augment(
                &mut alone,
                &geometric,
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(9),
            );
            let apart = prepare(&alone, steps, &preprocess).unwrap();
            let sample = &together[j];
            assert!(sample.input == apart.input, "sample {i}, cached {cached}");
            assert!(sample.input.motions.iter().flatten().count() >= 3);
            assert_eq!(sample.targets.waypoints, apart.targets.waypoints);
            assert_eq!(sample.targets.bev, apart.targets.bev);
            assert_eq!(sample.targets.health, [0.5, 1.0]);
            assert_eq!(sample.follows_previous, j > 0);
        }
    }
}

#[test]
fn cached_motions_are_the_registered_ones_and_move_with_a_flip() {
    use fusenav_data::augment::flip;
    use fusenav_train::batch::MotionCache;
    let dir = tempfile::tempdir().unwrap();
    common::tiny_dataset(dir.path());
    let config = common::tiny_config(dir.path());
    let set = SampleSet::open(&config.dataset, Part::Train).unwrap();
    let preprocess = fusenav_points::PreprocessConfig::default();
    let cache = MotionCache::new(preprocess.registration.clone());
    let steps = config.dataset.window.history;
    let mut registered = 0;
    // Twice over: the second pass reads what the first registered.
    for i in (0..set.len()).chain(0..set.len()) {
        let plain = set.load(i).unwrap();
        let mut cached = plain.clone();
        cache.fill(&set, i, &mut cached);
        let motions = |s: &fusenav_data::SampleData| {
            NavSample::from_sample(s, steps, &preprocess)
                .unwrap()
                .motions
        };
        assert_eq!(motions(&cached), motions(&plain), "sample {i}");
        registered += motions(&plain).iter().flatten().count();
        // Registering mirrored scans gives the mirrored motion, to within
        // the registration's own error (about 1 cm a frame: the voxel grid
        // does not mirror).
        let (mut flipped_plain, mut flipped_cached) = (plain.clone(), cached.clone());
        flip(&mut flipped_plain);
        flip(&mut flipped_cached);
        for (a, b) in motions(&flipped_cached)
            .iter()
            .zip(&motions(&flipped_plain))
        {
            let (Some(a), Some(b)) = (a, b) else {
                assert_eq!(a.is_some(), b.is_some());
                continue;
            };
            for (k, (x, y)) in a.iter().zip(b).enumerate() {
                let tolerance = if k < 3 { 0.02 } else { 2e-3 };
                assert!((x - y).abs() < tolerance, "sample {i}: {a:?} vs {b:?}");
            }
        }
    }
    assert!(registered > set.len(), "{registered} motions registered");
}

/// Each sample's registered motions, as a sample holds them.
type Motions = Option<Vec<Option<fusenav_core::nav::RelativePose>>>;

/// The tiny dataset's training part in `dir`, every sample's motions
/// registered (as the default preprocessing does) and saved to
/// `dir/motions.json`: the set, the registration, the motions as filled
/// and the file.
fn saved_motions(
    dir: &std::path::Path,
) -> (
    SampleSet,
    fusenav_points::RegistrationConfig,
    Vec<Motions>,
    std::path::PathBuf,
) {
    use fusenav_train::batch::MotionCache;
    common::tiny_dataset(dir);
    let config = common::tiny_config(dir);
    let set = SampleSet::open(&config.dataset, Part::Train).unwrap();
    let registration = fusenav_points::PreprocessConfig::default().registration;
    let cache = MotionCache::new(registration.clone());
    let filled = (0..set.len())
        .map(|i| {
            let mut sample = set.load(i).unwrap();
            cache.fill(&set, i, &mut sample);
            sample.registered_motion
        })
        .collect();
    let path = dir.join("motions.json");
    cache.save(&set, &path).unwrap();
    (set, registration, filled, path)
}

#[test]
fn saved_motions_are_read_back_by_a_later_run_with_the_same_registration_only() {
    use fusenav_train::batch::MotionCache;
    let dir = tempfile::tempdir().unwrap();
    let (set, registration, filled, path) = saved_motions(dir.path());

    let later = MotionCache::new(registration.clone());
    let read = later.load(&set, &path).unwrap();
    assert!(read > set.len(), "{read} motions read back");
    for (i, motions) in filled.iter().enumerate() {
        let mut sample = set.load(i).unwrap();
        later.fill(&set, i, &mut sample);
        assert_eq!(&sample.registered_motion, motions, "sample {i}");
    }
    // Another registration's motions are not reused.
    let coarser = fusenav_points::RegistrationConfig {
        source_voxel_m: registration.source_voxel_m * 2.0,
        ..registration.clone()
    };
    assert_eq!(MotionCache::new(coarser).load(&set, &path).unwrap(), 0);
    let absent = dir.path().join("none.json");
    assert_eq!(later.load(&set, &absent).unwrap(), 0);
    std::fs::write(&path, b"{\"registration\": 3").unwrap();
    let err = later.load(&set, &path).unwrap_err().to_string();
    assert!(err.starts_with(&path.display().to_string()), "{err}");
}

/// A sequence generated again in place (its scans written anew) is
/// registered again: its saved motions are of another world.
#[test]
fn saved_motions_of_rewritten_scans_are_not_reused() {
    use fusenav_train::batch::MotionCache;
    let dir = tempfile::tempdir().unwrap();
    let (set, registration, _, path) = saved_motions(dir.path());
    let read_back = || {
        MotionCache::new(registration.clone())
            .load(&set, &path)
            .unwrap()
    };
    let all = read_back();
    assert!(all > set.len(), "{all} motions read back");
    // One scan of the first sampled sequence written again (same bytes, a
    // later time): that sequence's motions are dropped, the others kept.
    let sequence = set.sequence(&set.samples()[0]);
    let scan = &sequence.frames[0].scan;
    let bytes = std::fs::read(scan).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(20));
    std::fs::write(scan, bytes).unwrap();
    let kept = read_back();
    assert!(kept < all, "{kept} of {all} motions reused");
    // The tiny dataset trains on three sequences.
    assert!(kept > 0, "the other sequences' motions were dropped too");
}
