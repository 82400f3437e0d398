//! Dynamic objects with trajectories of their own: oncoming cars, a car
//! ahead in the ego lane, cyclists the ego overtakes, pedestrians crossing
//! the road ahead or walking along the sidewalks. Their density follows the
//! traffic scenario of the time.

use fusenav_kitti::sidecar::{ObjectClass, Traffic};
use rand::{Rng, RngCore};

use crate::expert::ExpertWorld;
use crate::geometry::{Shape, V3};
use crate::materials::{Material, Rgb};
use crate::objects::{AgentState, Primitive};
use crate::road::{RoadNetwork, PROFILE};

/// Someone about to cross waits at the curb this long first, in sight: the
/// expert yields to those about to step out (`expert::Walker::in_the_way`).
const CURB_WAIT_S: f32 = 6.0;
/// Agents get ids from here on; static scenery ids stay below.
pub const FIRST_AGENT_ID: u32 = 1_000_000;
const EGO_ROAD: usize = 0;
const ONCOMING_LANE_M: f32 = PROFILE.centre_line + 1.75;
/// Cyclists ride just inside the ego lane, clear of the parked cars.
const CYCLE_LANE_M: f32 = PROFILE.parking_line + 0.45;
pub const CAR_SIZE: V3 = V3::new(4.3, 1.8, 1.5);
const CYCLIST_SIZE: V3 = V3::new(1.8, 0.6, 1.75);
/// Where people walk along the sidewalks, by side (right, left) and
/// direction (with the ego's, against it): apart by more than a person's
/// width, and clear of the lamp posts and of those who cross.
const SIDEWALK_LANES_M: [[f32; 2]; 2] = [[-5.9, -6.5], [6.8, 7.4]];
const PEDESTRIAN_SIZE: V3 = V3::new(0.5, 0.5, 1.75);
/// Half the time step of the velocity's central difference.
const VELOCITY_DT_S: f32 = 0.05;

pub const CAR_COLOURS: [Rgb; 7] = [
    [0.6, 0.6, 0.6],
    [0.02, 0.02, 0.02],
    [0.28, 0.29, 0.3],
    [0.35, 0.02, 0.02],
    [0.02, 0.06, 0.25],
    [0.7, 0.7, 0.68],
    [0.12, 0.12, 0.14],
];
const CLOTH_COLOURS: [Rgb; 5] = [
    [0.05, 0.05, 0.1],
    [0.3, 0.05, 0.05],
    [0.15, 0.15, 0.15],
    [0.02, 0.1, 0.2],
    [0.4, 0.35, 0.2],
];

