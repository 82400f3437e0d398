//! The traffic the expert drives in, laid out along the ego road from the
//! sequence's seed: speed limits per stretch, traffic lights at junctions
//! and at some mid-block crossings, zebra crossings with pedestrians, and
//! vehicles that enter the ego lane ahead. Also what the sensors see of it:
//! the signs that post each limit, signal poles and heads, and the paint of
//! stop lines and zebras.

use fusenav_kitti::sidecar::{LightState, Traffic};
use rand::{Rng, RngCore};

use crate::agents::FIRST_AGENT_ID;
use crate::config::LightsConfig;
use crate::expert::{
    self, Crossing, DriverStyle, ExpertWorld, LightCycle, SpeedProfile, TrafficLight, Vehicle,
    Walker, CROSSING_STOP_M, EGO_FRONT_M, FRAME_DT_S,
};
use crate::geometry::{Shape, V3};
use crate::materials::{Material, Rgb};
use crate::objects::Primitive;
use crate::road::{Paint, Road, PROFILE};

/// Ids of the signals and speed signs: below the agents', above the static
/// scenery's.
pub const FIRST_SIGNAL_ID: u32 = FIRST_AGENT_ID - 100_000;
/// Spacing of the speed profile's samples.
const PROFILE_STEP_M: f32 = 0.5;
/// Speed limits of the stretches: 30, 40 and 50 km/h.
pub const SPEED_LIMITS_MPS: [f32; 3] = [8.3, 11.1, 13.9];
/// The face of the sign that posts each limit. The network sees the image
/// at a third of KITTI's resolution, where digits do not survive, so the
/// limit is the face's colour (none of the other signs' colours); the LiDAR
/// sees the same plate for every limit.
pub const SPEED_SIGN_FACES: [Rgb; 3] = [[0.6, 0.05, 0.6], [0.05, 0.55, 0.6], [0.85, 0.85, 0.85]];
/// A stretch that begins at a junction is posted this far past its centre,
/// clear of the side road and, after a turn, in view before the ego reaches
/// it; the new limit holds from the sign on.
const SIGN_PAST_JUNCTION_M: f32 = 25.0;
/// Signs keep this far from crossings and stop lines, and the obstacles
/// (parked cars that stick out) this far from signs.
const SIGN_CLEARANCE_M: f32 = 10.0;
/// Where a sign's pole stands (on the right sidewalk) and the height and
/// half size of its plate: larger than a real one (0.6-0.75 m across), as
/// the lamps are, to be seen far enough ahead to brake for.
const SIGN_D_M: f32 = PROFILE.right_edge - 0.6;
const SIGN_PLATE_Z_M: f32 = 2.5;
const SIGN_PLATE_HALF_M: f32 = 0.5;
const SIGN_FACE_HALF_M: f32 = 0.38;
/// The stop line of a junction's light, before the junction's centre.
const JUNCTION_STOP_M: f32 = 12.0;
/// Mid-block crossings are this far apart, at least and at most.
const CROSSING_SPACING_M: (f32, f32) = (120.0, 260.0);
/// Mid-block crossings keep this far from junctions.
const JUNCTION_CLEARANCE_M: f32 = 35.0;
/// Where a signal's pole stands: on the right sidewalk, just past the line.
const SIGNAL_D_M: f32 = PROFILE.right_edge - 0.5;
const SIGNAL_BEYOND_LINE_M: f32 = 1.0;
/// Heights of the side head's and the overhead head's middle lamps, and
/// where the overhead one hangs.
const SIDE_HEAD_Z_M: f32 = 2.9;
const OVERHEAD_Z_M: f32 = 5.0;
const OVERHEAD_D_M: f32 = -1.0;
/// Large lamps: the network sees the camera image at a third of KITTI's
/// resolution, where a real 0.3 m lens at 30 m is about two pixels.
const LAMP_RADIUS_M: f32 = 0.28;
const LAMP_SPACING_M: f32 = 0.62;
/// Parked cars that stick out into the lane are this far apart, at least
/// and at most; the ego passes them at a crawl while any part of it is
/// beside one (its arc length from this far before the car's centre to
/// this far after).
const OBSTACLE_SPACING_M: (f32, f32) = (150.0, 350.0);
const OBSTACLE_PASSING_MPS: f32 = 3.0;
const OBSTACLE_REACH_M: (f32, f32) = (6.0, 5.0);
/// Walkers start and end on the sidewalk, this far beyond the curb.
const WALK_FROM_CURB_M: f32 = 0.8;
/// Offsets from a crossing's centre line of the lanes that walkers keep to
/// (a walker's width apart, within the stripes).
const WALK_LANES_M: [f32; 3] = [0.4, 1.0, 1.6];

