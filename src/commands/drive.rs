//! `fusenav drive`: closed-loop driving of held-out routes of the generated
//! world by the expert, constant velocity or trained networks, scored as the
//! CARLA leaderboard scores (`fusenav-drive`); a report, per-route JSON lines
//! of every step, and the driven trajectories in KITTI's pose format.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use fusenav_drive::infractions::Infraction;
use fusenav_drive::policy::{ConstantVelocity, DrivingPolicy, Expert, GoalArc, NetworkDriver};
use fusenav_drive::record::Recording;
use fusenav_drive::{drive, summarise, DriveOptions, RouteResult, Summary};
use fusenav_model::Network;
use fusenav_synth::{SequenceRenderer, SynthConfig};

use super::DeviceArg;

#[derive(clap::Args, Debug)]
pub struct DriveArgs {
    /// A checkpoint folder (e.g. models/full), `expert`, `cv` or `arc`; repeat for several.
    #[arg(long = "model", required = true)]
    models: Vec<String>,
    /// The routes: a generator config whose sequences are the routes, each
    /// with its seed, light, weather and traffic schedule.
    #[arg(long, default_value = "configs/drive_routes.toml")]
    routes: PathBuf,
    /// Only the routes with these ids.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Report folder.
    #[arg(long, default_value = "reports/drive")]
    out: PathBuf,
    /// Also a picture of every step (camera with the plan, bird's-eye view
    /// with the agents, lights and the ego; red border on an infraction) in
    /// `<out>/<policy>/<route>/`.
    #[arg(long)]
    video: bool,
    /// Also record each route as a KITTI sequence under this odometry root
    /// (its id the route's), every frame labelled with the expert's plan
    /// from where the model drove: data to train on, as DAgger collects
    /// it (docs/driving.md). One model only.
    #[arg(long, value_name = "ROOT")]
    record: Option<PathBuf>,
    #[command(flatten)]
    device: DeviceArg,
}

fn policy(name: &str, device: &burn::prelude::Device) -> anyhow::Result<Box<dyn DrivingPolicy>> {
    Ok(match name {
        "expert" => Box::new(Expert),
        "cv" => Box::new(ConstantVelocity),
        "arc" => Box::new(GoalArc),
        dir => {
            let path = super::resolve(std::path::Path::new(dir))?;
            let network = Network::load(&path, device)
                .with_context(|| format!("loading the model {}", path.display()))?;
            Box::new(NetworkDriver::new(
                dir.trim_end_matches('/').to_string(),
                &network,
                device,
            ))
        }
    })
}

pub fn run(args: DriveArgs) -> anyhow::Result<()> {
    let device = args.device.device()?;
    let config = routes_config(&args.routes, &args.only)?;
    let worlds = worlds(&config)?;
    anyhow::ensure!(
        args.record.is_none() || args.models.len() == 1,
        "--record takes one --model (the routes' recordings would overwrite each other)"
    );
    let mut summaries = Vec::new();
    let mut all = Vec::new();
    for name in &args.models {
        let results = drive_all(
            &mut || policy(name, &device),
            &worlds,
            &args.out,
            args.video,
            args.record.as_deref(),
        )?;
        summaries.push(summarise(&results));
        all.extend(results);
    }
    write_report(&args.out, &summaries, &all)?;
    println!("report: {}", args.out.join("report.md").display());
    Ok(())
}

/// The routes config (found as inputs are), with only the routes named in
/// `only` where it names any.
pub fn routes_config(path: &std::path::Path, only: &[String]) -> anyhow::Result<SynthConfig> {
    let mut config = super::synth::load_config(path, None, true)?;
    if !only.is_empty() {
        config.sequences.retain(|s| only.contains(&s.id));
        anyhow::ensure!(!config.sequences.is_empty(), "no route among {only:?}");
    }
    Ok(config)
}

pub fn worlds(config: &SynthConfig) -> anyhow::Result<Vec<SequenceRenderer<'_>>> {
    config
        .sequences
        .iter()
        .map(|s| {
            SequenceRenderer::new(config, s).with_context(|| format!("building route {}", s.id))
        })
        .collect()
}

