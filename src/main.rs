//! The `fusenav` command line: thin wrappers over the library crates.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod commands;

/// mimalloc, counting allocations for the per-module peak bytes of `fusenav
/// model summary`. The network allocates every op's output afresh; glibc's
/// malloc maps and unmaps the large ones each time, and with mimalloc the
/// streaming step takes about a fifth less time (README, Performance).
#[global_allocator]
static ALLOCATOR: fusenav_model::summary::CountingAllocator<mimalloc::MiMalloc> =
    fusenav_model::summary::CountingAllocator::new(mimalloc::MiMalloc);

#[derive(Parser, Debug)]
#[command(
    name = "fusenav",
    version,
    about = "Camera + LiDAR fusion for robot perception and navigation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The main job: generate the test data (cached), evaluate the shipped
    /// model beside the constant-velocity baseline, write a report.
    Demo {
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
    },
    /// Detect the KITTI layout at PATH and report sequences, frames, image
    /// sizes, points per scan, calibration and the projection share.
    Inspect {
        path: PathBuf,
        /// Read at most this many scans per sequence, spread evenly.
        #[arg(long, default_value_t = 20)]
        scans: usize,
    },
    /// Generate synthetic KITTI-format sequences (resumes an interrupted run).
    Synth {
        /// Generator config (TOML).
        #[arg(long, default_value = "configs/synth_default.toml")]
        config: PathBuf,
        /// Odometry root to write: OUT/sequences/NN, OUT/poses/NN.txt.
        #[arg(long, default_value = "data/synth")]
        out: PathBuf,
        /// KITTI odometry root with the real trajectories (poses/, sequences/NN/times.txt).
        #[arg(long)]
        kitti_odometry: Option<PathBuf>,
    },
    /// Train a model with the paper's recipe (see configs/train_*.toml).
    Train {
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
        #[arg(long)]
        resume: bool,
        /// The epoch budget (overrides the config's `recipe.max_epochs`), to
        /// train peers with the same budget.
        #[arg(long)]
        max_epochs: Option<usize>,
        /// cpu (burn's flex backend), or wgpu[:N] / cuda[:N] when built with
        /// that feature; a comma-separated list (cuda:0,cuda:1) trains data
        /// parallel, each device taking a share of every batch.
        #[arg(long, default_value = "cpu")]
        device: String,
    },
    /// Draw `curves.png` of a run or model folder from its `metrics.jsonl`
    /// (training writes it each epoch).
    Curves { dir: PathBuf },
    /// Evaluate models (checkpoint folders, or the baselines `cv` and `arc`) as the paper does.
    Eval {
        /// A checkpoint folder (e.g. models/full), `cv` or `arc`; repeat for several.
        #[arg(long = "model", required = true)]
        models: Vec<String>,
        /// Dataset root: a KITTI odometry folder (generated or real).
        #[arg(long, default_value = "data/synth")]
        data: PathBuf,
        /// Named split: gt or paper.
        #[arg(long, default_value = "gt")]
        split: String,
        /// Part of the split: train, val or test.
        #[arg(long, default_value = "test")]
        part: String,
        /// `all`, `none`, or a comma-separated list (e.g. lidar_fog,darkness).
        #[arg(long, default_value = "none")]
        corruptions: String,
        /// Severities of each corruption.
        #[arg(long, value_delimiter = ',', default_value = "1,2,3,4,5")]
        severities: Vec<u8>,
        /// Evaluate at most this many samples.
        #[arg(long)]
        max_samples: Option<usize>,
        /// Report folder.
        #[arg(long, default_value = "reports/eval")]
        out: PathBuf,
    },
    /// The network: `fusenav model summary` prints parameters, batch-1
    /// forward time and peak bytes per module for every variant.
    Model {
        #[command(subcommand)]
        command: ModelCommand,
    },
    /// Stream a sequence (odometry or raw layout) through the network frame
    /// by frame; JSON lines, a KITTI trajectory and a summary.
    Run {
        path: PathBuf,
        #[arg(long, default_value = "models/full")]
        model: PathBuf,
        /// Output folder (default runs/stream/<sequence>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Pace frames at their timestamps and drop those that come while busy.
        #[arg(long)]
        realtime: bool,
        /// Also write a PNG a frame here: the camera image with the points
        /// and paths, the predicted BEV grid, reliability and fusion weights.
        #[arg(long)]
        video: Option<PathBuf>,
        /// Also write a Rerun recording (builds with the `rerun` feature):
        /// the same overlays, the point cloud and the weights over time.
        #[arg(long)]
        rrd: Option<PathBuf>,
        /// Frames left out of the FPS and latency statistics.
        #[arg(long, default_value_t = 20)]
        warmup: usize,
        /// Threads of the network's step (default: one per core less the
        /// sensor thread's, at least 1).
        #[arg(long)]
        network_threads: Option<usize>,
    },
    /// Convert a raw drive (DATE/DATE_drive_XXXX_sync) to the odometry layout.
    Convert {
        /// The raw drive folder; its calibration is read from the folder above.
        drive: PathBuf,
        /// Odometry root to write: OUT/sequences/ID and OUT/poses/ID.txt.
        out: PathBuf,
        /// Sequence number to write it as.
        #[arg(long, default_value = "00")]
        sequence: String,
        /// Replace an existing sequence of that number.
        #[arg(long)]
        overwrite: bool,
    },
}