/// A signal as the sensors see it: a pole on the right sidewalk with a
/// head at eye height, and a mast arm with a second head over the ego lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Signal {
    /// Ground point of the pole.
    pub pole: V3,
    /// Centres of the two heads' middle lamps.
    pub heads: [V3; 2],
    /// The road's heading there; the heads face against it.
    pub heading: f32,
    pub cycle: LightCycle,
    pub id: u32,
}

/// A speed limit sign: a pole on the right sidewalk with a dark-rimmed
/// plate whose face's colour posts the limit from here on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedSign {
    /// Arc length along the ego road where the limit begins.
    pub s: f32,
    pub limit_mps: f32,
    /// Ground point of the pole.
    pub pole: V3,
    /// The road's heading there; the plate faces against it.
    pub heading: f32,
    pub id: u32,
}

pub struct TrafficPlan {
    pub profile: SpeedProfile,
    pub speed_signs: Vec<SpeedSign>,
    /// Arc lengths of the parked cars that stick out into the ego lane.
    pub obstacles: Vec<f32>,
    pub world: ExpertWorld,
    pub signals: Vec<Signal>,
    pub paint: Vec<Paint>,
}

impl TrafficPlan {
    /// Arc lengths of the crossings, the signal poles and the speed
    /// signs, where the scenery leaves room.
    pub fn keep_clear(&self) -> Vec<f32> {
        let crossings = self.world.crossings.iter().map(|c| c.s);
        let lights = self.world.lights.iter().map(|l| l.s + SIGNAL_BEYOND_LINE_M);
        let signs = self.speed_signs.iter().map(|sign| sign.s);
        crossings.chain(lights).chain(signs).collect()
    }
}

/// The lights to set turning amber in front of the ego, drawn from their
/// own stream (so that a drive without them has the same world).
pub struct LightOnsets<'a> {
    pub config: &'a LightsConfig,
    pub rng: &'a mut dyn RngCore,
}

