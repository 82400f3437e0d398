use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use burn::prelude::Device;
use fusenav_train::trainer::StepProgress;
use fusenav_train::{train, TrainConfig, TrainOptions};
use indicatif::{ProgressBar, ProgressStyle};

use super::DeviceArg;

#[derive(clap::Args, Debug)]
#[command(mut_arg("device", |arg| arg.help(
    "cpu (burn's flex backend), or wgpu[:N] / cuda[:N] when built with that feature; \
     a comma-separated list (cuda:0,cuda:1) trains data parallel, each device taking \
     a share of every batch"
)))]
pub struct TrainArgs {
    /// Training config (TOML).
    #[arg(long)]
    config: PathBuf,
    /// Dataset root (overrides the config's): a KITTI odometry folder.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Run folder (default runs/<config name>).
    #[arg(long)]
    run: Option<PathBuf>,
    /// Continue the run from its last checkpoint.
    #[arg(long, conflicts_with = "init_from")]
    resume: bool,
    /// Fine-tune: start a fresh run (epoch 0, new optimiser and schedule)
    /// from the weights of a saved model folder (models/full, or a run's
    /// checkpoints/best) of the config's kind and variant.
    #[arg(long)]
    init_from: Option<PathBuf>,
    /// The epoch budget (overrides the config's `recipe.max_epochs`), to
    /// train peers with the same budget.
    #[arg(long)]
    max_epochs: Option<usize>,
    /// The seed (overrides the config's `recipe.seed`): the same model and
    /// budget again, for the spread over seeds.
    #[arg(long)]
    seed: Option<u64>,
    // The first device trains; each further one takes a share of every batch.
    #[command(flatten)]
    device: DeviceArg,
}

/// `runs/<config file stem>` unless given.
fn run_dir(config: &Path, run: Option<PathBuf>) -> PathBuf {
    run.unwrap_or_else(|| {
        let stem = config.file_stem().and_then(|s| s.to_str()).unwrap_or("run");
        PathBuf::from("runs").join(stem)
    })
}

pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    let devices = args.device.devices()?;
    let mut config = TrainConfig::read(&super::resolve(&args.config)?)?;
    if let Some(data) = args.data {
        config.dataset.root = data;
    }
    // Relative to the working directory, else to the repository, as the config is.
    config.dataset.root =
        super::resolve(&config.dataset.root).context("finding the dataset root")?;
    if let Some(max_epochs) = args.max_epochs {
        config.recipe.max_epochs = max_epochs;
    }
    if let Some(seed) = args.seed {
        config.recipe.seed = seed;
    }
    let options = TrainOptions {
        run_dir: run_dir(&args.config, args.run),
        resume: args.resume,
        init_from: args.init_from,
        device: devices.first().cloned().unwrap_or_else(Device::flex),
        replicas: devices.iter().skip(1).cloned().collect(),
        stop_after_steps: None,
    };
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("epoch {prefix} {bar:30} {pos}/{len} {msg} {elapsed}")
            .expect("valid template"),
    );
    // Where no terminal shows the bar (a run under nohup), a plain line a
    // minute says how the run goes.
    let mut last_line = Instant::now();
    let report = train(&config, &options, &mut |p: &StepProgress| {
        let status = format!(
            "loss {:.3} lr {:.2e} {:.1} samples/s",
            p.loss, p.learning_rate, p.samples_per_sec
        );
        let epoch_done = p.step_in_epoch == p.steps_in_epoch;
        if bar.is_hidden() {
            if epoch_done || last_line.elapsed().as_secs() >= 60 {
                eprintln!(
                    "epoch {} step {}/{} {status}",
                    p.epoch, p.step_in_epoch, p.steps_in_epoch
                );
                last_line = Instant::now();
            }
            return;
        }
        bar.set_prefix(p.epoch.to_string());
        bar.set_length(p.steps_in_epoch as u64);
        bar.set_position(p.step_in_epoch as u64);
        bar.set_message(status);
        if epoch_done {
            bar.println(format!("epoch {} trained: loss {:.3}", p.epoch, p.loss));
        }
    })?;
    bar.finish_and_clear();
    for e in &report.history {
        println!(
            "epoch {:>3}: train {:.3} val {:.3}  NA {:.1}%  ADE {:.2} m  LP@1 {}  {:.1} samples/s, data wait {:.0}%",
            e.epoch,
            e.train_loss,
            e.val_loss,
            100.0 * e.val_na,
            e.val_ade_m,
            e.val_lp1_m.map_or("-".into(), |v| format!("{v:.3} m")),
            e.samples_per_sec,
            100.0 * e.data_wait_share
        );
    }
    println!(
        "{}: stopped by {:?}; best epoch {:?} (val loss {:?}); {} parameters",
        report.run_dir.display(),
        report.stop,
        report.best_epoch,
        report.best_val_loss,
        report.parameters
    );
    Ok(())
}
