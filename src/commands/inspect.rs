use std::path::{Path, PathBuf};

use fusenav_kitti::inspect::{inspect_sequence, SequenceReport};

#[derive(clap::Args, Debug)]
pub struct InspectArgs {
    path: PathBuf,
    /// Read at most this many scans per sequence, spread evenly.
    #[arg(long, default_value_t = 20)]
    scans: usize,
}

/// Inspects every sequence found at the path and prints the reports.
pub fn run(args: InspectArgs) -> anyhow::Result<()> {
    for report in inspect(&args.path, args.scans)? {
        println!("{report}");
    }
    Ok(())
}

pub fn inspect(path: &Path, max_scans: usize) -> anyhow::Result<Vec<SequenceReport>> {
    let sequences = fusenav_kitti::discover(path)?;
    let mut reports = Vec::with_capacity(sequences.len());
    for sequence in &sequences {
        if sequence.times.source == fusenav_kitti::times::TimeSource::Assumed
            && !sequence.is_empty()
        {
            eprintln!(
                "note: {} has no timestamps; frames are assumed 0.1 s apart (10 Hz)",
                sequence.root.display()
            );
        }
        reports.push(inspect_sequence(sequence, max_scans)?);
    }
    Ok(reports)
}