/// Plans the traffic along `road` for a drive of `duration_s` seconds
/// starting at arc length `s0`; `traffic_at(t)` is the scenario's density.
pub fn plan(
    rng: &mut dyn RngCore,
    road: &Road,
    junctions: &[f32],
    s0: f32,
    duration_s: f32,
    traffic_at: &dyn Fn(f32) -> Traffic,
    onsets: LightOnsets,
) -> TrafficPlan {
    let length = road.length();
    let samples = (length / PROFILE_STEP_M) as usize + 1;
    let headings: Vec<f32> = (0..samples)
        .map(|i| road.sample(i as f32 * PROFILE_STEP_M).1)
        .collect();
    // A new limit at every junction and now and then between, posted on a
    // sign where it begins.
    let first_limit = SPEED_LIMITS_MPS[rng.random_range(0..SPEED_LIMITS_MPS.len())];
    let mut postings: Vec<(f32, f32, bool)> = Vec::new();
    let mut next_change = rng.random_range(150.0..400.0f32);
    for i in 0..samples {
        let s = i as f32 * PROFILE_STEP_M;
        let at_junction = junctions
            .iter()
            .any(|j| (j - s).abs() < PROFILE_STEP_M / 2.0);
        if s > next_change || at_junction {
            let limit = SPEED_LIMITS_MPS[rng.random_range(0..SPEED_LIMITS_MPS.len())];
            let posted = if at_junction {
                s + SIGN_PAST_JUNCTION_M
            } else {
                s
            };
            postings.push((posted, limit, at_junction));
            next_change = s + rng.random_range(150.0..400.0f32);
        }
    }
    let style = DriverStyle::default();

    let mut world = ExpertWorld::default();
    let mut paint = Vec::new();
    for &j in junctions {
        let s = j - JUNCTION_STOP_M;
        if s > s0 + 10.0 && rng.random_bool(0.8) {
            world.lights.push(TrafficLight {
                s,
                cycle: cycle(rng),
            });
            paint.push(Paint::StopLine { s });
        }
    }
    let mut s = s0 + rng.random_range(40.0..CROSSING_SPACING_M.1);
    while s < length - 30.0 {
        if junctions
            .iter()
            .all(|j| (j - s).abs() > JUNCTION_CLEARANCE_M)
        {
            world.crossings.push(Crossing { s, zebra: true });
            paint.push(Paint::Zebra { s });
            if rng.random_bool(0.4) {
                let line = s - CROSSING_STOP_M;
                world.lights.push(TrafficLight {
                    s: line,
                    cycle: cycle(rng),
                });
                paint.push(Paint::StopLine { s: line });
            }
        }
        s += rng.random_range(CROSSING_SPACING_M.0..CROSSING_SPACING_M.1);
    }
    world.lights.sort_by(|a, b| a.s.total_cmp(&b.s));
    let speed_signs = post_limits(
        road,
        &postings,
        &world,
        FIRST_SIGNAL_ID + world.lights.len() as u32,
    );
    world.speed_signs = speed_signs
        .iter()
        .map(|sign| (sign.s, sign.limit_mps))
        .collect();
    let limits: Vec<f32> = (0..samples)
        .map(|i| {
            let s = i as f32 * PROFILE_STEP_M;
            speed_signs
                .iter()
                .rev()
                .find(|sign| sign.s <= s)
                .map_or(first_limit, |sign| sign.limit_mps)
        })
        .collect();
    let profile = SpeedProfile::new(PROFILE_STEP_M, &headings, &limits, &style);
    // Now and then a parked car sticks out into the lane, away from
    // junctions, crossings and stop lines.
    let mut obstacles = Vec::new();
    let mut s = s0 + rng.random_range(30.0..OBSTACLE_SPACING_M.1);
    while s < length - 30.0 {
        let clear = junctions.iter().all(|j| (j - s).abs() > 30.0)
            && world.crossings.iter().all(|c| (c.s - s).abs() > 20.0)
            && world.lights.iter().all(|l| (l.s - s).abs() > 20.0)
            && speed_signs
                .iter()
                .all(|sign| (sign.s - s).abs() > SIGN_CLEARANCE_M);
        if clear && rng.random_bool(0.6) {
            obstacles.push(s);
        }
        s += rng.random_range(OBSTACLE_SPACING_M.0..OBSTACLE_SPACING_M.1);
    }
    let stretches: Vec<(f32, f32)> = obstacles
        .iter()
        .map(|&s| (s - OBSTACLE_REACH_M.0, s + OBSTACLE_REACH_M.1))
        .collect();
    let profile = profile.with_obstacles(&stretches, OBSTACLE_PASSING_MPS, &style);

    // Pedestrians cross at every crossing now and then, more in dense traffic.
    for (c, crossing) in world.crossings.iter().enumerate() {
        let first_walker = world.walkers.len();
        let signal = world
            .lights
            .iter()
            .find(|l| (l.s + CROSSING_STOP_M - crossing.s).abs() < 0.5);
        let mut t = -rng.random_range(0.0..10.0f32);
        while t < duration_s + 10.0 {
            let gap = if traffic_at(t.max(0.0)) == Traffic::Dense {
                6.0
            } else {
                14.0
            };
            t += gap * rng.random_range(0.4..1.6f32);
            // At a signalled crossing people walk while the cars have red.
            let start = signal.map_or(t, |l| next_red(&l.cycle, t));
            let (d0, d1) = (
                PROFILE.right_edge - WALK_FROM_CURB_M,
                PROFILE.left_edge + WALK_FROM_CURB_M,
            );
            let (d0, d1, side) = if rng.random_bool(0.5) {
                (d0, d1, 1.0)
            } else {
                (d1, d0, -1.0)
            };
            let mut walker = Walker {
                crossing: c,
                along_m: 0.0,
                t0: start,
                speed: rng.random_range(1.1..1.6),
                d0,
                d1,
            };
            // Each direction keeps to its own half of the stripes, and no
            // one shares a lane with someone still on it: nobody walks into
            // anybody.
            let (from, to) = walker.walking();
            let lane = WALK_LANES_M.iter().find(|&&lane| {
                world.walkers[first_walker..].iter().all(|w| {
                    let (w_from, w_to) = w.walking();
                    w.along_m != side * lane || w_to + 1.0 < from || to + 1.0 < w_from
                })
            });
            if let Some(lane) = lane {
                walker.along_m = side * lane;
                world.walkers.push(walker);
            }
        }
    }
    // Vehicles enter the ego lane ahead of the ego and turn off at a
    // junction or drive on.
    let mut t = rng.random_range(0.0..8.0f32);
    while t < duration_s {
        let exit_s = junctions
            .iter()
            .copied()
            .filter(|&j| j > s0 && rng.random_bool(0.4))
            .fold(length, f32::min);
        world.vehicles.push(Vehicle {
            enter_t: t,
            enter_ahead_m: rng.random_range(35.0..70.0),
            speed_factor: rng.random_range(0.75..1.0),
            exit_s,
        });
        let gap = if traffic_at(t) == Traffic::Dense {
            5.0
        } else {
            14.0
        };
        t += gap * rng.random_range(0.5..1.5f32);
    }
    let frames = (duration_s / FRAME_DT_S).round() as usize;
    time_onsets(onsets, &mut world, &profile, s0, frames);
    let signals = world
        .lights
        .iter()
        .enumerate()
        .map(|(k, light)| {
            let s = light.s + SIGNAL_BEYOND_LINE_M;
            let (pole, heading) = road.offset_point(s, SIGNAL_D_M);
            let (over, _) = road.offset_point(s, OVERHEAD_D_M);
            Signal {
                pole,
                heads: [
                    pole + V3::new(0.0, 0.0, SIDE_HEAD_Z_M),
                    V3::new(over.x, over.y, pole.z + OVERHEAD_Z_M),
                ],
                heading,
                cycle: light.cycle,
                id: FIRST_SIGNAL_ID + k as u32,
            }
        })
        .collect();
    TrafficPlan {
        profile,
        speed_signs,
        obstacles,
        world,
        signals,
        paint,
    }
}