/// Each route driven by a fresh policy from `make` (the temporal state
/// starts anew), printed as it ends and logged under `out` (with a picture
/// of every step where `video`, recorded as a sequence under `record`).
pub fn drive_all(
    make: &mut dyn FnMut() -> anyhow::Result<Box<dyn DrivingPolicy>>,
    worlds: &[SequenceRenderer],
    out: &std::path::Path,
    video: bool,
    record: Option<&std::path::Path>,
) -> anyhow::Result<Vec<RouteResult>> {
    let mut results = Vec::new();
    for world in worlds {
        let mut policy = make()?;
        let result = match record {
            Some(root) => {
                let id = &world.sequence.id;
                let mut recording = Recording::new(policy.as_mut(), root, id)?;
                let result = drive(world, &mut recording, DriveOptions::default())?;
                let kept = recording.finish(world, &result)?;
                println!(
                    "  recorded {kept} frames: {}",
                    root.join("sequences").join(id).display()
                );
                result
            }
            None => drive(world, policy.as_mut(), DriveOptions::default())?,
        };
        println!(
            "{:<14} route {:<4} {:>5.1} % of {:.0} m, penalty {:.2}, driving score {:5.1}  {:?}{}  ({} steps, {:.1} s)",
            result.policy,
            result.route,
            result.completion,
            result.length_m,
            result.penalty,
            result.driving_score,
            result.end,
            events_text(&result),
            result.steps,
            result.seconds
        );
        write_route(out, &result)?;
        if video {
            write_pictures(out, world, &result)?;
        }
        results.push(result);
    }
    Ok(results)
}

/// `report.md` and `report.json` in `out`.
pub fn write_report(
    out: &std::path::Path,
    summaries: &[Summary],
    routes: &[RouteResult],
) -> anyhow::Result<()> {
    super::write_file(out, "report.md", report(summaries, routes).as_bytes())?;
    let json = serde_json::json!({ "summaries": summaries, "routes": routes });
    super::write_file(out, "report.json", &serde_json::to_vec_pretty(&json)?)?;
    Ok(())
}

fn events_text(result: &RouteResult) -> String {
    let mut text = String::new();
    for kind in Infraction::ALL {
        let n = result.events.iter().filter(|e| e.kind == kind).count();
        if n > 0 {
            let _ = write!(text, " {}x{n}", kind.name());
        }
    }
    text
}

/// `<out>/<policy>/<route>.jsonl` (one line a step) and `<route>.txt` (the
/// Velodyne poses relative to the first, 12 numbers a line as KITTI writes poses).
fn write_route(out: &std::path::Path, result: &RouteResult) -> anyhow::Result<()> {
    let dir = policy_dir(out, result);
    let mut lines = String::new();
    for record in &result.records {
        lines.push_str(&serde_json::to_string(record)?);
        lines.push('\n');
    }
    super::write_file(&dir, &format!("{}.jsonl", result.route), lines.as_bytes())?;
    let first = result.poses[0].inverse();
    let poses: Vec<_> = result.poses.iter().map(|p| first * p).collect();
    let text = fusenav_kitti::poses::poses_to_text(&poses);
    super::write_file(&dir, &format!("{}.txt", result.route), text.as_bytes())?;
    Ok(())
}

/// `<out>/<policy>/<route>/<step>.png`, a picture of each step.
fn write_pictures(
    out: &std::path::Path,
    world: &SequenceRenderer,
    result: &RouteResult,
) -> anyhow::Result<()> {
    let dir = policy_dir(out, result).join(&result.route);
    for k in 0..result.records.len() {
        if let Some(picture) = fusenav_drive::video::step_picture(world, result, k) {
            fusenav_kitti::image::write_png(&dir.join(format!("{k:04}.png")), &picture)?;
        }
    }
    println!("  pictures: {}", dir.display());
    Ok(())
}

