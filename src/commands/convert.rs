use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};

pub fn run(drive: &Path, out: &Path, sequence: &str, overwrite: bool) -> anyhow::Result<()> {
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("converting {bar:40} {pos}/{len} frames {elapsed}")
            .expect("valid template"),
    );
    let summary = fusenav_kitti::convert::convert_raw_drive(
        drive,
        out,
        sequence,
        overwrite,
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
