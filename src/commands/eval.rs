//! `fusenav eval`: models (checkpoint folders, or `cv` / `arc` for the
//! constant-velocity and goal-arc baselines) on one part of a dataset, clean and under
//! corruptions, as Markdown tables, JSON, KITTI pose files and pictures.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context;
use burn::prelude::Device;
use fusenav_core::se3::cam0_pose_from_velo_pose;
use fusenav_data::corrupt::Corruption;
use fusenav_data::SampleSet;
use fusenav_eval::baseline::Baseline;
use fusenav_eval::conditions::{PaperScenario, Scenario};
use fusenav_eval::report::summary_table;
use fusenav_eval::robustness::{corruption_robustness, scenario_robustness};
use fusenav_eval::{evaluate, EvalOptions, EvalResult, Predictor};
use fusenav_kitti::dataset::{DatasetConfig, Part, Split};
use fusenav_model::{Network, NetworkPredictor};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

pub struct EvalArgs {
    pub models: Vec<String>,
    pub data: PathBuf,
    pub split: Split,
    pub part: Part,
    pub corruptions: Vec<Corruption>,
    pub severities: Vec<u8>,
    pub max_samples: Option<usize>,
    pub out: PathBuf,
}

/// A model named on the command line, loaded before any long work starts.
pub enum Model {
    Baseline(Baseline),
    Network(Box<Network>),
}

impl Model {
    pub fn load(name: &str, device: &Device) -> anyhow::Result<Self> {
        if let Some(baseline) = Baseline::from_key(name) {
            return Ok(Model::Baseline(baseline));
        }
        let dir = PathBuf::from(name);
        let network = Network::load(&dir, device)
            .with_context(|| format!("loading the model at {}", dir.display()))?;
        Ok(Model::Network(Box::new(network)))
    }

    pub fn label(&self) -> String {
        match self {
            Model::Baseline(baseline) => baseline.name(),
            Model::Network(network) => network.name(),
        }
    }

    fn predictor(&self, device: &Device) -> Box<dyn Predictor> {
        match self {
            Model::Baseline(baseline) => Box::new(*baseline),
            Model::Network(network) => Box::new(NetworkPredictor::new(network, device, 8)),
        }
    }
}

/// Parses `all`, `none` or a comma-separated list of corruption names.
pub fn parse_corruptions(text: &str) -> anyhow::Result<Vec<Corruption>> {
    match text {
        "all" => Ok(Corruption::ALL.to_vec()),
        "none" | "" => Ok(Vec::new()),
        list => list
            .split(',')
            .map(|name| {
                name.trim()
                    .parse::<Corruption>()
                    .map_err(anyhow::Error::msg)
            })
            .collect(),
    }
}

#[derive(Serialize)]
pub struct ModelResults {
    pub model: String,
    pub clean: EvalResult,
    pub corrupted: Vec<EvalResult>,
}

/// Opens the part of the dataset, failing early when it cannot be scored.
pub fn open_part(data: &Path, split: &Split, part: Part) -> anyhow::Result<Arc<SampleSet>> {
    let config = DatasetConfig {
        root: data.to_path_buf(),
        split: split.clone(),
        window: Default::default(),
    };
    let set = SampleSet::open(&config, part)
        .with_context(|| format!("opening the {part} part of {}", data.display()))?;
    anyhow::ensure!(
        !set.is_empty(),
        "{}: the {part} part has no sample to evaluate",
        data.display()
    );
    Ok(Arc::new(set))
}

