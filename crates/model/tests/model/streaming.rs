//! The streaming form, fed the frames one by one, equals the batched form.

use burn::prelude::*;
use fusenav_model::{FrameTensors, NavBatch, StreamState};

use crate::common;

#[test]
fn streaming_equals_batched_on_the_same_frames() {
    let device = Device::flex();
    let config = common::small_config();
    let steps = config.temporal.steps;
    let samples = vec![
        common::sample(&config, steps),
        common::sample(&config, steps),
    ];
    let batch = NavBatch::from_samples(&samples, &device).unwrap();
    let model = config.init(&device).unwrap();
    let batched = model.forward(&batch);
    let mut state = StreamState::default();
    let mut streamed = None;
    for t in 0..steps {
        let frames: Vec<_> = samples.iter().map(|s| &s.frames[t]).collect();
        let frames = FrameTensors::from_frames(&frames, &device).unwrap();
        let (out, next) = model.step(&frames, batch.goal.clone(), &batch.prior, state);
        state = next;
        streamed = Some(out);
    }
    let streamed = streamed.unwrap();
    for (name, diff) in [
        (
            "waypoints",
            common::max_abs_diff(batched.waypoints, streamed.waypoints),
        ),
        (
            "command",
            common::max_abs_diff(batched.command_logits, streamed.command_logits),
        ),
        (
            "pose",
            common::max_abs_diff(batched.relative_pose, streamed.relative_pose),
        ),
        (
            "bev",
            common::max_abs_diff(batched.bev_logits, streamed.bev_logits),
        ),
    ] {
        assert!(diff < 1e-4, "{name}: {diff}");
    }
}
