//! Evaluation of any navigation predictor on a sample set, optionally under a
//! corruption: per-frame results, then the paper's metrics over any subset
//! of frames (a scenario, a corruption at a severity), the robustness index,
//! and the odometry metrics of the chained relative poses.

pub mod baseline;
pub mod bev_colours;
pub mod charts;
pub mod conditions;
pub mod draw;
pub mod evaluate;
pub mod report;
pub mod robustness;

pub use evaluate::{evaluate, EvalOptions, EvalResult, FrameResult, Summary};
pub use fusenav_core::nav::Decision;
pub use fusenav_data::Predictor;
