//! The object types the static scenery, the agents and the frame scene all
//! share: a shape with its material and object id, and an agent's state at
//! one frame. It imports neither `agents` nor `scene`, so that those two
//! need not import each other's types.

use fusenav_kitti::sidecar::ObjectClass;

use crate::bvh::HasShape;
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
