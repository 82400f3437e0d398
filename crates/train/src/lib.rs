//! `fusenav train`: any model variant on any KITTI-layout dataset with the
//! recipe of the paper's section III.A (batch 16, Adam at 1e-3 with warm-up
//! and cosine annealing, gradient clipping at 10, weight decay 1e-4,
//! dropout 0.1, batch normalisation, early stopping with patience 10).
//!
//! Data flow: [`fusenav_data::SampleSet`] samples, augmented and turned into
//! network inputs on loader threads ([`batch`]); the losses of [`loss`]; one
//! optimiser step, data-parallel over devices ([`step`]); the loop
//! ([`trainer`]) with its checkpoints ([`checkpoint`]), log ([`log`]) and
//! validation ([`validation`]). The network itself, its checkpoint files and
//! inference belong to `fusenav-model`.

pub mod batch;
pub mod checkpoint;
pub mod config;
pub mod error;
pub mod log;
pub mod loss;
pub mod schedule;
pub mod step;
pub mod trainer;
pub mod validation;

pub use config::TrainConfig;
pub use error::TrainError;
pub use trainer::{train, TrainOptions, TrainReport};
