//! The projection and bilinear sampling agree with a hand computation.

use burn::prelude::*;
use fusenav_model::sampling::{bilinear_sample, project_points};

use crate::common;

#[test]
fn bilinear_sampling_matches_a_hand_computation_at_a_projected_point() {
    let device = Device::flex();
    // A camera looking along Velodyne x: focal 100 px, principal point (200, 60).
    let pixel_from_velo = [
        0.0,
        -100.0,
        0.0,
        0.0,
        -200.0 * 0.0,
        0.0,
        -100.0,
        0.0,
        1.0,
        0.0,
        0.0,
        0.0,
    ];
    let mut p = pixel_from_velo;
    // Rows: u = 200 * x - 100 * y, v = 60 * x - 100 * z, w = x.
    p[0] = 200.0;
    p[4] = 60.0;
    let projection = Tensor::<3>::from_data(TensorData::new(p.to_vec(), [1, 3, 4]), &device);
    // x = 10, y = -1.23, z = 0.345: u = 200 + 12.3 = 212.3, v = 60 - 3.45 = 56.55.
    let xyz = Tensor::<3>::from_data(
        TensorData::new(vec![10.0f32, -1.23, 0.345], [1, 1, 3]),
        &device,
    );
    let coords = project_points(xyz, projection);
    let (u, v) = (
        common::values(coords.u.clone())[0],
        common::values(coords.v.clone())[0],
    );
    assert!(
        (u - 212.3).abs() < 1e-3 && (v - 56.55).abs() < 1e-3,
        "{u} {v}"
    );
    assert_eq!(common::values(coords.inside), vec![1.0]);

    // A stride-8 map of 2 channels: value(c, i, j) = 100 c + 10 i + j.
    let (h, w) = (16, 52);
    let map: Vec<f32> = (0..2 * h * w)
        .map(|k| (100 * (k / (h * w)) + 10 * ((k / w) % h) + k % w) as f32)
        .collect();
    let map = Tensor::<4>::from_data(TensorData::new(map, [1, 2, h, w]), &device);
    let sampled = common::values(bilinear_sample(map, coords.u, coords.v, 8));
    // By hand: x = (212.3 + 0.5) / 8 - 0.5 = 26.1, y = (56.55 + 0.5) / 8 - 0.5 = 6.63125;
    // bilinear in a plane is exact: 100 c + 10 y + x.
    let (x, y) = (26.1f32, 6.63125f32);
    for (c, got) in sampled.iter().enumerate() {
        let expected = 100.0 * c as f32 + 10.0 * y + x;
        assert!(
            (got - expected).abs() < 1e-3,
            "channel {c}: {got} vs {expected}"
        );
    }
}

#[test]
fn points_behind_or_beside_the_camera_are_outside() {
    let device = Device::flex();
    let p = [
        200.0, -100.0, 0.0, 0.0, 60.0, 0.0, -100.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ];
    let projection = Tensor::<3>::from_data(TensorData::new(p.to_vec(), [1, 3, 4]), &device);
    let xyz = Tensor::<3>::from_data(
        TensorData::new(vec![-10.0f32, 0.0, 0.0, 10.0, -30.0, 0.0], [1, 2, 3]),
        &device,
    );
    assert_eq!(
        common::values(project_points(xyz, projection).inside),
        vec![0.0, 0.0]
    );
}
