//! Readers and writers of KITTI data as KITTI publishes it (odometry, raw and
//! object layouts), the dataset index with its named splits, and the raw ->
//! odometry converter. Independent of the deep-learning framework.

pub mod calib;
pub mod convert;
pub mod dataset;
pub mod error;
pub mod fixtures;
pub mod image;
pub mod inspect;
pub mod oxts;
pub mod poses;
pub mod sequence;
pub mod sidecar;
pub mod times;
pub mod velodyne;

pub use calib::Calibration;
pub use error::{KittiError, Result};
pub use sequence::{discover, Frame, Layout, Observation, Sequence};
pub use velodyne::{Scan, VeloPoint};