#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// Along the ego road at lateral offset `d`, its arc length interpolated
    /// between (time, s) samples; moving towards smaller s means oncoming.
    Along { d: f32, samples: Vec<(f32, f32)> },
    /// Across the ego road at arc length `s`, from offset `d0` to `d1`.
    Crossing {
        s: f32,
        d0: f32,
        d1: f32,
        t0: f32,
        speed: f32,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Agent {
    pub id: u32,
    pub class: ObjectClass,
    pub size: V3,
    pub colour: Rgb,
    pub motion: Motion,
}

impl Agent {
    /// Ground point and heading at time `t`, if the agent exists then.
    fn placement(&self, roads: &RoadNetwork, t: f32) -> Option<(V3, f32)> {
        let road = &roads.roads[EGO_ROAD];
        match &self.motion {
            Motion::Along { d, samples } => {
                let (first, last) = (samples.first()?, samples.last()?);
                if t < first.0 || t > last.0 {
                    return None;
                }
                let s = arc_at(samples, t);
                if s < 0.0 || s > road.length() {
                    return None;
                }
                let (p, heading) = road.offset_point(s, *d);
                let backwards = last.1 < first.1;
                Some((
                    p,
                    if backwards {
                        heading + std::f32::consts::PI
                    } else {
                        heading
                    },
                ))
            }
            Motion::Crossing { s, .. } => {
                let (d, direction) = self.crossing_offset(t)?;
                let (p, heading) = road.offset_point(*s, d);
                Some((p, heading + direction * std::f32::consts::FRAC_PI_2))
            }
        }
    }

    pub fn state(&self, roads: &RoadNetwork, t: f32) -> Option<AgentState> {
        let center_at = |t: f32| {
            self.placement(roads, t).map(|(p, yaw)| {
                let (ground, _) = roads.height(p.x, p.y);
                (V3::new(p.x, p.y, ground + self.size.z / 2.0), yaw)
            })
        };
        let (center, yaw) = center_at(t)?;
        let before = center_at(t - VELOCITY_DT_S).map_or(center, |c| c.0);
        let after = center_at(t + VELOCITY_DT_S).map_or(center, |c| c.0);
        let span =
            if center_at(t - VELOCITY_DT_S).is_some() && center_at(t + VELOCITY_DT_S).is_some() {
                2.0
            } else {
                1.0
            };
        Some(AgentState {
            id: self.id,
            class: self.class,
            center,
            size: self.size,
            yaw,
            velocity: (after - before) / (span * VELOCITY_DT_S),
        })
    }

    pub fn primitives(&self, state: &AgentState) -> Vec<Primitive> {
        match self.class {
            ObjectClass::Car => {
                car_primitives(state.id, state.center, state.size, state.yaw, self.colour)
            }
            ObjectClass::Cyclist => person_primitives(state, self.colour, true),
            ObjectClass::Pedestrian => person_primitives(state, self.colour, false),
        }
    }
}

/// A car of `size` whose box is centred at `center`: body and cabin.
pub fn car_primitives(id: u32, center: V3, size: V3, yaw: f32, colour: Rgb) -> Vec<Primitive> {
    let (c, s) = (yaw.cos(), yaw.sin());
    let bottom = center.z - size.z / 2.0;
    let body_top = bottom + 0.62 * size.z;
    let clearance = 0.15;
    let body_center = V3::new(center.x, center.y, (bottom + clearance + body_top) / 2.0);
    let cabin_back = -0.08 * size.x;
    let cabin = V3::new(
        center.x + c * cabin_back,
        center.y + s * cabin_back,
        (body_top + bottom + size.z) / 2.0,
    );
    vec![
        Primitive {
            shape: Shape::yaw_box(
                body_center,
                V3::new(
                    size.x / 2.0,
                    size.y / 2.0,
                    (body_top - bottom - clearance) / 2.0,
                ),
                yaw,
            ),
            material: Material::CarBody { colour },
            object: id,
        },
        Primitive {
            shape: Shape::yaw_box(
                cabin,
                V3::new(
                    0.28 * size.x,
                    0.45 * size.y,
                    (bottom + size.z - body_top) / 2.0,
                ),
                yaw,
            ),
            material: Material::CarCabin { colour },
            object: id,
        },
    ]
}

fn person_primitives(state: &AgentState, colour: Rgb, on_bike: bool) -> Vec<Primitive> {
    let ground = state.center.z - state.size.z / 2.0;
    let (x, y) = (state.center.x, state.center.y);
    let body = |radius: f32, z0: f32, z1: f32, material: Material| Primitive {
        shape: Shape::Cylinder {
            x,
            y,
            radius,
            z0: ground + z0,
            z1: ground + z1,
        },
        material,
        object: state.id,
    };
    let head = Primitive {
        shape: Shape::Sphere {
            center: V3::new(x, y, ground + state.size.z - 0.12),
            radius: 0.12,
        },
        material: Material::Skin,
        object: state.id,
    };
    if on_bike {
        let frame = Primitive {
            shape: Shape::yaw_box(
                V3::new(x, y, ground + 0.55),
                V3::new(state.size.x / 2.0, 0.05, 0.33),
                state.yaw,
            ),
            material: Material::Metal,
            object: state.id,
        };
        vec![frame, body(0.2, 0.9, 1.5, Material::Cloth { colour }), head]
    } else {
        vec![
            body(
                0.15,
                0.0,
                0.9,
                Material::Cloth {
                    colour: [0.04, 0.04, 0.06],
                },
            ),
            body(0.2, 0.85, 1.5, Material::Cloth { colour }),
            head,
        ]
    }
}

/// The ego's arc length along the ego road at time `t` (linear in frames).
pub struct EgoTimeline<'a> {
    pub times: &'a [f32],
    pub s: &'a [f32],
}

