//! Point preprocessing outside the autodiff graph, in plain Rust: the range
//! crop, the density/complexity-adaptive sampler, grid-accelerated farthest
//! point sampling and ball query, local frames and geometric features of
//! neighbourhoods; plus the measured quality statistics of each modality that
//! the reliability module weighs, and the BEV grid.
//!
//! Everything is produced as fixed-size arrays with validity masks, which
//! the network in `fusenav-model` gathers from.

pub mod ball_query;
pub mod bev;
pub mod covariance;
pub mod error;
pub mod fps;
pub mod grid;
pub mod local_frame;
pub mod pipeline;
pub mod quality;
pub mod registration;
pub mod sampler;

pub use ball_query::{ball_query, Neighbourhoods};
pub use bev::{BevGeometry, BEV, BEV_HISTOGRAM_CHANNELS};
pub use error::PointsError;
pub use fps::farthest_point_sampling;
pub use local_frame::{EGO_OFFSET_FEATURES, GEOMETRY_FEATURES};
pub use pipeline::{
    crop, preprocess, LevelConfig, PreparedLevel, PreparedPoints, PreprocessConfig, POINT_FEATURES,
};
pub use quality::{
    ImageQuality, LidarQuality, EARLIER_LIDAR_QUALITY_FEATURES, IMAGE_QUALITY_FEATURES,
    LIDAR_QUALITY_FEATURES,
};
pub use registration::{
    register, register_scans, DownsampledScan, Registration, RegistrationConfig,
    RegistrationTarget, ScanOdometry,
};
pub use sampler::{SamplerConfig, SamplingMode};