fn policy_dir(out: &std::path::Path, result: &RouteResult) -> PathBuf {
    out.join(result.policy.replace(['/', '\\'], "_"))
}

/// The summary table and the per-route table, in Markdown.
pub fn report(summaries: &[Summary], routes: &[RouteResult]) -> String {
    let mut md = String::from(
        "# Closed-loop driving (`fusenav drive`)\n\n\
         Driving score = route completion x the product of the infractions' penalties \
         (pedestrian 0.50, vehicle 0.60, static 0.65, red light 0.70), averaged over routes. \
         A network standing 20 s with the way ahead clear in its scan is made to creep (as \
         TransFuser's agent is): `creeping` is the time it did. `time / expert` is the route's \
         time against the expert's (the median over routes): the score does not charge a slow \
         drive below the time limit. `offset` is the ego's distance from the route's line \
         (lane keeping), mean over the steps the policy drove.\n\n\
         | policy | routes | driving score | completion (%) | penalty | km | collisions / km | red lights / km | creeping (s) | time / expert | offset (m) | steps/s |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in summaries {
        let per_km = |names: &[&str]| -> f64 {
            s.per_km
                .iter()
                .filter(|(n, _)| names.contains(&n.as_str()))
                .map(|(_, v)| v)
                .sum()
        };
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} | {:.1} | {:.3} | {:.2} | {:.2} | {:.2} | {:.1} | {:.2} | {:.2} | {:.1} |",
            s.policy,
            s.routes,
            s.driving_score,
            s.completion,
            s.penalty,
            s.km,
            per_km(&[
                "collision_pedestrian",
                "collision_vehicle",
                "collision_static"
            ]),
            per_km(&["red_light"]),
            s.creep_s,
            s.time_ratio,
            s.mean_offset_m,
            s.steps_per_s
        );
    }
    md.push_str(
        "\n## Routes\n\n| policy | route | length (m) | completion (%) | penalty | driving score | end | infractions | creeping (s) | time / expert | offset mean / max (m) |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in routes {
        let _ = writeln!(
            md,
            "| {} | {} | {:.0} | {:.1} | {:.2} | {:.1} | {:?} | {} | {:.1} | {:.2} | {:.2} / {:.1} |",
            r.policy,
            r.route,
            r.length_m,
            r.completion,
            r.penalty,
            r.driving_score,
            r.end,
            events_text(r).trim(),
            r.creep_s,
            r.time_ratio,
            r.mean_offset_m,
            r.max_offset_m
        );
    }
    let collisions: Vec<_> = routes
        .iter()
        .flat_map(|r| r.events.iter().map(move |e| (r, e)))
        .filter_map(|(r, e)| e.contact.map(|c| (r, e, c)))
        .collect();
    if !collisions.is_empty() {
        md.push_str(
            "\n## Collisions\n\nThe other party's centre in the ego's frame at the first contact \
             (x forward, y left).\n\n| policy | route | step | route (m) | with | x (m) | y (m) |\n|---|---|---|---|---|---|---|\n",
        );
        for (r, e, c) in collisions {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.0} | {} | {:.1} | {:.1} |",
                r.policy, r.route, e.step, e.route_m, c.class, c.at[0], c.at[1]
            );
        }
    }
    let red_lights: Vec<_> = routes
        .iter()
        .flat_map(|r| r.events.iter().map(move |e| (r, e)))
        .filter_map(|(r, e)| e.red_for_s.map(|red_for| (r, e, red_for)))
        .collect();
    if !red_lights.is_empty() {
        md.push_str(
            "\n## Red lights\n\nThe ego's front crossing a stop line on red: its speed, and how \
             long the light had been red (amber lasts 3 s).\n\n| policy | route | step | route (m) | speed (m/s) | red for (s) |\n|---|---|---|---|---|---|\n",
        );
        for (r, e, red_for) in red_lights {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.0} | {:.1} | {:.1} |",
                r.policy, r.route, e.step, e.route_m, e.speed_m_s, red_for
            );
        }
    }
    md
}
