//! What a training sample costs a loader thread after its motions are
//! cached: load, corrupt, augment and prepare, on one thread, for the noise
//! augmentations on the scans the input reads (as training does) and on
//! every scan of the history (as it did before), alternated in rounds.
//!
//! `cargo run --release -p fusenav-train --example loader_cost -- CONFIG [SAMPLES] [ROUNDS]`

use std::path::PathBuf;
use std::time::Instant;

use fusenav_data::augment::{augment, corrupt};
use fusenav_data::sample::open_from_config;
use fusenav_kitti::dataset::Part;
use fusenav_train::batch::{prepare, MotionCache};
use fusenav_train::TrainConfig;
use rand::SeedableRng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let config_path = PathBuf::from(
        args.next()
            .ok_or("usage: loader_cost CONFIG [SAMPLES] [ROUNDS]")?,
    );
    let samples: usize = args.next().map_or(Ok(48), |s| s.parse())?;
    let rounds: usize = args.next().map_or(Ok(3), |s| s.parse())?;
    let config = TrainConfig::read(&config_path)?;
    let set = open_from_config(&config_path, None, Part::Train)?;
    let network = config.model.network(&burn::prelude::Device::flex())?;
    let (steps, preprocess) = (network.steps(), network.preprocess_config());
    let motions = MotionCache::new(preprocess.registration.clone());
    let indices: Vec<usize> = (0..samples).map(|i| i * set.len() / samples).collect();
    for &i in &indices {
        motions.fill(&set, i, &mut set.load(i)?);
    }
    let cost = |all_scans: bool| -> Result<f64, Box<dyn std::error::Error>> {
        let started = Instant::now();
        for &i in &indices {
            let mut sample = set.load(i)?;
            motions.fill(&set, i, &mut sample);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(i as u64);
            corrupt(&mut sample, &config.augment, &mut rng);
            let registered = all_scans.then(|| sample.registered_motion.take());
            augment(&mut sample, &config.augment, &mut rng);
            if let Some(registered) = registered {
                sample.registered_motion = registered;
            }
            prepare(&sample, steps, &preprocess)?;
        }
        Ok(1e3 * started.elapsed().as_secs_f64() / indices.len() as f64)
    };
    for round in 0..rounds {
        let (read, all) = (cost(false)?, cost(true)?);
        println!(
            "round {round}: {read:.1} ms a sample with noise on the scans read, {all:.1} ms on every scan ({:.2}x)",
            all / read
        );
    }
    Ok(())
}
