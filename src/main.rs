//! The `fusenav` command line: thin wrappers over the library crates.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod commands;

/// mimalloc, counting allocations for the per-module peak bytes of `fusenav
/// model summary`. The network allocates every op's output afresh; glibc's
/// malloc maps and unmaps the large ones each time (bench/README.md).
#[global_allocator]
static ALLOCATOR: fusenav_model::summary::CountingAllocator<mimalloc::MiMalloc> =
    fusenav_model::summary::CountingAllocator::new(mimalloc::MiMalloc);

/// Keeps memory that mimalloc freed mapped instead of returning it to the
/// system after its purge delay. A training step frees and reallocates
/// hundreds of MB of activations: returned pages come back as page faults
/// that the kernel zeroes, a fifth of the step's time (bench/README.md).
pub(crate) fn keep_freed_memory() {
    // `mi_option_purge_delay` in mimalloc.h (v2 and v3), which the crate
    // does not name; -1 turns purging off.
    const PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;
    // SAFETY: sets a process-wide option; mimalloc allows it at any time.
    unsafe { libmimalloc_sys::mi_option_set(PURGE_DELAY, -1) };
}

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
    Demo(commands::demo::DemoArgs),
    /// Detect the KITTI layout at PATH and report sequences, frames, image
    /// sizes, points per scan, calibration and the projection share.
    Inspect(commands::inspect::InspectArgs),
    /// Generate synthetic KITTI-format sequences (resumes an interrupted run).
    Synth(commands::synth::SynthArgs),
    /// Train a model with the paper's recipe (see configs/train_*.toml).
    Train(commands::train::TrainArgs),
    /// Draw `curves.png` of a run or model folder from its `metrics.jsonl`
    /// (training writes it each epoch).
    Curves(commands::curves::CurvesArgs),
    /// Evaluate models (checkpoint folders, or the baselines `cv` and `arc`) as the paper does.
    Eval(commands::eval::EvalArgs),
    /// The network: `fusenav model summary` prints parameters, batch-1
    /// forward time and peak bytes per module for every variant.
    Model(commands::model::ModelArgs),
    /// Stream a sequence (odometry or raw layout) through the network frame
    /// by frame; JSON lines, a KITTI trajectory and a summary.
    Run(commands::run::RunArgs),
    /// Drive held-out routes of the generated world closed-loop (a model,
    /// `expert` or `cv`) and score them as the CARLA leaderboard does.
    Drive(commands::drive::DriveArgs),
    /// Convert a raw drive (DATE/DATE_drive_XXXX_sync) to the odometry layout.
    Convert(commands::convert::ConvertArgs),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Demo(args) => commands::demo::run(args),
        Command::Inspect(args) => commands::inspect::run(args),
        Command::Synth(args) => commands::synth::run(args),
        Command::Train(args) => {
            keep_freed_memory();
            commands::train::run(args)
        }
        Command::Curves(args) => commands::curves::run(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Model(args) => commands::model::run(args),
        Command::Run(args) => commands::run::run(args),
        Command::Convert(args) => commands::convert::run(args),
        Command::Drive(args) => commands::drive::run(args),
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

#[cfg(test)]
mod tests {
    #[test]
    fn the_command_line_is_consistent() {
        use clap::CommandFactory;
        super::Cli::command().debug_assert();
    }
}
