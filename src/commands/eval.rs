//! `fusenav eval`: models (checkpoint folders, or the baselines `cv`, `ca`,
//! `arc`, `oracle`) on one part of a dataset, clean and under
//! corruptions, as Markdown tables, JSON, KITTI pose files and pictures.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context;
use burn::prelude::Device;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use fusenav_core::nav::HORIZON;
use fusenav_core::se3::cam0_pose_from_velo_pose;
use fusenav_data::corrupt::{Corruption, SEVERITIES};
use fusenav_data::SampleSet;
use fusenav_eval::baseline::Baseline;
use fusenav_eval::conditions::{
    is_causal, is_sign_decided, light_changes, PaperScenario, Scenario,
};
use fusenav_eval::evaluate::SequenceOdometry;
use fusenav_eval::report::summary_table;
use fusenav_eval::robustness::{corruption_robustness, scenario_robustness};
use fusenav_eval::{evaluate, EvalOptions, EvalResult, Predictor};
use fusenav_kitti::dataset::{DatasetConfig, Part, Split};
use fusenav_kitti::sidecar::{DriveReason, ExpertRecord, FrameRecord};
use fusenav_model::{Network, NetworkPredictor};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use super::{DeviceArg, PartName, SplitName};

#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// A checkpoint folder (e.g. models/full) or a baseline: `cv`, `ca`, `arc`, `oracle`; repeat for several.
    #[arg(long = "model", required = true)]
    models: Vec<String>,
    /// Dataset root: a KITTI odometry folder (generated or real).
    #[arg(long, default_value = "data/synth")]
    data: PathBuf,
    /// Named split: gt or paper.
    #[arg(long, value_enum, default_value = "gt")]
    split: SplitName,
    /// Part of the split: train, val or test.
    #[arg(long, value_enum, default_value = "test")]
    part: PartName,
    /// `all`, `none`, or a comma-separated list (e.g. lidar_fog,darkness).
    #[arg(long, value_delimiter = ',', default_value = "none", value_parser = corruption_choice())]
    corruptions: Vec<CorruptionChoice>,
    /// Severities of each corruption.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1,2,3,4,5",
        value_parser = clap::value_parser!(u8)
            .range(i64::from(*SEVERITIES.start())..=i64::from(*SEVERITIES.end()))
    )]
    severities: Vec<u8>,
    /// Evaluate at most this many samples.
    #[arg(long)]
    max_samples: Option<usize>,
    /// Report folder.
    #[arg(long, default_value = "reports/eval")]
    out: PathBuf,
    #[command(flatten)]
    device: DeviceArg,
}

/// An item of `--corruptions`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum CorruptionChoice {
    All,
    None,
    One(Corruption),
}

/// `all`, `none` or a corruption's name.
fn corruption_choice() -> impl TypedValueParser<Value = CorruptionChoice> {
    let names = ["all", "none"]
        .into_iter()
        .chain(Corruption::ALL.iter().map(|c| c.name()));
    PossibleValuesParser::new(names).map(|name| match name.as_str() {
        "all" => CorruptionChoice::All,
        "none" => CorruptionChoice::None,
        name => CorruptionChoice::One(name.parse().expect("clap passes only the possible values")),
    })
}

