//! The world a sequence is rendered in (ground, static scenery in one BVH,
//! agents with their own trajectories), and its state at one frame: the
//! agents' shapes at that time in a small BVH of their own.

use crate::agents::Agent;
use crate::bvh::{Bvh, Candidate, Cone};
use crate::geometry::{Aabb, Ray, ShapeHit, V3};
use crate::materials::{ground_surface, Conditions, Surface};
use crate::objects::{AgentState, Primitive, UprightBox};
use crate::road::{RoadNetwork, RoadSample};
use crate::traffic::{Signal, SpeedSign};

/// Object id of the ground and the sky in id buffers.
pub const NO_OBJECT: u32 = 0;

/// A parked car: listed in the sidecar like the moving ones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParkedCar {
    pub id: u32,
    pub center: V3,
    pub size: V3,
    pub yaw: f32,
}

impl ParkedCar {
    pub fn upright_box(&self) -> UprightBox {
        UprightBox {
            id: self.id,
            center: self.center,
            half: self.size / 2.0,
            yaw: self.yaw,
        }
    }
}

#[derive(Debug)]
pub struct World {
    pub roads: RoadNetwork,
    pub statics: Bvh<Primitive>,
    /// Street-lamp heads, lit at night.
    pub lamps: Vec<V3>,
    pub parked: Vec<ParkedCar>,
    pub agents: Vec<Agent>,
    /// Traffic signals; their poles and housings are among the statics,
    /// their lamps change with time.
    pub signals: Vec<Signal>,
    /// Speed limit signs, among the statics too.
    pub speed_signs: Vec<SpeedSign>,
}

pub enum HitKind<'a> {
    Ground(Option<RoadSample>),
    Object(&'a Primitive, ShapeHit),
}

pub struct Hit<'a> {
    pub t: f32,
    pub point: V3,
    pub normal: V3,
    pub kind: HitKind<'a>,
}

impl Hit<'_> {
    /// What the ray met: colour, reflectivity and the like, under `conditions`.
    pub fn surface(&self, conditions: &Conditions) -> Surface {
        match &self.kind {
            HitKind::Ground(sample) => {
                ground_surface(*sample, self.point.x, self.point.y, conditions)
            }
            HitKind::Object(prim, shape_hit) => {
                prim.material.surface(&prim.shape, shape_hit, conditions)
            }
        }
    }
}

impl Hit<'_> {
    pub fn object(&self) -> u32 {
        match self.kind {
            HitKind::Ground(_) => NO_OBJECT,
            HitKind::Object(p, _) => p.object,
        }
    }
}

/// What the rays of one cone may meet, per hierarchy: `None` where there
/// are too many and the hierarchy is used.
#[derive(Clone, Copy, Debug, Default)]
struct ConeCandidates<'a> {
    statics: Option<&'a [Candidate]>,
    dynamic: Option<&'a [Candidate]>,
}

/// A cone or sweep meeting more than this many shapes of one hierarchy (a
/// tile looking down a long street) traces that hierarchy per ray.
const MAX_CONE_CANDIDATES: usize = 48;

/// Buffers of [`FrameScene::cast_cone`], kept from cone to cone.
#[derive(Default)]
pub struct ConeBuffers {
    statics: Vec<Candidate>,
    dynamic: Vec<Candidate>,
}

/// What parallel rays from a small region (a tile's shadow rays) may meet,
/// per hierarchy: `None` where the hierarchy is used.
#[derive(Clone, Copy, Debug, Default)]
pub struct SweepCandidates<'a> {
    statics: Option<&'a [u32]>,
    dynamic: Option<&'a [u32]>,
}

/// Buffers of [`FrameScene::sweep`], kept from sweep to sweep.
#[derive(Default)]
pub struct SweepBuffers {
    statics: Vec<u32>,
    dynamic: Vec<u32>,
}

pub struct FrameScene<'w> {
    pub world: &'w World,
    pub dynamic: Bvh<Primitive>,
    pub agents: Vec<AgentState>,
}

impl<'w> FrameScene<'w> {
    /// The world at `time_s` seconds into the sequence.
    pub fn at(world: &'w World, time_s: f32) -> Self {
        let mut agents = Vec::new();
        let mut shapes = Vec::new();
        for agent in &world.agents {
            if let Some(state) = agent.state(&world.roads, time_s) {
                shapes.extend(agent.primitives(&state));
                agents.push(state);
            }
        }
        for signal in &world.signals {
            shapes.extend(signal.lamps(time_s));
        }
        Self {
            world,
            dynamic: Bvh::build(shapes),
            agents,
        }
    }