impl EgoTimeline<'_> {
    pub fn s_at(&self, t: f32) -> f32 {
        let k = self
            .times
            .partition_point(|&x| x <= t)
            .clamp(1, self.times.len() - 1);
        let (ta, tb) = (self.times[k - 1], self.times[k]);
        let f = ((t - ta) / (tb - ta).max(1e-6)).clamp(0.0, 1.0);
        self.s[k - 1] + (self.s[k] - self.s[k - 1]) * f
    }

    fn duration(&self) -> f32 {
        self.times[self.times.len() - 1]
    }
}

fn pick<T: Copy>(rng: &mut dyn RngCore, items: &[T]) -> T {
    items[rng.random_range(0..items.len())]
}

/// Seeds the agents of a sequence; `traffic_at(t)` gives the scenario's
/// traffic density at time `t`. With `expert_traffic` the cars ahead in the
/// ego lane and the pedestrians crossing it come from the expert's world
/// ([`expert_agents`]); without, they are placed around the ego's own drive.
pub fn spawn_agents(
    rng: &mut dyn RngCore,
    ego: &EgoTimeline,
    traffic_at: &dyn Fn(f32) -> Traffic,
    expert_traffic: bool,
) -> Vec<Agent> {
    let mut agents = Vec::new();
    let mut next_id = FIRST_AGENT_ID;
    let mut add = |agents: &mut Vec<Agent>, class, size, colour, motion| {
        agents.push(Agent {
            id: next_id,
            class,
            size,
            colour,
            motion,
        });
        next_id += 1;
    };
    let end = ego.duration();
    // Each kind: mean seconds between two agents in normal and in dense traffic.
    let kinds: [(ObjectClass, f32, f32); 5] = [
        (ObjectClass::Car, 6.0, 2.0),
        (ObjectClass::Car, 30.0, 10.0),
        (ObjectClass::Cyclist, 25.0, 8.0),
        (ObjectClass::Pedestrian, 15.0, 5.0),
        (ObjectClass::Pedestrian, 5.0, 2.5),
    ];
    for (kind, &(class, normal_gap, dense_gap)) in kinds.iter().enumerate() {
        if expert_traffic && (kind == 1 || kind == 3) {
            continue;
        }
        let mut t = -rng.random_range(0.0..normal_gap);
        while t < end + 5.0 {
            let gap = if traffic_at(t.max(0.0)) == Traffic::Dense {
                dense_gap
            } else {
                normal_gap
            };
            t += gap * rng.random_range(0.3..1.7f32);
            let s_then = ego.s_at(t.clamp(0.0, end));
            let motion = match kind {
                0 => {
                    // Oncoming: meets the ego at time t.
                    let v = rng.random_range(7.0..13.0f32);
                    Motion::Along {
                        d: ONCOMING_LANE_M,
                        samples: vec![(t - 12.0, s_then + 12.0 * v), (t + 6.0, s_then - 6.0 * v)],
                    }
                }
                1 => lead_car(rng, ego, t, end),
                2 => {
                    let v = rng.random_range(3.5..6.0f32);
                    Motion::Along {
                        d: CYCLE_LANE_M,
                        samples: vec![(t - 12.0, s_then - 12.0 * v), (t + 6.0, s_then + 6.0 * v)],
                    }
                }
                3 => {
                    // Crosses the ego lane 25 m ahead of the ego, at time t.
                    let speed = rng.random_range(1.1..1.6f32);
                    let (d0, d1) = (PROFILE.right_edge - 1.5, PROFILE.left_edge + 1.5);
                    let (d0, d1) = if rng.random_bool(0.5) {
                        (d0, d1)
                    } else {
                        (d1, d0)
                    };
                    Motion::Crossing {
                        s: s_then + 25.0,
                        d0,
                        d1,
                        t0: t - d0.abs() / speed,
                        speed,
                    }
                }
                _ => {
                    let (side, backwards) = (rng.random_range(0..2), rng.random_range(0..2));
                    let d = SIDEWALK_LANES_M[side][backwards];
                    let pace = rng.random_range(0.6..1.5f32);
                    let v = if backwards == 1 { -pace } else { pace };
                    let s0 = s_then + rng.random_range(-10.0..60.0f32);
                    Motion::Along {
                        d,
                        samples: vec![(t - 25.0, s0 - 25.0 * v), (t + 25.0, s0 + 25.0 * v)],
                    }
                }
            };
            let (size, colour) = match class {
                ObjectClass::Car => (CAR_SIZE, pick(rng, &CAR_COLOURS)),
                ObjectClass::Cyclist => (CYCLIST_SIZE, pick(rng, &CLOTH_COLOURS)),
                ObjectClass::Pedestrian => (PEDESTRIAN_SIZE, pick(rng, &CLOTH_COLOURS)),
            };
            add(&mut agents, class, size, colour, motion);
        }
    }
    agents
}