/// The corruptions of the list: every one for `all`, none for `none`, else
/// those named, each once.
fn corruptions(choices: &[CorruptionChoice]) -> Vec<Corruption> {
    if choices.contains(&CorruptionChoice::All) {
        return Corruption::ALL.to_vec();
    }
    let mut list = Vec::new();
    for choice in choices {
        if let CorruptionChoice::One(c) = *choice {
            if !list.contains(&c) {
                list.push(c);
            }
        }
    }
    list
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

/// "frames 2-179 (178)": the frames an odometry estimate covers.
fn frame_range(odometry: &SequenceOdometry) -> String {
    let last = odometry.first_frame + odometry.frames.saturating_sub(1);
    format!(
        "frames {}-{last} ({})",
        odometry.first_frame, odometry.frames
    )
}

/// Per model, the metrics over the frames of each reason the expert driver
/// labelled, over the causal frames and the others (SPEC §7), and over
/// those the past motion or a speed sign decides (generated data only;
/// empty elsewhere).
fn reason_tables(results: &[ModelResults]) -> String {
    let mut md = String::new();
    let causal = |f: &fusenav_eval::FrameResult| {
        f.tags
            .as_ref()
            .and_then(|t| is_causal(t, &f.waypoints_true))
    };
    for r in results {
        let mut rows: Vec<_> = DriveReason::ALL
            .iter()
            .filter_map(|&reason| {
                r.clean
                    .summary(|f| {
                        f.tags
                            .as_ref()
                            .and_then(|t| t.expert.as_ref())
                            .is_some_and(|e| e.reason == reason)
                    })
                    .map(|summary| (reason.name().to_string(), summary))
            })
            .collect();
        for (label, wanted) in [("causal", true), ("not causal", false)] {
            if let Some(summary) = r.clean.summary(|f| causal(f) == Some(wanted)) {
                rows.push((label.to_string(), summary));
            }
        }
        // The frames whose path the ego's own past motion does not tell.
        if let Some(summary) = r.clean.summary(|f| f.tags.is_some() && !f.extrapolable) {
            rows.push(("not extrapolable".to_string(), summary));
        }
        let sign_decided =
            |f: &fusenav_eval::FrameResult| f.tags.as_ref().and_then(is_sign_decided) == Some(true);
        if let Some(summary) = r.clean.summary(sign_decided) {
            rows.push(("speed sign within 2 s".to_string(), summary));
        }
        let changing: BTreeSet<(&str, usize)> = light_changing_frames(&r.clean.frames);
        if let Some(summary) = r
            .clean
            .summary(|f| changing.contains(&(f.sequence.as_str(), f.frame)))
        {
            rows.push(("light changes within 2 s".to_string(), summary));
        }
        if !rows.is_empty() {
            let _ = writeln!(md, "### {}\n\n{}", r.model, summary_table(&rows));
        }
    }
    md
}

/// The frames of `frames` whose light ahead changes within the waypoints'
/// horizon, by the labels of the frames that follow them (those evaluated).
fn light_changing_frames(frames: &[fusenav_eval::FrameResult]) -> BTreeSet<(&str, usize)> {
    let labels: BTreeMap<(&str, usize), &ExpertRecord> = frames
        .iter()
        .filter_map(|f| {
            Some((
                (f.sequence.as_str(), f.frame),
                f.tags.as_ref()?.expert.as_ref()?,
            ))
        })
        .collect();
    labels
        .iter()
        .filter(|(&(sequence, frame), now)| {
            let later = (1..=HORIZON).map_while(|k| labels.get(&(sequence, frame + k)).copied());
            light_changes(now, later)
        })
        .map(|(&key, _)| key)
        .collect()
}

/// A results file: each evaluated frame's scenario tags once, then every
/// model's results (clean and under each corruption).
#[derive(Serialize)]
pub struct ResultsFile<'a> {
    pub frames: Vec<FrameTags<'a>>,
    pub models: Vec<&'a ModelResults>,
}

#[derive(Serialize)]
pub struct FrameTags<'a> {
    pub sequence: &'a str,
    pub frame: usize,
    pub tags: &'a FrameRecord,
}

impl<'a> ResultsFile<'a> {
    pub fn new(models: impl IntoIterator<Item = &'a ModelResults>) -> Self {
        let models: Vec<&ModelResults> = models.into_iter().collect();
        let mut frames = BTreeMap::new();
        let results = models
            .iter()
            .flat_map(|m| std::iter::once(&m.clean).chain(&m.corrupted));
        for frame in results.flat_map(|r| &r.frames) {
            if let Some(tags) = &frame.tags {
                frames
                    .entry((frame.sequence.as_str(), frame.frame))
                    .or_insert(tags);
            }
        }
        Self {
            frames: frames
                .into_iter()
                .map(|((sequence, frame), tags)| FrameTags {
                    sequence,
                    frame,
                    tags,
                })
                .collect(),
            models,
        }
    }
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
                    "{}: t_rel {:.2} %, r_rel {:.3} deg/100 m, ATE {:.3} m over {}",
                    o.sequence,
                    rel.t_rel_percent,
                    rel.r_rel_deg_per_100m,
                    o.ate_m,
                    frame_range(o)
                ),
                None => format!(
                    "{}: ATE {:.3} m over {} (too short for 100 m segments)",
                    o.sequence,
                    o.ate_m,
                    frame_range(o)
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
    let reasons = reason_tables(results);
    if !reasons.is_empty() {
        let _ = writeln!(
            md,
            "## By the expert's reason (what the generated driver did and why)\n\n{reasons}"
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
            if let Some(table) = reliability_table(r) {
                let _ = writeln!(md, "{table}");
            }
        }
    }
    md
}

/// The mean health of each sensor beside the model's reliability scores
/// and fusion weights, clean and under each corruption; `None` for a model
/// without reliability scores.
fn reliability_table(r: &ModelResults) -> Option<String> {
    let pair = |p: [f64; 2]| format!("{:.2} / {:.2}", p[0], p[1]);
    let clean = r.clean.overall()?;
    clean.reliability?;
    let mut table = String::from(
        "| | health cam / LiDAR | reliability cam / LiDAR | weights cam / LiDAR |\n|---|---|---|---|\n",
    );
    let rows =
        std::iter::once(("clean".to_string(), clean)).chain(r.corrupted.iter().filter_map(|c| {
            let (name, severity) = c.corruption.as_ref()?;
            Some((format!("{name}@{severity}"), c.overall()?))
        }));
    for (name, s) in rows {
        let _ = writeln!(
            table,
            "| {name} | {} | {} | {} |",
            pair(s.health),
            s.reliability.map_or("-".into(), pair),
            s.fusion_weights.map_or("-".into(), pair)
        );
    }
    Some(table)
}

