//! The main job: on a fresh clone, generate the test sequences of the
//! default dataset (cached), load the shipped model, evaluate it beside the
//! Table I peers and the baselines (constant velocity, goal arc), and the
//! ablations (without `--quick`), print Table I-style results and write a
//! report folder.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::prelude::Device;
use fusenav_data::corrupt::Corruption;
use fusenav_eval::baseline::Baseline;
use fusenav_eval::draw::{bird_view, camera_view};
use fusenav_eval::report::PAPER_TABLE_I;
use fusenav_kitti::dataset::{Part, Split};
use fusenav_model::Variant;

use super::eval::{evaluate_models, open_part, report, write_trajectories, Model, ModelResults};
use super::DeviceArg;

#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// A short run: one test sequence, 60 samples, no corruptions.
    #[arg(long)]
    quick: bool,
    /// Where the generated dataset lives (reused when present).
    #[arg(long, default_value = "data/synth")]
    data: PathBuf,
    /// The model to evaluate.
    #[arg(long, default_value = "models/full")]
    model: PathBuf,
    /// Report folder.
    #[arg(long, default_value = "reports/demo")]
    out: PathBuf,
    #[command(flatten)]
    device: DeviceArg,
}

/// The default generator config, cut down to the sequences the demo scores.
fn test_sequences_config(quick: bool) -> anyhow::Result<fusenav_synth::SynthConfig> {
    let path = Path::new(super::synth::DEFAULT_CONFIG);
    let mut config = super::synth::load_config(path, None, true)?;
    let keep: Vec<String> = if quick {
        vec!["09".into()]
    } else {
        Split::Gt.sequences(Part::Test)
    };
    config.sequences.retain(|s| keep.contains(&s.id));
    anyhow::ensure!(
        !config.sequences.is_empty(),
        "{}: has no test sequence {keep:?}",
        path.display()
    );
    Ok(config)
}

/// The peers of Table I: their label and their checkpoint folder beside the
/// shipped model's (trained with the same budget, see the README).
const PEERS: [(&str, &str); 3] = [
    ("TransFuser-style peer", "transfuser"),
    ("camera-only", "camera-only"),
    ("LiDAR-only", "lidar-only"),
];

/// The ablations of docs/metrics.md (paper Fig. 2): each switch off in turn,
/// trained with the shipped model's budget, in folders beside it.
const ABLATIONS: [(&str, &str); 4] = [
    ("(a) no Transformer", "no-transformer"),
    ("(b) plain PointNet++", "plain-pointnet"),
    ("(c) fixed fusion", "fixed-fusion"),
    ("(d) no temporal module", "no-temporal"),
];

/// Models found beside the shipped model, with their labels, and the labels
/// of those not found.
struct Found<'a> {
    models: Vec<(&'a str, Model)>,
    missing: Vec<&'a str>,
}

/// Loads the models of `folders` found beside the shipped model.
fn load_beside<'a>(
    folder: &Path,
    folders: &[(&'a str, &str)],
    device: &Device,
) -> anyhow::Result<Found<'a>> {
    let mut found = Vec::new();
    let mut missing = Vec::new();
    for &(label, name) in folders {
        let dir = folder.join(name);
        if dir.is_dir() {
            found.push((label, Model::load(&dir.to_string_lossy(), device)?));
        } else {
            missing.push(label);
        }
    }
    Ok(Found {
        models: found,
        missing,
    })
}

/// The ablation table: NA of each variant and its change from the full model.
fn ablation_table(
    full: &ModelResults,
    ablations: &[(&str, ModelResults)],
    missing: &[&str],
) -> String {
    let mut md = String::from(
        "| variant | NA (%) | change in NA (points) | ADE (m) | LP@1 (m) |\n|---|---|---|---|---|\n",
    );
    let Some(reference) = full.clean.overall() else {
        return md;
    };
    let lp = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.3}"));
    let _ = writeln!(
        md,
        "| full model | {:.1} | | {:.2} | {} |",
        100.0 * reference.navigation.na,
        reference.navigation.ade_m,
        lp(reference.lp1_m)
    );
    for (label, results) in ablations {
        if let Some(s) = results.clean.overall() {
            let _ = writeln!(
                md,
                "| {label} | {:.1} | {:+.1} | {:.2} | {} |",
                100.0 * s.navigation.na,
                100.0 * (s.navigation.na - reference.navigation.na),
                s.navigation.ade_m,
                lp(s.lp1_m)
            );
        }
    }
    for label in missing {
        let _ = writeln!(md, "| {label} | not trained yet | | | |");
    }
    md
}