fn run_one(
    set: &Arc<SampleSet>,
    predictor: &mut dyn Predictor,
    options: &EvalOptions,
    label: &str,
) -> anyhow::Result<EvalResult> {
    let total = options.max_samples.map_or(set.len(), |m| m.min(set.len()));
    let bar = ProgressBar::new(total as u64).with_style(
        ProgressStyle::with_template("eval {msg:30} {bar:30} {pos}/{len} samples {elapsed}")
            .expect("valid template"),
    );
    bar.set_message(label.to_string());
    let result = evaluate(set.clone(), predictor, options, &mut |done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    Ok(result)
}

/// Evaluates every model, clean and under each corruption at each severity.
pub fn evaluate_models(
    models: &[Model],
    set: &Arc<SampleSet>,
    corruptions: &[Corruption],
    severities: &[u8],
    max_samples: Option<usize>,
    device: &Device,
) -> anyhow::Result<Vec<ModelResults>> {
    let mut all = Vec::new();
    for model in models {
        let mut predictor = model.predictor(device);
        let clean_options = EvalOptions {
            max_samples,
            ..EvalOptions::default()
        };
        let clean = run_one(set, predictor.as_mut(), &clean_options, &model.label())?;
        let mut corrupted = Vec::new();
        for &corruption in corruptions {
            for &severity in severities {
                let options = EvalOptions {
                    corruption: Some((corruption, severity)),
                    ..clean_options.clone()
                };
                let label = format!("{} {corruption}@{severity}", model.label());
                corrupted.push(run_one(set, predictor.as_mut(), &options, &label)?);
            }
        }
        all.push(ModelResults {
            model: model.label(),
            clean,
            corrupted,
        });
    }
    Ok(all)
}

/// The Markdown report of the results.
pub fn report(results: &[ModelResults]) -> String {
    let mut md = String::new();
    let overall: Vec<_> = results
        .iter()
        .filter_map(|r| r.clean.overall().map(|s| (r.model.clone(), s)))
        .collect();
    let _ = writeln!(md, "## Overall\n\n{}", summary_table(&overall));
    for r in results {
        let odometry: Vec<String> = r
            .clean
            .odometry
            .iter()
            .map(|o| match &o.relative {
                Some(rel) => format!(
                    "{}: t_rel {:.2} %, r_rel {:.3} deg/100 m, ATE {:.3} m over {} frames",
                    o.sequence, rel.t_rel_percent, rel.r_rel_deg_per_100m, o.ate_m, o.frames
                ),
                None => format!(
                    "{}: ATE {:.3} m over {} frames (too short for 100 m segments)",
                    o.sequence, o.ate_m, o.frames
                ),
            })
            .collect();
        let _ = writeln!(
            md,
            "### Odometry of {}\n\n{}\n",
            r.model,
            odometry.join("\n\n")
        );
    }
    let _ = writeln!(md, "## Scenarios (paper Fig. 3)\n");
    for r in results {
        let rows: Vec<_> = PaperScenario::ALL
            .iter()
            .filter_map(|&s| {
                r.clean
                    .summary(|f| f.tags.as_ref().is_some_and(|t| s.holds(t)))
                    .map(|summary| (s.name().to_string(), summary))
            })
            .chain(Scenario::ADVERSE.iter().filter_map(|&s| {
                r.clean
                    .summary(|f| f.tags.as_ref().is_some_and(|t| s.holds(t)))
                    .map(|summary| (format!("  {}", s.name()), summary))
            }))
            .collect();
        if rows.is_empty() {
            continue;
        }
        let ri = scenario_robustness(&r.clean).map_or("-".into(), |x| format!("{:.3}", x.ri));
        let _ = writeln!(
            md,
            "### {} (scenario RI {ri})\n\n{}",
            r.model,
            summary_table(&rows)
        );
    }
    if results.iter().any(|r| !r.corrupted.is_empty()) {
        let _ = writeln!(md, "## Corruptions\n");
        for r in results {
            let rows: Vec<_> = r
                .corrupted
                .iter()
                .filter_map(|c| {
                    let (name, severity) = c.corruption.as_ref()?;
                    Some((format!("{name}@{severity}"), c.overall()?))
                })
                .collect();
            let ri = corruption_robustness(&r.clean, &r.corrupted)
                .map_or("-".into(), |x| format!("{:.3}", x.ri));
            let _ = writeln!(
                md,
                "### {} (corruption RI {ri})\n\n{}",
                r.model,
                summary_table(&rows)
            );
        }
    }
    md
}

/// Each model's estimated trajectories in KITTI pose format (cam-0 frame).
pub fn write_trajectories(
    results: &[ModelResults],
    set: &SampleSet,
    out: &Path,
) -> anyhow::Result<()> {
    for r in results {
        for odometry in &r.clean.odometry {
            let Some(sample) = set
                .samples()
                .iter()
                .find(|s| set.sequence(s).name == odometry.sequence)
            else {
                continue;
            };
            let Some(calib) = set.sequence(sample).calibration(0) else {
                continue;
            };
            let tr = calib.cam0_from_velo();
            let origin = odometry.ground_truth[0].inverse();
            let cam0: Vec<_> = odometry
                .estimate
                .iter()
                .map(|p| cam0_pose_from_velo_pose(&(origin * p), &tr))
                .collect();
            let name = r.model.replace(' ', "_");
            let path = out
                .join("trajectories")
                .join(name)
                .join(format!("{}.txt", odometry.sequence));
            fusenav_kitti::poses::write_poses(&path, &cam0)?;
        }
    }
    Ok(())
}

pub fn run(args: EvalArgs, device: &Device) -> anyhow::Result<()> {
    let models = args
        .models
        .iter()
        .map(|m| Model::load(m, device))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let set = open_part(&args.data, &args.split, args.part)?;
    let results = evaluate_models(
        &models,
        &set,
        &args.corruptions,
        &args.severities,
        args.max_samples,
        device,
    )?;
    let md = report(&results);
    println!("{md}");
    let write = |name: &str, bytes: &[u8]| super::write_file(&args.out, name, bytes);
    write("report.md", md.as_bytes())?;
    write("results.json", &serde_json::to_vec_pretty(&results)?)?;
    write_trajectories(&results, &set, &args.out)?;
    println!("wrote {}", args.out.display());
    Ok(())
}
