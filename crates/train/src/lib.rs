//! `fusenav train`: any model variant on any KITTI-layout dataset with the
//! recipe of the paper's section III.A (batch 16, Adam at 1e-3 with warm-up
//! and cosine annealing, gradient clipping at 10, weight decay 1e-4,
//! dropout 0.1, batch normalisation, early stopping with patience 10).
//!
//! Data flow: [`fusenav_data::SampleSet`] samples, augmented and turned into
//! network inputs on loader threads ([`batch`]); the losses of [`loss`]; the
//! loop, checkpoints and resumption of [`trainer`]; [`predictor`] runs a
//! trained network for evaluation.

pub mod batch;
pub mod config;
pub mod loss;
pub mod network;
pub mod predictor;
pub mod schedule;
pub mod trainer;

pub use config::TrainConfig;
pub use network::Network;
pub use trainer::{train, TrainError, TrainOptions, TrainReport};
