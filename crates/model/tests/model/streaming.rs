//! The streaming form, fed the frames one by one, equals the batched form
//! on the window of the last `T` frames at every frame of a long stream.

use burn::prelude::*;
use fusenav_model::{FrameInput, FrameTensors, NavBatch, NavOutput, NavSample, StreamState};

use crate::common;

/// The largest difference of each output of two predictions.
fn output_differences(a: &NavOutput, b: &NavOutput) -> [(&'static str, f32); 4] {
    [
        (
            "waypoints",
            common::max_abs_diff(a.waypoints.clone(), b.waypoints.clone()),
        ),
        (
            "command",
            common::max_abs_diff(a.command_logits.clone(), b.command_logits.clone()),
        ),
        (
            "pose",
            common::max_abs_diff(a.relative_pose.clone(), b.relative_pose.clone()),
        ),
        (
            "bev",
            common::max_abs_diff(a.bev_logits.clone(), b.bev_logits.clone()),
        ),
    ]
}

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
        for (name, diff) in output_differences(&batched, &streamed) {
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

/// Consecutive samples of a drive stacked sharing their frames (each
/// encoded once) predict what the same samples stacked apart predict,
/// with a sample that follows none between them.
#[test]
fn a_batch_sharing_frames_predicts_what_the_samples_apart_predict() {
    let device = Device::flex();
    let config = common::small_config();
    let steps = config.temporal.steps;
    let drive: Vec<FrameInput> = (0..steps + 2)
        .map(|t| common::frame(&config, t, true, true))
        .collect();
    let other = NavSample {
        frames: (0..steps)
            .map(|t| common::frame(&config, steps + 5 + t, true, true))
            .collect(),
        ..common::sample(&config, steps)
    };
    let at = |first: usize| NavSample {
        frames: drive[first..first + steps].to_vec(),
        ..other.clone()
    };
    let samples = vec![at(0), at(1), at(2), other.clone(), at(1)];
    let follows = [false, true, true, false, false];
    let model = config.init(&device).unwrap().valid();
    let shared = NavBatch::sharing_frames(&samples, &follows, &device).unwrap();
    assert_eq!(shared.frames.len(), 3 * steps + 2);
    let shared = model.forward(&shared);
    let apart = model.forward(&NavBatch::from_samples(&samples, &device).unwrap());
    for (name, diff) in output_differences(&shared, &apart) {
        // The same arithmetic on the same frames: equal to the bit here.
        assert!(diff <= 1e-6, "{name}: {diff}");
    }
    // The samples differ (by far more than the above), so the comparison is
    // not of one sample with itself. An untrained network's waypoints hardly
    // depend on its frames (two windows came within 1e-5 about once in
    // twenty initialisations); its bird's-eye logits, read from the current
    // frame's cells, differ by 1e-3 or more.
    let bev = apart.bev_logits;
    let apart_rows = common::max_abs_diff(bev.clone().narrow(0, 0, 1), bev.narrow(0, 3, 1));
    assert!(
        apart_rows > 1e-4,
        "samples 0 and 3 predict alike: {apart_rows}"
    );
}
