//! Finds, in the default dataset, a frame of each situation the expert
//! drives by (a red light by day and by night, a zebra crossing someone is
//! on, a queue, a speed limit sign by day and by night, a parked
//! car sticking out into the lane) from its labels,
//! and saves its camera image at half width, for people to look at.
//!
//! `cargo run --release -p fusenav-synth --example expert_gallery -- OUT_DIR`

use std::path::PathBuf;

use fusenav_kitti::sidecar::{DriveReason, ExpertRecord, Light, LightState, Weather};
use fusenav_synth::{SequenceRenderer, SynthConfig};
use image::imageops;

/// A situation: its file name and what a frame's light, weather and labels
/// must be to show it.
struct Situation {
    name: &'static str,
    light: Light,
    shows: fn(&ExpertRecord) -> bool,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: expert_gallery OUT_DIR")?,
    );
    std::fs::create_dir_all(&out)?;
    let config = SynthConfig {
        kitti_odometry: Some(fusenav_kitti::fixtures::kitti_fixtures()?.join("odometry")),
        ..SynthConfig::default_dataset()
    };
    let red_ahead = |r: &ExpertRecord| {
        r.reason == DriveReason::RedLight
            && r.light
                .is_some_and(|(state, gap)| state == LightState::Red && (8.0..20.0).contains(&gap))
    };
    // A speed limit sign near enough to read.
    let sign_ahead = |r: &ExpertRecord| {
        r.speed_sign
            .is_some_and(|(_, gap)| (10.0..15.0).contains(&gap))
    };
    let situations = [
        Situation {
            name: "red_light_day",
            light: Light::Day,
            shows: red_ahead,
        },
        Situation {
            name: "red_light_night",
            light: Light::Night,
            shows: red_ahead,
        },
        Situation {
            name: "zebra_yielding",
            light: Light::Day,
            shows: |r| r.reason == DriveReason::Yielding && r.stop_m.is_some_and(|m| m < 8.0),
        },
        Situation {
            name: "queue",
            light: Light::Day,
            shows: |r| {
                r.reason == DriveReason::Following
                    && r.speed_mps < 0.3
                    && r.lead.is_some_and(|(gap, _)| gap < 6.0)
            },
        },
        Situation {
            name: "speed_sign_day",
            light: Light::Day,
            shows: sign_ahead,
        },
        Situation {
            name: "speed_sign_night",
            light: Light::Night,
            shows: sign_ahead,
        },
        Situation {
            name: "obstacle",
            light: Light::Day,
            shows: |r| r.reason == DriveReason::Obstacle && r.speed_mps > 4.0,
        },
    ];
    for situation in &situations {
        let found = config.sequences.iter().find_map(|sequence| {
            let renderer = SequenceRenderer::new(&config, sequence).ok()?;
            let records = renderer.expert.as_ref()?;
            let frame = (0..records.len()).find(|&i| {
                let scenario = sequence.scenario_at(i);
                scenario.light == situation.light
                    && scenario.weather == Weather::Clear
                    && (situation.shows)(&records[i])
            })?;
            Some((renderer, frame))
        });
        let Some((renderer, frame)) = found else {
            println!("{}: no frame shows it", situation.name);
            continue;
        };
        let image = renderer.frame(frame).render.image;
        let small = imageops::resize(
            &image,
            image.width() / 2,
            image.height() / 2,
            imageops::FilterType::Triangle,
        );
        let path = out.join(format!("{}.png", situation.name));
        small.save(&path)?;
        println!(
            "{}: sequence {} frame {frame} -> {}",
            situation.name,
            renderer.sequence.id,
            path.display()
        );
    }
    Ok(())
}
