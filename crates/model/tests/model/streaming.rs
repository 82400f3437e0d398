//! The streaming form, fed the frames one by one, equals the batched form
//! on the window of the last `T` frames at every frame of a long stream.

use burn::prelude::*;
use fusenav_model::{FrameInput, FrameTensors, NavBatch, NavSample, StreamState};

use crate::common;

/// Two rows that differ (other images, other scans, another goal and
/// prior), streamed over 54 frames.
#[test]
fn streaming_equals_batched_windows_over_a_long_stream() {
    let device = Device::flex();
    let config = common::small_config();
    let steps = config.temporal.steps;
    let frames = 54;
    let rows: [Vec<FrameInput>; 2] = [0, 1000].map(|offset| {
        (0..frames)
            .map(|t| common::frame(&config, offset + t, true, true))
            .collect()
    });
    let goals = [[30.0, 2.0], [25.0, -6.0]];
    // A gap after two motions in one row, braking in the other.
    let motions: [fusenav_model::prior::Motions; 2] = [
        std::array::from_fn(|age| {
            (age < 2).then_some([1.0 - 0.03 * age as f32, 0.05, 0.0, 0.0, 0.0, 0.01])
        }),
        std::array::from_fn(|age| {
            let age = age as f32;
            Some([0.4 + 0.05 * age, -0.02, 0.0, 0.0, 0.0, -0.03 + 0.002 * age])
        }),
    ];
    let model = config.init(&device).unwrap().valid();
    let goal = Tensor::from_data(TensorData::new(goals.concat(), [2, 2]), &device);
    let prior = fusenav_model::prior::PriorTensors::new(&motions, &goals, &device);
    let mut state = StreamState::default();
    for t in 0..frames {
        let current: Vec<&FrameInput> = rows.iter().map(|r| &r[t]).collect();
        let current = FrameTensors::from_frames(&current, &device).unwrap();
        let (streamed, next) = model.step(&current, goal.clone(), &prior, state);
        state = next;
        let window = t.saturating_sub(steps - 1)..t + 1;
        let samples: Vec<NavSample> = (0..2)
            .map(|r| NavSample {
                frames: rows[r][window.clone()].to_vec(),
                goal: goals[r],
                motions: motions[r],
            })
            .collect();
        let batched = model.forward(&NavBatch::from_samples(&samples, &device).unwrap());
        for (name, diff) in [
            (
                "waypoints",
                common::max_abs_diff(batched.waypoints.clone(), streamed.waypoints.clone()),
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
            assert!(diff < 1e-4, "frame {t}, {name}: {diff}");
        }
        if t == frames - 1 {
            // The rows differ, so the comparison is not of one row with itself.
            let w = streamed.waypoints;
            let rows_apart = common::max_abs_diff(
                w.clone().slice([0..1, 0..10, 0..2]),
                w.slice([1..2, 0..10, 0..2]),
            );
            assert!(
                rows_apart > 1e-3,
                "the two rows predict alike: {rows_apart}"
            );
        }
    }
}

#[test]
fn the_difference_fails_on_nan() {
    let device = Device::flex();
    let a = Tensor::<1>::from_floats([1.0, f32::NAN, 2.0], &device);
    let b = Tensor::<1>::from_floats([1.0, 0.0, 5.0], &device);
    assert!(common::max_abs_diff(a.clone(), b.clone()).is_nan());
    assert!(common::max_abs_diff(b, a).is_nan());
}