/// The signs of `postings` (arc length, limit, whether at a junction) on
/// `road`: a mid-block one moved on past any crossing or stop line it would
/// stand at, one that a later one would stand too close to left out.
fn post_limits(
    road: &Road,
    postings: &[(f32, f32, bool)],
    world: &ExpertWorld,
    first_id: u32,
) -> Vec<SpeedSign> {
    let blockers: Vec<f32> = world
        .crossings
        .iter()
        .map(|c| c.s)
        .chain(world.lights.iter().map(|l| l.s))
        .collect();
    let mut placed: Vec<(f32, f32)> = Vec::new();
    for &(mut s, limit, at_junction) in postings {
        if !at_junction {
            while let Some(b) = blockers.iter().find(|&&b| (b - s).abs() < SIGN_CLEARANCE_M) {
                s = b + SIGN_CLEARANCE_M;
            }
        }
        if placed
            .last()
            .is_some_and(|&(last, _)| s < last + 2.0 * SIGN_CLEARANCE_M)
        {
            placed.pop();
        }
        if s < road.length() {
            placed.push((s, limit));
        }
    }
    placed
        .into_iter()
        .enumerate()
        .map(|(k, (s, limit_mps))| {
            let (pole, heading) = road.offset_point(s, SIGN_D_M);
            SpeedSign {
                s,
                limit_mps,
                pole,
                heading,
                id: first_id + k as u32,
            }
        })
        .collect()
}

/// Sets the cycle of a share of the lights (in arc length order) so that
/// each turns amber when the ego's front is its drawn distance from the
/// stop line, and moves the walks of its crossing with its red phase. The
/// ego is timed by the expert among the road users and the lights before
/// (a walk moved later may delay it near the light); a light it never
/// comes that close to keeps its cycle.
fn time_onsets(
    onsets: LightOnsets,
    world: &mut ExpertWorld,
    profile: &SpeedProfile,
    s0: f32,
    frames: usize,
) {
    let LightOnsets { config, rng } = onsets;
    if config.onset_share <= 0.0 {
        return;
    }
    let [near, far] = config.onset_distance_m;
    for k in 0..world.lights.len() {
        if !rng.random_bool(config.onset_share) {
            continue;
        }
        let distance = rng.random_range(near..far);
        let mut before = world.clone();
        before.lights.truncate(k);
        let drive = expert::drive(profile, &before, &DriverStyle::default(), s0, true, frames);
        let light = &mut world.lights[k];
        let at = light.s - distance - EGO_FRONT_M;
        // A light the ego starts nearer to than that keeps its cycle too.
        let Some(frame) = drive.s.iter().position(|&s| s >= at).filter(|&f| f > 0) else {
            continue;
        };
        let cycle = &mut light.cycle;
        let period = cycle.green_s + cycle.amber_s + cycle.red_s;
        // Amber from half a frame before, clear of the phase's boundary.
        let offset =
            (cycle.green_s + FRAME_DT_S / 2.0 - frame as f32 * FRAME_DT_S).rem_euclid(period);
        // The new cycle shows at t what the old one showed at t + shift;
        // the walks move by the shift's nearest equivalent.
        let shift = (offset - cycle.offset_s + period / 2.0).rem_euclid(period) - period / 2.0;
        cycle.offset_s = offset;
        let line = light.s;
        let crossing = world
            .crossings
            .iter()
            .position(|c| (line + CROSSING_STOP_M - c.s).abs() < 0.5);
        for walker in &mut world.walkers {
            if Some(walker.crossing) == crossing {
                walker.t0 -= shift;
            }
        }
    }
}

