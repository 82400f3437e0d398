//! What a training sample costs a loader thread after its motions are
//! cached: load, corrupt, augment and prepare, on one thread, for each
//! sample alone and for runs of consecutive samples read together (as
//! training reads them), alternated in rounds.
//!
//! `cargo run --release -p fusenav-train --example loader_cost -- CONFIG [RUNS] [ROUNDS] [RUN]`

use std::path::PathBuf;
use std::time::Instant;

use fusenav_data::augment::{augment, corrupt, Augmentation};
use fusenav_data::sample::open_from_config;
use fusenav_kitti::dataset::Part;
use fusenav_train::batch::{prepare, prepare_run, MotionCache};
use fusenav_train::TrainConfig;
use rand::SeedableRng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let config_path = PathBuf::from(
        args.next()
            .ok_or("usage: loader_cost CONFIG [RUNS] [ROUNDS] [RUN]")?,
    );
    let runs: usize = args.next().map_or(Ok(12), |s| s.parse())?;
    let rounds: usize = args.next().map_or(Ok(3), |s| s.parse())?;
    let run: usize = args.next().map_or(Ok(4), |s| s.parse())?;
    let config = TrainConfig::read(&config_path)?;
    let set = open_from_config(&config_path, None, Part::Train)?;
    let network = config.model.network(&burn::prelude::Device::flex())?;
    let (steps, preprocess) = (network.steps(), network.preprocess_config());
    let motions = MotionCache::new(preprocess.registration.clone());
    // Runs of consecutive frames of one drive, spread over the set.
    let samples = set.samples();
    let starts: Vec<usize> = (0..runs)
        .map(|k| k * set.len().saturating_sub(run) / runs.max(1))
        .filter(|&i| {
            (i..i + run).all(|j| {
                samples[j].sequence == samples[i].sequence
                    && samples[j].frame == samples[i].frame + (j - i)
            })
        })
        .collect();
    for &i in &starts {
        motions.fill(&set, i, &mut set.load_run(i..i + run)?.span);
    }
    let count = (starts.len() * run).max(1) as f64;
    let alone = || -> Result<f64, Box<dyn std::error::Error>> {
        let started = Instant::now();
        for i in starts.iter().flat_map(|&i| i..i + run) {
            let mut sample = set.load(i)?;
            motions.fill(&set, i, &mut sample);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(i as u64);
            corrupt(&mut sample, &config.augment, &mut rng);
            augment(&mut sample, &config.augment, &mut rng);
            prepare(&sample, steps, &preprocess)?;
        }
        Ok(1e3 * started.elapsed().as_secs_f64() / count)
    };
    let together = || -> Result<f64, Box<dyn std::error::Error>> {
        let started = Instant::now();
        for &i in &starts {
            let mut samples = set.load_run(i..i + run)?;
            motions.fill(&set, i, &mut samples.span);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(i as u64);
            let health = corrupt(&mut samples.span, &config.augment, &mut rng);
            let augmentation = Augmentation::draw(&config.augment, &mut rng);
            augmentation.apply_to_run(&mut samples, &mut rng);
            prepare_run(&samples, &health, steps, &preprocess)?;
        }
        Ok(1e3 * started.elapsed().as_secs_f64() / count)
    };
    println!("{} runs of {run} samples", starts.len());
    for round in 0..rounds {
        let (apart, runs) = (alone()?, together()?);
        println!(
            "round {round}: {apart:.1} ms a sample loaded alone, {runs:.1} ms in runs of {run} ({:.2}x)",
            apart / runs
        );
    }
    Ok(())
}