/// Table I: per model the clean metrics, the robustness indices and (for
/// networks) `fps`, the frames/s streamed through the runtime.
fn table_one(results: &[ModelResults], fps: &[Option<f64>], untrained: &[&str]) -> String {
    let mut md = String::from("| method (measured here) | NA (%) | ADE (m) | LP (m) | LP@1 (m) | scenario RI | corruption RI | FPS |\n|---|---|---|---|---|---|---|---|\n");
    let number = |v: Option<f64>, digits: usize| v.map_or("-".into(), |v| format!("{v:.digits$}"));
    for (r, &fps) in results.iter().zip(fps) {
        if let Some(s) = r.clean.overall() {
            let scenario = fusenav_eval::robustness::scenario_robustness(&r.clean).map(|x| x.ri);
            let corruption =
                fusenav_eval::robustness::corruption_robustness(&r.clean, &r.corrupted)
                    .filter(|_| !r.corrupted.is_empty())
                    .map(|x| x.ri);
            let _ = writeln!(
                md,
                "| {} | {:.1} | {:.2} | {} | {} | {} | {} | {} |",
                r.model,
                100.0 * s.navigation.na,
                s.navigation.ade_m,
                number(s.lp_m, 3),
                number(s.lp1_m, 3),
                number(scenario, 2),
                number(corruption, 2),
                number(fps, 1),
            );
        }
    }
    for peer in untrained {
        let _ = writeln!(md, "| {peer} | not trained yet | | | | | | |");
    }
    md
}

/// Navigation accuracy as bars, one per labelled result, to `path`.
fn write_na_chart(
    title: &str,
    results: &[(String, &ModelResults)],
    path: &Path,
) -> anyhow::Result<()> {
    let bars: Vec<(String, f64)> = results
        .iter()
        .filter_map(|(label, r)| {
            let s = r.clean.overall()?;
            Some((label.clone(), 100.0 * s.navigation.na))
        })
        .collect();
    let chart =
        fusenav_eval::charts::bar_chart(title, "NA (%)", &bars).map_err(anyhow::Error::msg)?;
    fusenav_kitti::image::write_png(path, &chart)?;
    Ok(())
}

/// Draws the test frame with the largest turn, the model's prediction beside the truth.
fn example_pictures(
    results: &ModelResults,
    set: &fusenav_data::SampleSet,
    out: &Path,
) -> anyhow::Result<()> {
    let Some((index, frame)) = results.clean.frames.iter().enumerate().max_by(|a, b| {
        a.1.waypoints_true[9][1]
            .abs()
            .total_cmp(&b.1.waypoints_true[9][1].abs())
    }) else {
        return Ok(());
    };
    let sample = set.load(index)?;
    let predicted = frame.prediction.waypoints;
    if let Some(image) = camera_view(sample.current(), &sample.targets.waypoints, &predicted) {
        fusenav_kitti::image::write_png(&out.join("example_camera.png"), &image)?;
    }
    let bev = bird_view(
        sample.current(),
        &sample.bev,
        &sample.targets.waypoints,
        &predicted,
        sample.targets.goal,
    );
    fusenav_kitti::image::write_png(&out.join("example_bev.png"), &bev)?;
    Ok(())
}

/// The memory study on the first test frame: `memory.{md,json,png}` in
/// `out`, and the table for the report.
fn memory_study(
    set: &fusenav_data::SampleSet,
    out: &Path,
    device: &Device,
) -> anyhow::Result<String> {
    let sample = set.load(0)?;
    let frame = sample.current();
    let (Some(image), Some(scan), Some(projection)) = (
        frame.image.present(),
        frame.scan.present(),
        frame.projection,
    ) else {
        return Ok("The first test frame lacks a sensor: no memory study.\n".into());
    };
    let summaries =
        super::model::summarize_variants(&[Variant::Full], image, scan, &projection, 5, device)?;
    super::model::write_report(&summaries, out)?;
    Ok(summaries
        .first()
        .map(|(_, _, table)| table.to_markdown())
        .unwrap_or_default())
}

