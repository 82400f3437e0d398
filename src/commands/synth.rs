use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use anyhow::Context;
use fusenav_synth::{SynthConfig, TrajectorySource};
use indicatif::{ProgressBar, ProgressStyle};

/// The generator config of `fusenav synth` and of the demo.
pub const DEFAULT_CONFIG: &str = "configs/synth_default.toml";

#[derive(clap::Args, Debug)]
pub struct SynthArgs {
    /// Generator config (TOML).
    #[arg(long, default_value = DEFAULT_CONFIG)]
    config: PathBuf,
    /// Odometry root to write: OUT/sequences/NN, OUT/poses/NN.txt.
    #[arg(long, default_value = "data/synth")]
    out: PathBuf,
    /// KITTI odometry root with the real trajectories (poses/, sequences/NN/times.txt).
    #[arg(long)]
    kitti_odometry: Option<PathBuf>,
    /// Render nothing: lay out every sequence, let the expert drive it, and
    /// print the samples of each part of the `gt` split and why the expert
    /// drove as it did in them.
    #[arg(long)]
    plan: bool,
}

/// Reads a generator config (found as [`super::resolve`] finds inputs) and
/// settles where its KITTI trajectories come from: `--kitti-odometry`, else
/// the config's folder (relative to the working directory, else to the
/// repository), else `$FUSENAV_KITTI/odometry`. With `procedural_fallback`,
/// sequences that would drive a KITTI trajectory become procedural when none
/// is found.
pub fn load_config(
    path: &Path,
    kitti_odometry: Option<PathBuf>,
    procedural_fallback: bool,
) -> anyhow::Result<SynthConfig> {
    let path = &super::resolve(path)?;
    let mut config = SynthConfig::read(path)?;
    let has_poses = |dir: &Path| dir.join("poses").is_dir();
    let kitti_odometry = kitti_odometry
        .map(|dir| super::resolve(&dir).context("finding --kitti-odometry"))
        .transpose()?;
    let found = kitti_odometry
        .or_else(|| {
            let dir = super::resolve(config.kitti_odometry.as_deref()?).ok()?;
            has_poses(&dir).then_some(dir)
        })
        .or_else(|| {
            fusenav_kitti::fixtures::kitti_fixtures()
                .ok()
                .map(|k| k.join("odometry"))
        })
        .filter(|d| has_poses(d));
    let needs_kitti = config
        .sequences
        .iter()
        .any(|s| s.source == TrajectorySource::Kitti);
    match found {
        Some(dir) => config.kitti_odometry = Some(dir),
        None if needs_kitti && procedural_fallback => {
            eprintln!(
                "note: no KITTI odometry poses found (looked at the config's kitti_odometry and $FUSENAV_KITTI); \
                 generating procedural trajectories instead"
            );
            for sequence in &mut config.sequences {
                sequence.source = TrajectorySource::Procedural;
            }
        }
        None if needs_kitti => anyhow::bail!(
            "{}: its sequences drive real KITTI trajectories, but no KITTI odometry folder with poses/ was found; \
             pass --kitti-odometry DIR (the folder holding poses/ and sequences/NN/times.txt)",
            path.display()
        ),
        None => {}
    }
    Ok(config)
}

/// Generates (or resumes) the dataset of `config` under `out`, with a progress bar.
pub fn generate(config: &SynthConfig, out: &Path) -> anyhow::Result<fusenav_synth::Summary> {
    let bar = ProgressBar::new(config.total_frames() as u64).with_style(
        ProgressStyle::with_template(
            "synth {msg:>6} {bar:40} {pos}/{len} frames {elapsed} (eta {eta})",
        )
        .expect("valid template"),
    );
    let summary = fusenav_synth::generate(config, out, &mut |p| {
        bar.set_message(p.sequence.to_string());
        bar.set_position(p.done as u64);
        ControlFlow::Continue(())
    })
    .with_context(|| format!("generating into {}", out.display()))?;
    bar.finish_and_clear();
    Ok(summary)
}

pub fn run(args: SynthArgs) -> anyhow::Result<()> {
    let config = load_config(&args.config, args.kitti_odometry, false)?;
    if args.plan {
        print!("{}", plan(&config)?);
        return Ok(());
    }
    let out = &args.out;
    let summary = generate(&config, out)?;
    println!(
        "{}: {} sequences, {} frames written ({} already there), {:.1} MB, {:.2} frames/s",
        out.display(),
        summary.sequences,
        summary.frames_written,
        summary.frames_resumed,
        summary.bytes_written as f64 / 1e6,
        summary.frames_per_second()
    );
    Ok(())
}

