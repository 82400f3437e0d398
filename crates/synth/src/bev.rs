//! The BEV ground truth of docs/targets.md and the sidecar's object boxes,
//! both in the ego frame of a frame.

use fusenav_core::Pose;
use fusenav_kitti::sidecar::{
    BevClass, BevGrid, ObjectBox, ObjectClass, BEV_CELL_M, BEV_COLS, BEV_ROWS, NEARBY_RADIUS_M,
    OBJECT_RADIUS_M,
};

use crate::camera::world_from_ego;
use crate::geometry::V3;
use crate::objects::AgentState;
use crate::scene::FrameScene;

/// Obstacles are what stands between these heights above the ground.
const OBSTACLE_LOW_M: f32 = 0.3;
const OBSTACLE_HIGH_M: f32 = 2.0;
/// Samples per cell side: a cell is occupied if any sample is.
const SAMPLES: usize = 3;

pub fn bev_grid(scene: &FrameScene, ego_pose: &Pose) -> BevGrid {
    let (rotation, translation) = world_from_ego(ego_pose);
    let mut grid = BevGrid::default();
    for row in 0..BEV_ROWS {
        for col in 0..BEV_COLS {
            let (cx, cy) = BevGrid::cell_center_m(row, col);
            let mut class = BevClass::Free;
            for i in 0..SAMPLES * SAMPLES {
                let offset = |k: usize| ((k as f32 + 0.5) / SAMPLES as f32 - 0.5) * BEV_CELL_M;
                let p = rotation * V3::new(cx + offset(i % SAMPLES), cy + offset(i / SAMPLES), 0.0)
                    + translation;
                match scene.occupied(p.x, p.y, OBSTACLE_LOW_M, OBSTACLE_HIGH_M) {
                    (_, true) => {
                        class = BevClass::Dynamic;
                        break;
                    }
                    (true, false) => class = BevClass::Static,
                    _ => {}
                }
            }
            grid.set(row, col, class);
        }
    }
    grid
}

/// A world-frame box seen from the ego.
fn to_ego(state: &AgentState, moving: bool, ego_pose: &Pose) -> ObjectBox {
    let (rotation, translation) = world_from_ego(ego_pose);
    let inv = rotation.transpose();
    let c = inv * (state.center - translation);
    let heading = inv * V3::new(state.yaw.cos(), state.yaw.sin(), 0.0);
    let v = inv * state.velocity;
    ObjectBox {
        id: state.id,
        class: state.class,
        moving,
        center_m: [c.x, c.y, c.z],
        size_m: [state.size.x, state.size.y, state.size.z],
        yaw_rad: heading.y.atan2(heading.x),
        velocity_mps: [v.x, v.y, v.z],
    }
}

/// The boxes of cars, cyclists and pedestrians near the ego, and how many
/// of them move within [`NEARBY_RADIUS_M`].
pub fn object_boxes(scene: &FrameScene, ego_pose: &Pose) -> (Vec<ObjectBox>, usize) {
    let ego = ego_pose.translation.vector.cast::<f32>();
    let near = |c: &V3, radius: f32| (c - ego).norm() < radius;
    let mut boxes: Vec<ObjectBox> = scene
        .world
        .parked
        .iter()
        .filter(|p| near(&p.center, OBJECT_RADIUS_M))
        .map(|p| {
            let state = AgentState {
                id: p.id,
                class: ObjectClass::Car,
                center: p.center,
                size: p.size,
                yaw: p.yaw,
                velocity: V3::zeros(),
            };
            to_ego(&state, false, ego_pose)
        })
        .collect();
    boxes.extend(
        scene
            .agents
            .iter()
            .filter(|a| near(&a.center, OBJECT_RADIUS_M))
            .map(|a| to_ego(a, true, ego_pose)),
    );
    let nearby = scene
        .agents
        .iter()
        .filter(|a| near(&a.center, NEARBY_RADIUS_M))
        .count();
    (boxes, nearby)
}