/// Closed-loop drives of held-out routes (`configs/drive_routes.toml`) by
/// the expert and the shipped model: one route with `quick`, two without.
fn closed_loop(model: &Model, quick: bool, out: &Path, device: &Device) -> anyhow::Result<String> {
    use fusenav_drive::policy::{DrivingPolicy, Expert, NetworkDriver};
    let Model::Network(network) = model else {
        anyhow::bail!("the demo's first model is a network");
    };
    let routes: Vec<String> = if quick {
        vec!["r0".into()]
    } else {
        vec!["r0".into(), "r2".into()]
    };
    let config = super::drive::routes_config(Path::new("configs/drive_routes.toml"), &routes)?;
    let worlds = super::drive::worlds(&config)?;
    println!("closed-loop driving: routes {}", routes.join(", "));
    let expert = super::drive::drive_all(
        &mut || Ok(Box::new(Expert) as Box<dyn DrivingPolicy>),
        &worlds,
        out,
        false,
        None,
    )?;
    let full = super::drive::drive_all(
        &mut || {
            Ok(Box::new(NetworkDriver::new("full".into(), network, device))
                as Box<dyn DrivingPolicy>)
        },
        &worlds,
        out,
        false,
        None,
    )?;
    let summaries = [
        fusenav_drive::summarise(&expert),
        fusenav_drive::summarise(&full),
    ];
    let routes: Vec<_> = expert.into_iter().chain(full).collect();
    super::drive::write_report(out, &summaries, &routes)?;
    println!(
        "driving score: expert {:.1}, full {:.1}",
        summaries[0].driving_score, summaries[1].driving_score
    );
    let table = super::drive::report(&summaries, &routes);
    Ok(format!(
        "## Closed-loop driving (measured)\n\n{}\nSee drive/ and docs/driving.md.\n",
        table.trim_start_matches("# Closed-loop driving (`fusenav drive`)\n\n")
    ))
}

pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let device = &args.device.device()?;
    // Load the model first: a missing or broken checkpoint fails before any long work.
    let needs = || {
        format!(
            "the demo needs the shipped model at {} (train one with `fusenav train --config configs/train_full.toml`)",
            args.model.display()
        )
    };
    let model_dir = super::resolve(&args.model).with_context(needs)?;
    let model = Model::load(&model_dir.to_string_lossy(), device).with_context(needs)?;
    let folder = model_dir.parent().unwrap_or(Path::new("."));
    let peers = load_beside(folder, &PEERS, device)?;
    let untrained = peers.missing;
    let Found {
        models: ablations,
        missing: ablations_missing,
    } = if args.quick {
        Found {
            models: Vec::new(),
            missing: Vec::new(),
        }
    } else {
        load_beside(folder, &ABLATIONS, device)?
    };
    let mut models = vec![model];
    models.extend(peers.models.into_iter().map(|(_, m)| m));
    models.extend(Baseline::ALL.map(Model::Baseline));
    let config = test_sequences_config(args.quick)?;
    println!(
        "fusenav demo{}: generating (or reusing) {} test frames under {}",
        if args.quick { " --quick" } else { "" },
        config.total_frames(),
        args.data.display()
    );
    super::synth::generate(&config, &args.data)?;
    let split = if args.quick {
        Split::Custom(fusenav_kitti::dataset::CustomSplit {
            train: vec![],
            val: vec![],
            test: vec!["09".into()],
        })
    } else {
        Split::Gt
    };
    let set = open_part(&args.data, &split, Part::Test)?;
    let max_samples = args.quick.then_some(60);
    let (corruptions, severities): (Vec<Corruption>, Vec<u8>) = if args.quick {
        (Vec::new(), Vec::new())
    } else {
        (
            vec![
                Corruption::CameraMissing,
                Corruption::LidarMissing,
                Corruption::Darkness,
                Corruption::LidarFog,
            ],
            vec![3],
        )
    };
    let labels: Vec<String> = models.iter().map(Model::label).collect();
    println!(
        "evaluating {} on {} test samples",
        labels.join(", "),
        max_samples.unwrap_or(set.len()).min(set.len())
    );
    let results = evaluate_models(
        &models,
        &set,
        &corruptions,
        &severities,
        max_samples,
        device,
    )?;

    // Each network streamed through the runtime over the first test sequence.
    let stream = super::run::open_sequence(&args.data.join("sequences/09"))?;
    let fps = models
        .iter()
        .map(|m| match m {
            Model::Network(network) => {
                println!("streaming {} through the runtime for its FPS", m.label());
                super::run::streamed_fps(network, &stream, 10, device)
            }
            Model::Baseline(_) => Ok(None),
        })
        .collect::<anyhow::Result<Vec<_>>>()?;

    let (ablation_labels, ablation_models): (Vec<&str>, Vec<Model>) = ablations.into_iter().unzip();
    if !ablation_models.is_empty() {
        println!(
            "ablation: {} variants, clean test part",
            ablation_models.len()
        );
    }
    let ablation_results = evaluate_models(&ablation_models, &set, &[], &[], max_samples, device)?;
    let ablations: Vec<(&str, ModelResults)> =
        ablation_labels.into_iter().zip(ablation_results).collect();

    let mut md = String::from("# fusenav demo\n\n");
    let _ = writeln!(
        md,
        "Test part: {} samples of the generated dataset at {}.\n",
        results[0].clean.frames.len(),
        args.data.display()
    );
    let _ = writeln!(md, "## Table I (measured)\n\n{}\n## Table I (the paper, quoted)\n\n{PAPER_TABLE_I}\nThe paper's MMFusion cannot be identified. FPS: the median frames/s of each network streamed through the runtime over test sequence 09 (as `fusenav run` streams it, after 10 warm-up frames); the corruption RI is over the corruptions evaluated above (none with `--quick`).\n", table_one(&results, &fps, &untrained));
    let ablation =
        (!args.quick).then(|| ablation_table(&results[0], &ablations, &ablations_missing));
    if let Some(table) = &ablation {
        let _ = writeln!(
            md,
            "## Ablation (paper Fig. 2, measured)\n\n{table}\n![ablation](ablation_na.png)\n"
        );
    }
    md.push_str(&report(&results));
    let _ = writeln!(
        md,
        "\n![Table I](table1_na.png)\n\n![camera](example_camera.png)\n\n![bird's-eye view](example_bev.png)\n"
    );
    let memory = memory_study(&set, &args.out, device)?;
    let _ = writeln!(
        md,
        "## Memory (paper Fig. 4, measured)\n\nThe full model's streaming step on the first test frame; also in memory.md / memory.json.\n\n{memory}\n![memory](memory.png)\n"
    );
    let driving = closed_loop(&models[0], args.quick, &args.out.join("drive"), device)?;
    let _ = writeln!(md, "{driving}");
    let _ = writeln!(md, "Finished in {:.0} s.", started.elapsed().as_secs_f64());
    println!("\n{}", table_one(&results, &fps, &untrained));
    println!("quoted from the paper:\n{PAPER_TABLE_I}");
    if let Some(table) = &ablation {
        println!("ablation (clean test part):\n{table}");
    }

    let write = |name: &str, bytes: &[u8]| super::write_file(&args.out, name, bytes);
    write("report.md", md.as_bytes())?;
    write(
        "results.json",
        &serde_json::to_vec_pretty(&super::eval::ResultsFile::new(&results))?,
    )?;
    write_trajectories(&results, &set, &args.out)?;
    example_pictures(&results[0], &set, &args.out)?;
    let labelled: Vec<(String, &ModelResults)> =
        results.iter().map(|r| (r.model.clone(), r)).collect();
    write_na_chart(
        "Table I: NA on the test part (measured)",
        &labelled,
        &args.out.join("table1_na.png"),
    )?;
    if ablation.is_some() {
        let ablation_results: Vec<&ModelResults> = ablations.iter().map(|(_, r)| r).collect();
        write(
            "ablation.json",
            &serde_json::to_vec_pretty(&super::eval::ResultsFile::new(
                ablation_results.iter().copied(),
            ))?,
        )?;
        let mut labelled = vec![("full".to_string(), &results[0])];
        labelled.extend(ablations.iter().map(|(label, r)| (label.to_string(), r)));
        write_na_chart(
            "Ablation: NA on the test part (measured)",
            &labelled,
            &args.out.join("ablation_na.png"),
        )?;
    }
    println!(
        "report: {} ({:.0} s)",
        args.out.join("report.md").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
