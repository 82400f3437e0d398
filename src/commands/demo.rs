use std::path::PathBuf;

use anyhow::Context;

/// The main job. The pipeline grows issue by issue; until the generator,
/// network, training and evaluation exist, the demo checks the data layer on
/// the real KITTI fixtures and says what is still to come.
pub fn run(kitti: Option<PathBuf>) -> anyhow::Result<()> {
    let root = match kitti {
        Some(path) => path,
        None => fusenav_kitti::fixtures::kitti_fixtures().map_err(anyhow::Error::msg)?,
    };
    println!(
        "fusenav demo: reading the real KITTI fixtures at {}\n",
        root.display()
    );
    let reports = super::inspect::inspect(&root, 20)
        .with_context(|| format!("inspecting {}", root.display()))?;
    let mut odometry_frames = 0;
    let mut odometry_length_m = 0.0;
    for report in &reports {
        if report.layout == fusenav_kitti::Layout::Odometry {
            odometry_frames += report.frames;
            odometry_length_m += report.path_length_m.unwrap_or(0.0);
        } else {
            println!("{report}");
        }
    }
    let odometry = reports
        .iter()
        .filter(|r| r.layout == fusenav_kitti::Layout::Odometry)
        .count();
    println!(
        "odometry ground truth: {odometry} sequences, {odometry_frames} frames, {:.1} km driven\n",
        odometry_length_m / 1000.0
    );
    println!("not built yet: the scene generator (fusenav synth), the fusion network, training,");
    println!("evaluation and the real-time runtime. See the issues and README for the plan.");
    Ok(())
}
