use std::path::PathBuf;

use indicatif::{ProgressBar, ProgressStyle};

#[derive(clap::Args, Debug)]
pub struct ConvertArgs {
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
}

pub fn run(args: ConvertArgs) -> anyhow::Result<()> {
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("converting {bar:40} {pos}/{len} frames {elapsed}")
            .expect("valid template"),
    );
    let summary = fusenav_kitti::convert::convert_raw_drive(
        &args.drive,
        &args.out,
        &args.sequence,
        args.overwrite,
        &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    println!(
        "wrote {}: {} frames, {} images, {} scans",
        summary.sequence_dir.display(),
        summary.frames,
        summary.images,
        summary.scans
    );
    match summary.poses {
        Some(path) => println!("wrote {} (from oxts)", path.display()),
        None => println!("no oxts/ in the drive: no poses written"),
    }
    Ok(())
}
