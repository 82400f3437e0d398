//! Measures generation speed and output size at the default settings: the
//! first `FRAMES` frames (default 40) of each of the first `SEQUENCES`
//! sequences (default 2) of the default dataset, written to a temporary
//! folder, timed end to end (world layout, rendering, encoding, writing).
//!
//! `cargo run --release --example bench_synth -- [FRAMES] [SEQUENCES]`

use std::ops::ControlFlow;

use fusenav_synth::{generate, SynthConfig};

/// CPU seconds this process has used (user + system), from /proc on Linux:
/// on a shared machine, wall time alone says little.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let frames: usize = args.get(1).map_or(Ok(40), |s| s.parse())?;
    let sequences: usize = args.get(2).map_or(Ok(2), |s| s.parse())?;
    let mut config = SynthConfig {
        kitti_odometry: Some(fusenav_kitti::fixtures::kitti_fixtures()?.join("odometry")),
        ..SynthConfig::default_dataset()
    };
    let full = config.clone();
    config.sequences.truncate(sequences);
    for s in &mut config.sequences {
        s.frames = frames;
    }
    let out = tempfile::tempdir()?;
    let cpu_before = cpu_seconds();
    let summary = generate(&config, out.path(), &mut |_| ControlFlow::Continue(()))?;
    let per_frame = summary.bytes_written as f64 / summary.frames_written.max(1) as f64;
    println!(
        "{} frames in {:.1} s: {:.2} frames/s, {:.0} kB/frame on {} threads",
        summary.frames_written,
        summary.seconds,
        summary.frames_per_second(),
        per_frame / 1e3,
        rayon::current_num_threads()
    );
    if let (Some(before), Some(after)) = (cpu_before, cpu_seconds()) {
        let per_frame = (after - before) / summary.frames_written.max(1) as f64;
        println!(
            "{:.0} CPU-ms a frame: {:.2} frames/s on 2 otherwise idle cores",
            per_frame * 1e3,
            2.0 / per_frame
        );
    }
    println!(
        "default dataset: {} frames, about {:.2} GB, about {:.0} min to generate",
        full.total_frames(),
        per_frame * full.total_frames() as f64 / 1e9,
        full.total_frames() as f64 / summary.frames_per_second() / 60.0
    );
    Ok(())
}
