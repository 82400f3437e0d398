//! What the runtime drives: a preprocessing step that may run on another
//! thread, and a stateful policy that turns a prepared frame into a decision.

use fusenav_data::FrameData;

/// A decision for one frame, in the ego frame of that frame.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Decision {
    pub waypoints: [[f32; 2]; 10],
    /// Index into {straight, left, right, stop}.
    pub command: usize,
    /// dT_t = T_{t-1}^-1 T_t: translation (m), rotation vector (rad).
    pub relative_pose: [f32; 6],
    /// (camera, LiDAR).
    pub reliability: [f32; 2],
    /// (camera, LiDAR).
    pub fusion_weights: [f32; 2],
    /// The predicted BEV classes (`fusenav_kitti::sidecar` layout), for the
    /// pictures of `--video`; too bulky for the JSON lines.
    #[serde(skip)]
    pub bev: Option<Vec<u8>>,
}

/// Turns a decoded frame into what the policy reads. Runs on the
/// sensor thread, so it must be sendable there.
pub trait Preprocess: Send + 'static {
    type Input: Send + 'static;

    /// `frame` has at least one modality present. Called in frame order on
    /// one thread, so it may keep state from frame to frame (the previous
    /// scan, for the motion prior).
    fn prepare(&mut self, frame: &FrameData) -> Result<Self::Input, String>;
}

/// A navigation policy with temporal state.
pub trait Policy {
    type Input;

    /// A decision, or why there is none (the frame is then skipped).
    fn step(&mut self, input: Self::Input) -> Result<Decision, String>;
}
