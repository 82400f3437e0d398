//! Where the real KITTI fixtures are, for tests and the demo: `$FUSENAV_KITTI`
//! when set, else `../shared/kitti` beside the workspace.

use std::path::PathBuf;

/// The fixture folder, or a message saying what is missing.
pub fn kitti_fixtures() -> Result<PathBuf, String> {
    let (path, origin) = match std::env::var_os("FUSENAV_KITTI") {
        Some(p) => (PathBuf::from(p), "$FUSENAV_KITTI"),
        None => (
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/kitti"),
            "the default location ../shared/kitti beside the repository",
        ),
    };
    if path.join("raw").is_dir() && path.join("odometry").is_dir() {
        Ok(path)
    } else {
        Err(format!(
            "the real KITTI fixtures are missing: {} ({origin}) has no raw/ and odometry/ folders; \
             set FUSENAV_KITTI to the folder that holds them",
            path.display()
        ))
    }
}

/// Builds `out/sequences/00` and `out/poses/00.txt` in the odometry layout
/// from the fixtures: the raw drive's 20 scans and images, repeated in turn
/// up to `frames` frames at 10 Hz, with the first `frames` real ground-truth
/// poses of odometry sequence 00. No fixture has both sensor data and poses;
/// this gives tests a sequence with both (the motion does not match the
/// pictures, which no test of it relies on). Returns the sequence folder.
pub fn odometry_sequence_from_raw(out: &std::path::Path, frames: usize) -> Result<PathBuf, String> {
    let kitti = kitti_fixtures()?;
    let text = |e: &dyn std::fmt::Display| e.to_string();
    let raw = kitti.join("raw/2011_09_26/2011_09_26_drive_unknown_sync");
    crate::convert::convert_raw_drive(&raw, out, "00", false, &mut |_, _| {})
        .map_err(|e| text(&e))?;
    let seq = out.join("sequences/00");
    let raw_frames = 20;
    for i in raw_frames..frames {
        for (dir, ext) in [("velodyne", "bin"), ("image_2", "png")] {
            let from = seq.join(dir).join(format!("{:06}.{ext}", i % raw_frames));
            std::fs::copy(&from, seq.join(dir).join(format!("{i:06}.{ext}")))
                .map_err(|e| text(&e))?;
        }
    }
    let times: String = (0..frames)
        .map(|i| format!("{:e}\n", i as f64 * 0.1))
        .collect();
    std::fs::write(seq.join("times.txt"), times).map_err(|e| text(&e))?;
    let poses =
        std::fs::read_to_string(kitti.join("odometry/poses/00.txt")).map_err(|e| text(&e))?;
    let poses: String = poses
        .lines()
        .take(frames)
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::create_dir_all(out.join("poses")).map_err(|e| text(&e))?;
    std::fs::write(out.join("poses/00.txt"), poses).map_err(|e| text(&e))?;
    Ok(seq)
}
