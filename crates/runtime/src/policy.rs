//! What the runtime drives: a preprocessing step that may run on another
//! thread, and a stateful policy that turns a prepared frame into a decision.

use fusenav_core::nav::Decision;
use fusenav_data::FrameData;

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