    /// The nearest surface a ray meets before `t_max`.
    pub fn cast(&self, ray: &Ray, t_max: f32) -> Option<Hit<'_>> {
        let ground = self.world.roads.intersect_ground(ray, t_max);
        self.cast_beyond_ground(ray, t_max, ground, None)
    }

    /// [`cast`](Self::cast) for rays from one origin, all inside the cone
    /// of `corners` widened by `slack` (see [`Cone::new`]): the scenery the
    /// cone may meet before the farthest ground hit is gathered once, and
    /// each ray tests only that, nearest first. Without corners, each ray
    /// is cast alone.
    pub fn cast_cone(
        &self,
        rays: &[Ray],
        corners: Option<[V3; 4]>,
        slack: f32,
        t_max: f32,
        buffers: &mut ConeBuffers,
    ) -> Vec<Option<Hit<'_>>> {
        let roads = &self.world.roads;
        let under_origin = rays
            .first()
            .map_or(0.0, |r| roads.height(r.origin.x, r.origin.y).0);
        let grounds: Vec<_> = rays
            .iter()
            .map(|ray| roads.intersect_ground_from(ray, t_max, under_origin))
            .collect();
        let lists = match (corners, rays.first()) {
            (Some(corners), Some(first)) => {
                let far = grounds
                    .iter()
                    .fold(0.0f32, |far, g| far.max(g.map_or(t_max, |g| g.0)));
                let cone = Cone::new(first.origin, corners, slack, far);
                let max = MAX_CONE_CANDIDATES;
                let statics = self
                    .world
                    .statics
                    .cone_candidates(&cone, max, &mut buffers.statics);
                let dynamic = self
                    .dynamic
                    .cone_candidates(&cone, max, &mut buffers.dynamic);
                Some(ConeCandidates {
                    statics: statics.then_some(&buffers.statics[..]),
                    dynamic: dynamic.then_some(&buffers.dynamic[..]),
                })
            }
            _ => None,
        };
        rays.iter()
            .zip(grounds)
            .map(|(ray, ground)| self.cast_beyond_ground(ray, t_max, ground, lists.as_ref()))
            .collect()
    }

    /// [`cast`](Self::cast) for a ray whose ground hit is known, among a
    /// cone's candidates where they are given.
    fn cast_beyond_ground(
        &self,
        ray: &Ray,
        t_max: f32,
        ground: Option<(f32, [f32; 2])>,
        cone: Option<&ConeCandidates>,
    ) -> Option<Hit<'_>> {
        let mut best: Option<Hit> = None;
        let mut limit = t_max;
        if let Some((t, g)) = ground {
            limit = t;
            let point = ray.at(t);
            best = Some(Hit {
                t,
                point,
                normal: V3::new(-g[0], -g[1], 1.0).normalize(),
                kind: HitKind::Ground(None),
            });
        }
        let lists = cone.map_or([None, None], |c| [c.statics, c.dynamic]);
        for (bvh, list) in [&self.world.statics, &self.dynamic].into_iter().zip(lists) {
            let found = match list {
                Some(candidates) => bvh.closest_among(candidates, ray, limit),
                None => bvh.closest(ray, limit),
            };
            if let Some((prim, hit)) = found {
                limit = hit.t;
                best = Some(Hit {
                    t: hit.t,
                    point: ray.at(hit.t),
                    normal: hit.normal,
                    kind: HitKind::Object(prim, hit),
                });
            }
        }
        // Only ground that is seen needs its road zone.
        if let Some(Hit {
            point,
            kind: HitKind::Ground(sample),
            ..
        }) = &mut best
        {
            *sample = self.world.roads.query(point.x, point.y);
        }
        best
    }

    /// Whether anything but the ground blocks the ray before `t_max`.
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.world.statics.any(ray, t_max) || self.dynamic.any(ray, t_max)
    }

    /// What rays along `dir` from any point of `origins` may meet before
    /// `t_max`, gathered once for [`occluded_among`](Self::occluded_among);
    /// nothing gathered where `origins` is empty.
    pub fn sweep<'b>(
        &self,
        origins: &Aabb,
        dir: &V3,
        t_max: f32,
        buffers: &'b mut SweepBuffers,
    ) -> SweepCandidates<'b> {
        if origins.min.x > origins.max.x {
            return SweepCandidates::default();
        }
        let max = MAX_CONE_CANDIDATES;
        let statics =
            self.world
                .statics
                .sweep_candidates(origins, dir, t_max, max, &mut buffers.statics);
        let dynamic = self
            .dynamic
            .sweep_candidates(origins, dir, t_max, max, &mut buffers.dynamic);
        SweepCandidates {
            statics: statics.then_some(&buffers.statics[..]),
            dynamic: dynamic.then_some(&buffers.dynamic[..]),
        }
    }

    /// [`occluded`](Self::occluded) among a sweep's candidates where they
    /// are given.
    pub fn occluded_among(&self, ray: &Ray, t_max: f32, sweep: &SweepCandidates) -> bool {
        let statics = &self.world.statics;
        let dynamic = &self.dynamic;
        sweep.statics.map_or_else(
            || statics.any(ray, t_max),
            |c| statics.any_among(c, ray, t_max),
        ) || sweep.dynamic.map_or_else(
            || dynamic.any(ray, t_max),
            |c| dynamic.any_among(c, ray, t_max),
        )
    }

    /// Whether a static or a moving object stands on the ground at (x, y)
    /// between `low` and `high` metres above it: (static, dynamic).
    pub fn occupied(&self, x: f32, y: f32, low: f32, high: f32) -> (bool, bool) {
        let (ground, _) = self.world.roads.height(x, y);
        let ray = Ray {
            origin: V3::new(x, y, ground + high),
            dir: V3::new(0.0, 0.0, -1.0),
        };
        (
            self.world.statics.any(&ray, high - low),
            self.dynamic.any(&ray, high - low),
        )
    }
}
