//! The object types the static scenery, the agents and the frame scene all
//! share: a shape with its material and object id, and an agent's state at
//! one frame. It imports neither `agents` nor `scene`, so that those two
//! need not import each other's types.

use fusenav_core::nav::SENSOR_HEIGHT_M;
use fusenav_core::Pose;
use fusenav_kitti::sidecar::ObjectClass;

use crate::bvh::HasShape;
use crate::expert::EGO_FRONT_M;
use crate::geometry::{Shape, V3};
use crate::materials::Material;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    pub shape: Shape,
    pub material: Material,
    /// The object this shape belongs to (several shapes make one car).
    pub object: u32,
}

impl HasShape for Primitive {
    fn shape(&self) -> &Shape {
        &self.shape
    }
}

/// One agent's state at a frame time, in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AgentState {
    pub id: u32,
    pub class: ObjectClass,
    /// Centre of the box.
    pub center: V3,
    pub size: V3,
    pub yaw: f32,
    pub velocity: V3,
}

/// An upright box in the world frame: centre, half extents, heading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UprightBox {
    pub id: u32,
    pub center: V3,
    pub half: V3,
    pub yaw: f32,
}

impl UprightBox {
    pub fn agent(a: &AgentState) -> Self {
        Self {
            id: a.id,
            center: a.center,
            half: a.size / 2.0,
            yaw: a.yaw,
        }
    }

    /// The ground-plane corners.
    pub fn corners(&self) -> [(f32, f32); 4] {
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)].map(|(u, v)| {
            let (u, v) = (u * self.half.x, v * self.half.y);
            (self.center.x + c * u - s * v, self.center.y + s * u + c * v)
        })
    }

    /// Separating axes in the ground plane, then the height intervals.
    pub fn overlaps(&self, other: &UprightBox) -> bool {
        let axes = |b: &UprightBox| {
            let (c, s) = (b.yaw.cos(), b.yaw.sin());
            [(c, s), (-s, c)]
        };
        let project = |b: &UprightBox, (ax, ay): (f32, f32)| {
            let [(c, s), (nc, ns)] = axes(b);
            let centre = b.center.x * ax + b.center.y * ay;
            let reach = b.half.x * (c * ax + s * ay).abs() + b.half.y * (nc * ax + ns * ay).abs();
            (centre - reach, centre + reach)
        };
        let apart_on = |axis| {
            let ((a0, a1), (b0, b1)) = (project(self, axis), project(other, axis));
            a1 < b0 || b1 < a0
        };
        let separated = axes(self).into_iter().chain(axes(other)).any(apart_on);
        let heights_apart = self.center.z + self.half.z < other.center.z - other.half.z
            || other.center.z + other.half.z < self.center.z - self.half.z;
        !(separated || heights_apart)
    }
}

/// Half the ego car's length, width and height.
pub const EGO_HALF_EXTENTS: V3 = V3::new(2.15, 0.9, 0.75);

/// The ego car's box at its Velodyne pose: the front bumper
/// [`EGO_FRONT_M`] ahead of the sensor, the wheels [`SENSOR_HEIGHT_M`]
/// below it.
pub fn ego_box(velo_pose: &Pose) -> UprightBox {
    let rotation = velo_pose
        .rotation
        .to_rotation_matrix()
        .into_inner()
        .cast::<f32>();
    let translation: V3 = velo_pose.translation.vector.cast::<f32>();
    let forward: V3 = rotation.column(0).into_owned();
    let half = EGO_HALF_EXTENTS;
    UprightBox {
        id: 0,
        center: translation + forward * (EGO_FRONT_M - half.x)
            - V3::new(0.0, 0.0, SENSOR_HEIGHT_M - half.z),
        half,
        yaw: forward.y.atan2(forward.x),
    }
}
