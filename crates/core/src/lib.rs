//! Shared foundations of fusenav: SE(3) poses, pinhole projection of LiDAR
//! points into images, the route arc to a goal, atomic file output, and the
//! navigation contract (`nav`) every stage shares.
//!
//! Frames follow docs/conventions.md: the ego frame is the Velodyne frame
//! (x forward, y left, z up, metres). Transforms are named `a_from_b`, so that
//! `p_in_a = a_from_b * p_in_b` reads true.

pub mod atomic;
pub mod driving;
pub mod nav;
pub mod projection;
pub mod route;
pub mod se3;

pub use projection::{ImageSize, ProjectedPoint, Projection};
pub use se3::Pose;