/// A box on the ego road: its centre's arc length and lateral offset, its
/// extent along and across the road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoadBox {
    pub center: [f32; 2],
    pub extent: [f32; 2],
}

impl RoadBox {
    /// Within half a metre of each other along the road while they overlap
    /// across it.
    fn near(&self, other: &RoadBox) -> bool {
        const MARGIN_M: f32 = 0.5;
        let (p, q) = (self.center, other.center);
        let (e, f) = (self.extent, other.extent);
        (p[0] - q[0]).abs() < (e[0] + f[0]) / 2.0 + MARGIN_M
            && (p[1] - q[1]).abs() < (e[1] + f[1]) / 2.0
    }
}

/// `kept` and those of `candidates` that would run into none of them, no
/// candidate before them and none of the `standing` boxes: not a faster car
/// catching up with a slower one, two people meeting on a sidewalk lane, a
/// car through someone on a crossing or a cyclist through a parked car
/// that sticks out.
pub fn without_collisions(
    mut kept: Vec<Agent>,
    candidates: Vec<Agent>,
    standing: &[RoadBox],
) -> Vec<Agent> {
    for agent in candidates {
        let (from, to) = agent.span();
        let hits_standing = standing.iter().any(|b| {
            (0..)
                .map(|k| from + k as f32 * COLLISION_STEP_S)
                .take_while(|&t| t <= to)
                .any(|t| agent.road_box(t).is_some_and(|a| a.near(b)))
        });
        if !hits_standing && !kept.iter().any(|other| agent.runs_into(other)) {
            kept.push(agent);
        }
    }
    kept
}

/// The time step at which agents' paths are compared.
const COLLISION_STEP_S: f32 = 0.25;

impl Agent {
    /// Where along and across the ego road the agent is at `t`, and its
    /// extent along and across it.
    fn road_box(&self, t: f32) -> Option<RoadBox> {
        let (length, width) = (self.size.x, self.size.y);
        match &self.motion {
            Motion::Along { d, samples } => {
                let (first, last) = (samples.first()?, samples.last()?);
                (first.0..=last.0).contains(&t).then(|| RoadBox {
                    center: [arc_at(samples, t), *d],
                    extent: [length, width],
                })
            }
            Motion::Crossing { s, .. } => {
                let (d, _) = self.crossing_offset(t)?;
                Some(RoadBox {
                    center: [*s, d],
                    extent: [width, length],
                })
            }
        }
    }

    /// The time span the agent is on the road.
    fn span(&self) -> (f32, f32) {
        match &self.motion {
            Motion::Along { samples, .. } => (samples[0].0, samples[samples.len() - 1].0),
            Motion::Crossing {
                d0, d1, t0, speed, ..
            } => (t0 - CURB_WAIT_S, t0 + (d1 - d0).abs() / speed),
        }
    }