/// Where a model's estimated trajectory of a sequence is written: the file
/// names the frames it covers, as it holds no pose for the frames that
/// were not predicted.
pub fn trajectory_path(out: &Path, model: &str, odometry: &SequenceOdometry) -> PathBuf {
    let last = odometry.first_frame + odometry.frames.saturating_sub(1);
    out.join("trajectories")
        .join(model.replace(' ', "_"))
        .join(format!(
            "{}_frames_{}-{last}.txt",
            odometry.sequence, odometry.first_frame
        ))
}

/// Each model's estimated trajectories in KITTI pose format, in the frame of
/// the sequence's `poses/NN.txt` (its lines `first + 1..=last + 1` are the
/// matching ground truth).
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
            let cam0: Vec<_> = odometry
                .estimate
                .iter()
                .map(|p| cam0_pose_from_velo_pose(p, &tr))
                .collect();
            fusenav_kitti::poses::write_poses(&trajectory_path(out, &r.model, odometry), &cam0)?;
        }
    }
    Ok(())
}

/// The models' `labels`, each one that several share followed by the
/// folder's name as given on the command line (`names`), and by its place
/// where that is shared too: the report's rows and the trajectories'
/// folders are one per model.
fn distinct_labels(labels: &[String], names: &[String]) -> Vec<String> {
    let count = |all: &[String], label: &String| all.iter().filter(|l| *l == label).count();
    let named: Vec<String> = labels
        .iter()
        .zip(names)
        .map(|(label, name)| {
            let folder = Path::new(name).file_name().map(|f| f.to_string_lossy());
            match folder {
                Some(folder) if count(labels, label) > 1 && folder != label.as_str() => {
                    format!("{label} ({folder})")
                }
                _ => label.clone(),
            }
        })
        .collect();
    named
        .iter()
        .enumerate()
        .map(|(k, label)| {
            if count(&named, label) > 1 {
                format!("{label} #{}", k + 1)
            } else {
                label.clone()
            }
        })
        .collect()
}

pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    let device = &args.device.device()?;
    let models = args
        .models
        .iter()
        .map(|m| match Baseline::from_key(m) {
            Some(_) => Model::load(m, device),
            None => Model::load(&super::resolve(Path::new(m))?.to_string_lossy(), device),
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let data = super::resolve(&args.data).context("finding the dataset root")?;
    let set = open_part(&data, &args.split.into(), args.part.into())?;
    let mut results = evaluate_models(
        &models,
        &set,
        &corruptions(&args.corruptions),
        &args.severities,
        args.max_samples,
        device,
    )?;
    let labels: Vec<String> = results.iter().map(|r| r.model.clone()).collect();
    for (r, label) in results
        .iter_mut()
        .zip(distinct_labels(&labels, &args.models))
    {
        r.model = label;
    }
    let md = report(&results);
    println!("{md}");
    let write = |name: &str, bytes: &[u8]| super::write_file(&args.out, name, bytes);
    write("report.md", md.as_bytes())?;
    write(
        "results.json",
        &serde_json::to_vec_pretty(&ResultsFile::new(&results))?,
    )?;
    write_trajectories(&results, &set, &args.out)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        eval: EvalArgs,
    }

    fn parse(args: &[&str]) -> Result<EvalArgs, clap::Error> {
        Cli::try_parse_from(["eval", "--model", "cv"].iter().chain(args)).map(|cli| cli.eval)
    }

    #[test]
    fn models_that_share_a_label_are_told_apart_by_their_folders() {
        let strings = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let labels = strings(&["full", "lidar-only", "full", "constant velocity", "full"]);
        let names = strings(&[
            "models/full-seed2024-calibrated",
            "models/lidar-only",
            "models/full",
            "cv",
            "runs/x/full",
        ]);
        assert_eq!(
            distinct_labels(&labels, &names),
            strings(&[
                "full (full-seed2024-calibrated)",
                "lidar-only",
                "full #3",
                "constant velocity",
                "full #5",
            ])
        );
        // Labels that differ stay as they are.
        let apart = strings(&["full", "lidar-only"]);
        assert_eq!(distinct_labels(&apart, &apart), apart);
    }

    #[test]
    fn corruptions_are_all_none_or_a_list() {
        let list = |args: &[&str]| corruptions(&parse(args).unwrap().corruptions);
        assert_eq!(list(&[]), Vec::new());
        assert_eq!(list(&["--corruptions", "none"]), Vec::new());
        assert_eq!(list(&["--corruptions", "all"]), Corruption::ALL.to_vec());
        assert_eq!(
            list(&["--corruptions", "lidar_fog,darkness,lidar_fog"]),
            vec![Corruption::LidarFog, Corruption::Darkness]
        );
        let err = parse(&["--corruptions", "lidar_fog,fog"]).unwrap_err();
        assert_eq!(err.kind(), clap::error::ErrorKind::InvalidValue);
        assert!(err.to_string().contains("camera_fog, camera_rain"), "{err}");
        let err = parse(&["--severities", "1,6"]).unwrap_err();
        assert_eq!(err.kind(), clap::error::ErrorKind::ValueValidation);
    }
}