/// A seeded signal plan.
fn cycle(rng: &mut dyn RngCore) -> LightCycle {
    LightCycle {
        green_s: rng.random_range(8.0..20.0),
        amber_s: 3.0,
        red_s: rng.random_range(8.0..18.0),
        offset_s: rng.random_range(0.0..40.0),
    }
}

/// The first time at or after `t` when `cycle` is red.
fn next_red(cycle: &LightCycle, t: f32) -> f32 {
    let mut at = t;
    while cycle.state(at) != LightState::Red {
        at += 0.25;
    }
    at + 0.5
}

impl SpeedSign {
    /// The colour of the face that posts `limit_mps`.
    pub fn face(limit_mps: f32) -> Rgb {
        let k = SPEED_LIMITS_MPS
            .iter()
            .position(|&l| l == limit_mps)
            .expect("a limit of SPEED_LIMITS_MPS");
        SPEED_SIGN_FACES[k]
    }

    /// The pole, the plate's dark rim and its coloured face.
    pub fn fixture(&self) -> Vec<Primitive> {
        let towards_ego = V3::new(-self.heading.cos(), -self.heading.sin(), 0.0);
        let plate = self.pole + V3::new(0.0, 0.0, SIGN_PLATE_Z_M);
        let part = |shape, colour| Primitive {
            shape,
            material: Material::SignFace { colour },
            object: self.id,
        };
        vec![
            Primitive {
                shape: Shape::Cylinder {
                    x: self.pole.x,
                    y: self.pole.y,
                    radius: 0.05,
                    z0: self.pole.z - 0.2,
                    z1: plate.z,
                },
                material: Material::Metal,
                object: self.id,
            },
            part(
                Shape::yaw_box(
                    plate,
                    V3::new(0.02, SIGN_PLATE_HALF_M, SIGN_PLATE_HALF_M),
                    self.heading,
                ),
                [0.08, 0.08, 0.08],
            ),
            part(
                Shape::yaw_box(
                    plate + towards_ego * 0.03,
                    V3::new(0.015, SIGN_FACE_HALF_M, SIGN_FACE_HALF_M),
                    self.heading,
                ),
                Self::face(self.limit_mps),
            ),
        ]
    }
}

impl Signal {
    /// The pole, the mast arm and the heads' housings: what the LiDAR sees.
    pub fn fixture(&self) -> Vec<Primitive> {
        let top = self.heads[1].z + 0.4;
        let arm_end = V3::new(self.heads[1].x, self.heads[1].y, top);
        let arm_start = V3::new(self.pole.x, self.pole.y, top);
        let arm_centre = (arm_start + arm_end) * 0.5;
        let arm_yaw = (arm_end.y - arm_start.y).atan2(arm_end.x - arm_start.x);
        let mut parts = vec![
            Primitive {
                shape: Shape::Cylinder {
                    x: self.pole.x,
                    y: self.pole.y,
                    radius: 0.1,
                    z0: self.pole.z,
                    z1: top + 0.1,
                },
                material: Material::Metal,
                object: self.id,
            },
            Primitive {
                shape: Shape::yaw_box(
                    arm_centre,
                    V3::new((arm_end - arm_start).norm() / 2.0, 0.06, 0.06),
                    arm_yaw,
                ),
                material: Material::Metal,
                object: self.id,
            },
        ];
        let back = V3::new(self.heading.cos(), self.heading.sin(), 0.0);
        parts.extend(self.heads.iter().map(|&head| Primitive {
            shape: Shape::yaw_box(
                head + back * 0.12,
                V3::new(0.15, 0.36, 1.5 * LAMP_SPACING_M + 0.05),
                self.heading,
            ),
            material: Material::SignalHousing,
            object: self.id,
        }));
        parts
    }

    /// The lamps at time `t`, the lit ones glowing: what the camera reads
    /// the state from.
    pub fn lamps(&self, t: f32) -> Vec<Primitive> {
        let state = self.cycle.state(t);
        let front = V3::new(self.heading.cos(), self.heading.sin(), 0.0) * -0.05;
        self.heads
            .iter()
            .flat_map(|&head| {
                [
                    (LightState::Red, LAMP_SPACING_M),
                    (LightState::Amber, 0.0),
                    (LightState::Green, -LAMP_SPACING_M),
                ]
                .map(|(lamp, dz)| Primitive {
                    shape: Shape::Sphere {
                        center: head + front + V3::new(0.0, 0.0, dz),
                        radius: LAMP_RADIUS_M,
                    },
                    material: Material::SignalLamp {
                        colour: lamp,
                        lit: lamp == state,
                    },
                    object: self.id,
                })
            })
            .collect()
    }
}