    /// Lateral offset and direction of a crossing agent at `t`, from the
    /// time it waits at the curb to the time it reaches the other side.
    fn crossing_offset(&self, t: f32) -> Option<(f32, f32)> {
        let Motion::Crossing {
            d0, d1, t0, speed, ..
        } = self.motion
        else {
            return None;
        };
        let walked = (t - t0) * speed;
        let waiting = (t0 - CURB_WAIT_S..t0).contains(&t);
        (waiting || (0.0..=(d1 - d0).abs()).contains(&walked)).then(|| {
            (
                d0 + (d1 - d0).signum() * walked.max(0.0),
                (d1 - d0).signum(),
            )
        })
    }

    /// Whether the two ever come near each other (see [`RoadBox`]).
    fn runs_into(&self, other: &Agent) -> bool {
        let ((a0, a1), (b0, b1)) = (self.span(), other.span());
        (0..)
            .map(|k| a0.max(b0) + k as f32 * COLLISION_STEP_S)
            .take_while(|&t| t <= a1.min(b1))
            .any(|t| {
                let (Some(a), Some(b)) = (self.road_box(t), other.road_box(t)) else {
                    return false;
                };
                a.near(&b)
            })
    }
}

/// Arc length at time `t` of `(time, arc length)` samples, linear between.
fn arc_at(samples: &[(f32, f32)], t: f32) -> f32 {
    let k = samples
        .partition_point(|&(ts, _)| ts <= t)
        .clamp(1, samples.len() - 1);
    let ((ta, sa), (tb, sb)) = (samples[k - 1], samples[k]);
    sa + (sb - sa) * ((t - ta) / (tb - ta).max(1e-6)).clamp(0.0, 1.0)
}

/// A car in the ego lane, driving ahead of the ego for a while: it closes in
/// from far ahead, follows at a varying gap, and pulls away again.
fn lead_car(rng: &mut dyn RngCore, ego: &EgoTimeline, start: f32, end: f32) -> Motion {
    let duration = rng.random_range(15.0..40.0f32);
    let gap = rng.random_range(14.0..28.0f32);
    let phase = rng.random_range(0.0..std::f32::consts::TAU);
    let samples = (0..=(duration * 2.0) as usize)
        .map(|k| {
            let t = start + k as f32 * 0.5;
            let ramp_in = (1.0 - (t - start) / 5.0).clamp(0.0, 1.0);
            let ramp_out = (1.0 - (start + duration - t) / 5.0).clamp(0.0, 1.0);
            let g = gap + 3.0 * (0.2 * t + phase).sin() + 60.0 * (ramp_in + ramp_out);
            (t, ego.s_at(t.clamp(0.0, end)) + g)
        })
        .collect();
    Motion::Along { d: 0.0, samples }
}

/// The expert world's vehicles (driven along their tracks in the ego lane)
/// and pedestrians (walking across at the crossings), ids from `first_id`.
pub fn expert_agents(
    rng: &mut dyn RngCore,
    world: &ExpertWorld,
    vehicle_tracks: &[Vec<(f32, f32)>],
    first_id: u32,
) -> Vec<Agent> {
    let vehicles = vehicle_tracks
        .iter()
        .filter(|track| track.len() >= 2)
        .map(|track| {
            (
                ObjectClass::Car,
                CAR_SIZE,
                Motion::Along {
                    d: 0.0,
                    samples: track.clone(),
                },
            )
        })
        .collect::<Vec<_>>();
    let walkers = world.walkers.iter().map(|w| {
        (
            ObjectClass::Pedestrian,
            PEDESTRIAN_SIZE,
            Motion::Crossing {
                s: world.crossings[w.crossing].s + w.along_m,
                d0: w.d0,
                d1: w.d1,
                t0: w.t0,
                speed: w.speed,
            },
        )
    });
    vehicles
        .into_iter()
        .chain(walkers)
        .enumerate()
        .map(|(k, (class, size, motion))| Agent {
            id: first_id + k as u32,
            class,
            size,
            colour: match class {
                ObjectClass::Car => pick(rng, &CAR_COLOURS),
                _ => pick(rng, &CLOTH_COLOURS),
            },
            motion,
        })
        .collect()
}
