use std::path::{Path, PathBuf};

use burn::prelude::Device;
use fusenav_train::trainer::StepProgress;
use fusenav_train::{train, TrainConfig, TrainOptions};
use indicatif::{ProgressBar, ProgressStyle};

pub struct TrainArgs {
    pub config: PathBuf,
    pub data: Option<PathBuf>,
    pub run: Option<PathBuf>,
    pub resume: bool,
    pub max_epochs: Option<usize>,
    /// The first trains; each further one takes a share of every batch.
    pub devices: Vec<Device>,
}

/// `runs/<config file stem>` unless given.
fn run_dir(config: &Path, run: Option<PathBuf>) -> PathBuf {
    run.unwrap_or_else(|| {
        let stem = config.file_stem().and_then(|s| s.to_str()).unwrap_or("run");
        PathBuf::from("runs").join(stem)
    })
}

pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    let mut config = TrainConfig::read(&args.config)?;
    if let Some(data) = args.data {
        config.dataset.root = data;
    }
    if let Some(max_epochs) = args.max_epochs {
        config.recipe.max_epochs = max_epochs;
    }
    let options = TrainOptions {
        run_dir: run_dir(&args.config, args.run),
        resume: args.resume,
        device: args.devices.first().cloned().unwrap_or_else(Device::flex),
        replicas: args.devices.iter().skip(1).cloned().collect(),
        stop_after_steps: None,
    };
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("epoch {prefix} {bar:30} {pos}/{len} {msg} {elapsed}")
            .expect("valid template"),
    );
    let report = train(&config, &options, &mut |p: &StepProgress| {
        bar.set_prefix(p.epoch.to_string());
        bar.set_length(p.steps_in_epoch as u64);
        bar.set_position(p.step_in_epoch as u64);
        bar.set_message(format!(
            "loss {:.3} lr {:.2e} {:.1} samples/s",
            p.loss, p.learning_rate, p.samples_per_sec
        ));
        if p.step_in_epoch == p.steps_in_epoch {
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