/// How far ahead a sample's speed change is looked for: the 2 s of the
/// waypoint horizon.
const SPEED_CHANGE_FRAMES: usize = 20;
const SPEED_CHANGE_MPS: f32 = 1.0;
/// A sample counts as off its line (recovering from a swerve) beyond this.
const SWERVE_OFF_LINE_M: f32 = 0.2;

/// One part's samples in [`plan`]'s table.
#[derive(Clone, Copy, Default)]
struct PartTally {
    sequences: usize,
    samples: usize,
    reasons: [usize; fusenav_kitti::sidecar::DriveReason::ALL.len()],
    /// Samples whose speed changes by more than 1 m/s within 2 s while a
    /// reason other than free road shapes the drive.
    speed_changes: usize,
    /// Samples whose light ahead (within 60 m) changes within 2 s: the
    /// decisions only the camera sees.
    light_changes: usize,
    /// Samples off the line (recovering from a swerve).
    off_line: usize,
}

/// The expert's reasons over the samples of each part of the `gt` split,
/// as a Markdown table.
fn plan(config: &SynthConfig) -> anyhow::Result<String> {
    use fusenav_kitti::dataset::{Part, Split, WindowConfig};
    use fusenav_kitti::sidecar::DriveReason;
    let parts = [Part::Train, Part::Val, Part::Test];
    let mut tally = [PartTally::default(); 3];
    let window = WindowConfig::default();
    for sequence in &config.sequences {
        let part = parts
            .iter()
            .position(|&p| p != Part::Train && Split::Gt.sequences(p).contains(&sequence.id))
            .unwrap_or(0);
        let renderer = fusenav_synth::SequenceRenderer::new(config, sequence)?;
        let Some(records) = &renderer.expert else {
            anyhow::bail!(
                "sequence {}: the replay driver gives no reasons; --plan needs driver = \"expert\"",
                sequence.id
            );
        };
        let entry = &mut tally[part];
        entry.sequences += 1;
        for frame in window.valid_frames(records.len()) {
            // As the sample set leaves them out: a swerve's onset ahead.
            let swerving = |k| renderer.swerving(k);
            if fusenav_data::sample::swerve_onset_ahead(swerving, records.len(), frame) {
                continue;
            }
            let record = &records[frame];
            entry.samples += 1;
            if renderer.swerve_offset_m(frame).abs() > SWERVE_OFF_LINE_M {
                entry.off_line += 1;
            }
            let reason = DriveReason::ALL
                .iter()
                .position(|&r| r == record.reason)
                .expect("every reason is listed");
            entry.reasons[reason] += 1;
            let horizon = &records[frame..=(frame + SPEED_CHANGE_FRAMES).min(records.len() - 1)];
            let later = &horizon[horizon.len() - 1];
            let caused = horizon.iter().any(|r| r.reason != DriveReason::Free);
            if caused && (later.speed_mps - record.speed_mps).abs() > SPEED_CHANGE_MPS {
                entry.speed_changes += 1;
            }
            if fusenav_eval::conditions::light_changes(record, &horizon[1..]) {
                entry.light_changes += 1;
            }
        }
    }
    let mut table = String::from("| part | sequences | samples |");
    for reason in DriveReason::ALL {
        table += &format!(" {} |", reason.name());
    }
    table +=
        " speed change > 1 m/s in 2 s | light ahead changes in 2 s | off the line |\n|---|---|---|";
    table += &"---|".repeat(DriveReason::ALL.len() + 3);
    table += "\n";
    for (part, t) in parts.iter().zip(tally) {
        let share = |n: usize| 100.0 * n as f64 / t.samples.max(1) as f64;
        table += &format!("| {part} | {} | {} |", t.sequences, t.samples);
        for n in t.reasons {
            table += &format!(" {:.1} % |", share(n));
        }
        table += &format!(
            " {:.1} % | {:.1} % | {:.1} % |\n",
            share(t.speed_changes),
            share(t.light_changes),
            share(t.off_line)
        );
    }
    Ok(table)
}