#[derive(Subcommand, Debug)]
enum ModelCommand {
    Summary {
        /// Only this variant (default: all).
        #[arg(long)]
        variant: Option<String>,
        /// Timed forward passes per module.
        #[arg(long, default_value_t = 15)]
        repeats: usize,
        /// Also write the tables (memory.md), their figures (memory.json) and
        /// the full model's peak memory by module (memory.png, paper Fig. 4) here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Threads of the timed steps, which run on a rayon pool of that
        /// size as in `fusenav run` (default: its --network-threads default).
        #[arg(long)]
        threads: Option<usize>,
    },
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Demo {
            quick,
            data,
            model,
            out,
        } => commands::demo::run(
            commands::demo::DemoArgs {
                quick,
                data,
                model,
                out,
            },
            &commands::device("cpu")?,
        ),
        Command::Inspect { path, scans } => commands::inspect::run(&path, scans),
        Command::Curves { dir } => {
            let history = fusenav_train::log::read_metrics(&dir)?;
            fusenav_train::log::write_curves(&dir, &history)?;
            println!("wrote {}", dir.join("curves.png").display());
            Ok(())
        }
        Command::Synth {
            config,
            out,
            kitti_odometry,
        } => commands::synth::run(&config, &out, kitti_odometry),
        Command::Train {
            config,
            data,
            run,
            resume,
            max_epochs,
            device,
        } => commands::train::run(commands::train::TrainArgs {
            config,
            data,
            run,
            resume,
            max_epochs,
            devices: device
                .split(',')
                .map(|name| commands::device(name.trim()))
                .collect::<anyhow::Result<_>>()?,
        }),
        Command::Eval {
            models,
            data,
            split,
            part,
            corruptions,
            severities,
            max_samples,
            out,
        } => {
            let args = commands::eval::EvalArgs {
                models,
                data,
                split: commands::parse_split(&split)?,
                part: commands::parse_part(&part)?,
                corruptions: commands::eval::parse_corruptions(&corruptions)?,
                severities,
                max_samples,
                out,
            };
            anyhow::ensure!(
                args.severities.iter().all(|s| (1..=5).contains(s)),
                "severities run from 1 to 5"
            );
            commands::eval::run(args, &commands::device("cpu")?)
        }
        Command::Model {
            command:
                ModelCommand::Summary {
                    variant,
                    repeats,
                    out,
                    threads,
                },
        } => {
            let pool = fusenav_runtime::network_pool(
                threads.unwrap_or_else(fusenav_runtime::default_network_threads),
            )?;
            let device = commands::device("cpu")?;
            pool.install(|| commands::model::summary(variant, repeats, out.as_deref(), &device))
        }
        Command::Run {
            path,
            model,
            out,
            realtime,
            video,
            rrd,
            warmup,
            network_threads,
        } => {
            let out = out.unwrap_or_else(|| commands::run::default_out(&path));
            let options = fusenav_runtime::RunOptions {
                realtime,
                warmup_frames: warmup,
                network_threads: network_threads
                    .unwrap_or_else(fusenav_runtime::default_network_threads),
                ..fusenav_runtime::RunOptions::default()
            };
            commands::run::run_sequence(
                &path,
                &model,
                &out,
                &options,
                video.as_deref(),
                rrd.as_deref(),
                &commands::device("cpu")?,
            )
        }
        Command::Convert {
            drive,
            out,
            sequence,
            overwrite,
        } => commands::convert::run(&drive, &out, &sequence, overwrite),
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}
