//! Closed-loop driving (`fusenav drive`): a policy drives a route of the
//! generated world at 10 Hz. Each step the world (agents, lights) is taken at
//! the step's time, the policy plans from the ego's *own* pose (a network
//! sees the camera and LiDAR rendered from there), a PID controller turns
//! the plan into steering and acceleration ([`controller`]) and a kinematic
//! bicycle moves the ego ([`vehicle`]). Infractions are detected from the
//! world's state ([`infractions`]) and the route is scored as the CARLA
//! leaderboard scores one: route completion x the product of the
//! infractions' penalties.
//!
//! The other agents follow their own plans, made around the expert's drive:
//! they do not react to this ego. A car behind that drives into an ego
//! slower than the expert is not counted against the ego (see
//! [`collision_is_ours`]).

pub mod controller;
pub mod creep;
pub mod infractions;
pub mod policy;
pub mod record;
pub mod vehicle;
pub mod video;

use std::collections::HashSet;

use fusenav_core::nav::{Waypoints, GOAL_DISTANCE_M};
use fusenav_core::Pose;
use fusenav_kitti::sidecar::LightState;
use fusenav_synth::expert::{EGO_FRONT_M, FRAME_DT_S};
use fusenav_synth::objects::{ego_box, UprightBox};
use fusenav_synth::road::{Road, Zone};
use fusenav_synth::scene::FrameScene;
use fusenav_synth::trajectory::velo_pose_on_ground;
use fusenav_synth::SequenceRenderer;
use serde::Serialize;

use controller::{Controller, PlanReading};
use infractions::{penalty, Contact, Event, Infraction};
use policy::{DrivingPolicy, Expert, Plan, StepContext};
use vehicle::{Bicycle, Controls};

/// Further than this off the route's centre line, the route ends.
pub const DEVIATION_LIMIT_M: f32 = 6.0;
/// A route is complete within this of its end (where the expert stopped
/// at a last red light, say).
pub const END_TOLERANCE_M: f32 = 1.0;
/// Less than this progress in [`BLOCKED_S`], the route ends.
pub const BLOCKED_PROGRESS_M: f32 = 0.5;
pub const BLOCKED_S: f32 = 30.0;

#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    #[error("route {route}: {message}")]
    Route { route: String, message: String },
    #[error("the policy failed: {0}")]
    Policy(String),
}

/// How one step went, for the logs and pictures.
#[derive(Clone, Debug, Serialize)]
pub struct StepRecord {
    pub step: usize,
    pub time_s: f32,
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
    pub speed_m_s: f32,
    /// Arc length along the route and offset from its centre line (left +).
    pub route_s: f32,
    pub route_d: f32,
    pub controls: Controls,
    /// The policy's plan (ego frame) and how the controller read it.
    pub waypoints: Waypoints,
    pub plan: PlanReading,
    pub fusion_weights: Option<[f32; 2]>,
    /// The plan was a creep ([`creep`]), not the policy's own.
    pub creeping: bool,
    pub off_road: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RouteEnd {
    Completed,
    RouteDeviation,
    Blocked,
    Timeout,
}

#[derive(Clone, Debug, Serialize)]
pub struct RouteResult {
    pub route: String,
    pub policy: String,
    pub length_m: f32,
    pub driven_m: f32,
    /// Per cent of the route's length covered.
    pub completion: f64,
    /// The product of the infractions' penalties.
    pub penalty: f64,
    /// completion x penalty, per cent.
    pub driving_score: f64,
    pub end: RouteEnd,
    pub events: Vec<Event>,
    /// Metres driven with the ego's centre off the carriageway.
    pub off_road_m: f32,
    /// Seconds the policy was made to creep ([`creep`]).
    pub creep_s: f32,
    /// The mean and the largest distance of the ego's centre from the
    /// route's line over the steps the policy drove: lane keeping.
    pub mean_offset_m: f32,
    pub max_offset_m: f32,
    pub steps: usize,
    /// The route's time against the expert's to the same end: above 1 a
    /// slower drive (the leaderboard's score does not charge it below the
    /// time limit).
    pub time_ratio: f32,
    /// Wall-clock seconds the route took to drive.
    pub seconds: f64,
    #[serde(skip)]
    pub records: Vec<StepRecord>,
    /// The ego's Velodyne pose at each step.
    #[serde(skip)]
    pub poses: Vec<Pose>,
}

/// Where the ego is along the route's road.
fn project(road: &Road, x: f32, y: f32, near_s: f32) -> (f32, f32) {
    // The route's vertices within 30 m of the last projection; the route
    // may cross itself further away.
    let lo = road
        .s
        .partition_point(|&s| s < near_s - 30.0)
        .saturating_sub(1);
    let hi = road
        .s
        .partition_point(|&s| s <= near_s + 30.0)
        .min(road.s.len() - 1);
    let mut best = (f32::INFINITY, near_s, 0.0);
    for k in lo..hi.max(lo + 1) {
        let (a, b) = (road.points[k], road.points[k + 1]);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len2 = (dx * dx + dy * dy).max(1e-9);
        let f = (((x - a.x) * dx + (y - a.y) * dy) / len2).clamp(0.0, 1.0);
        let (px, py) = (a.x + f * dx, a.y + f * dy);
        let dist2 = (x - px).powi(2) + (y - py).powi(2);
        if dist2 < best.0 {
            let side = dx * (y - a.y) - dy * (x - a.x);
            let d = dist2.sqrt() * side.signum();
            best = (dist2, road.s[k] + f * (road.s[k + 1] - road.s[k]), d);
        }
    }
    (best.1, best.2)
}

/// A collision counts against the ego unless the other one drove into it
/// from behind (the agents do not react to the ego; see the crate's docs).
pub fn collision_is_ours(ego: &UprightBox, other: &UprightBox) -> bool {
    in_ego_frame(ego, other)[0] > -ego.half.x
}

/// `other`'s centre in `ego`'s frame (x forward, y left).
fn in_ego_frame(ego: &UprightBox, other: &UprightBox) -> [f32; 2] {
    let (c, s) = (ego.yaw.cos(), ego.yaw.sin());
    let (dx, dy) = (other.center.x - ego.center.x, other.center.y - ego.center.y);
    [dx * c + dy * s, dy * c - dx * s]
}

/// The steps the expert drives before the policy takes over: the policy
/// sees every frame from the first, so that its temporal state and its
/// motion history hold the last 0.9 s when it takes the wheel, as nuPlan's
/// planners get the logged past of the ego.
pub const TAKEOVER_STEPS: usize = fusenav_core::nav::MOTIONS + 1;

/// What a drive may change of the route's rules.
#[derive(Clone, Copy, Debug)]
pub struct DriveOptions {
    /// The route's time limit (default: twice the expert's time plus 20 s).
    pub time_limit_s: Option<f32>,
    /// The steps the expert drives first ([`TAKEOVER_STEPS`]).
    pub takeover_steps: usize,
}

impl Default for DriveOptions {
    fn default() -> Self {
        Self {
            time_limit_s: None,
            takeover_steps: TAKEOVER_STEPS,
        }
    }
}

/// Drives `world`'s route with `policy`.
pub fn drive(
    world: &SequenceRenderer,
    policy: &mut dyn DrivingPolicy,
    options: DriveOptions,
) -> Result<RouteResult, DriveError> {
    let started = std::time::Instant::now();
    let route_name = world.sequence.id.clone();
    let error = |message: &str| DriveError::Route {
        route: route_name.clone(),
        message: message.into(),
    };
    let road = world
        .world
        .roads
        .roads
        .first()
        .ok_or_else(|| error("the world has no road"))?;
    let ego_s = &world.trajectory.ego_s;
    if ego_s.len() < 2 {
        return Err(error("the route has fewer than two frames"));
    }
    let (start_s, end_s) = (ego_s[0], ego_s[ego_s.len() - 1]);
    let length = end_s - start_s;
    let lights = world
        .expert_knowledge
        .as_ref()
        .map_or(&[][..], |k| &k.world.lights[..]);
    let expert_duration = ego_s.len() as f32 * FRAME_DT_S;
    let expert_steps_to_end = ego_s
        .iter()
        .position(|&s| s >= end_s - END_TOLERANCE_M)
        .unwrap_or(ego_s.len())
        .max(1);
    let time_limit = options.time_limit_s.unwrap_or(2.0 * expert_duration + 20.0);
    let (p0, yaw0) = road.sample(start_s);
    let mut car = Bicycle::new(p0.x, p0.y, yaw0, (ego_s[1] - ego_s[0]) / FRAME_DT_S);
    let mut controller = Controller::default();
    let parked: Vec<UprightBox> = world.world.parked.iter().map(|p| p.upright_box()).collect();
    let mut touching: HashSet<u32> = HashSet::new();
    let mut events = Vec::new();
    let mut records = Vec::new();
    let mut poses = Vec::new();
    let (mut s, mut d) = (start_s, 0.0f32);
    let mut best_s = start_s;
    let mut progress_mark = (0.0f32, start_s);
    let mut off_road_m = 0.0;
    let mut last_yaw = car.yaw;
    let mut last_speed = car.speed_m_s;
    let mut step = 0usize;
    let end = loop {
        let time_s = step as f32 * FRAME_DT_S;
        let (z, gradient) = world.world.roads.height(car.x, car.y);
        let slope = gradient[0] * car.yaw.cos() + gradient[1] * car.yaw.sin();
        let pose = velo_pose_on_ground(
            fusenav_synth::geometry::V3::new(car.x, car.y, z),
            car.yaw,
            slope,
        );
        let scene = FrameScene::at(&world.world, time_s);
        let event = move |kind, contact: Option<(u32, Contact)>| Event {
            kind,
            step,
            time_s,
            route_m: s - start_s,
            object: contact.map(|(id, _)| id),
            contact: contact.map(|(_, c)| c),
            speed_m_s: car.speed_m_s,
            red_for_s: None,
        };
        // Collisions: a new contact with an object is one event.
        let ego = ego_box(&pose);
        let mut now_touching = HashSet::new();
        for (other, kind, class) in parked
            .iter()
            .map(|b| (*b, Infraction::CollisionStatic, "static"))
            .chain(scene.agents.iter().map(|a| {
                (
                    UprightBox::agent(a),
                    Infraction::collision_with(a.class),
                    a.class.name(),
                )
            }))
        {
            if ego.overlaps(&other) && collision_is_ours(&ego, &other) {
                now_touching.insert(other.id);
                if !touching.contains(&other.id) {
                    let at = in_ego_frame(&ego, &other);
                    events.push(event(kind, Some((other.id, Contact { class, at }))));
                }
            }
        }
        touching = now_touching;
        let off_road = world
            .world
            .roads
            .query(car.x, car.y)
            .is_none_or(|q| q.zone != Zone::Asphalt);
        // The plan and the controls.
        let goal_point = road.sample(s + GOAL_DISTANCE_M).0;
        let local = pose.inverse_transform_point(&nalgebra::Point3::new(
            f64::from(goal_point.x),
            f64::from(goal_point.y),
            pose.translation.z,
        ));
        let yaw_rate = (car.yaw - last_yaw) / FRAME_DT_S;
        last_yaw = car.yaw;
        let accel = (car.speed_m_s - last_speed) / FRAME_DT_S;
        last_speed = car.speed_m_s;
        let context = StepContext {
            step,
            time_s,
            pose,
            speed_m_s: car.speed_m_s,
            accel_m_s2: if step == 0 { 0.0 } else { accel },
            yaw_rate_rad_s: if step == 0 { 0.0 } else { yaw_rate },
            route_s: s,
            route_d: d,
            goal: [local.x as f32, local.y as f32],
            world,
            scene: &scene,
            sensors: std::cell::OnceCell::new(),
        };
        let own = policy.plan(&context)?;
        let plan = if step < options.takeover_steps {
            Plan {
                fusion_weights: own.fusion_weights,
                ..Expert.plan(&context)?
            }
        } else {
            own
        };
        let (controls, reading) = controller.step(&plan.waypoints, car.speed_m_s, FRAME_DT_S);
        records.push(StepRecord {
            step,
            time_s,
            x: car.x,
            y: car.y,
            yaw: car.yaw,
            speed_m_s: car.speed_m_s,
            route_s: s - start_s,
            route_d: d,
            controls,
            waypoints: plan.waypoints,
            plan: reading,
            fusion_weights: plan.fusion_weights,
            creeping: plan.creeping,
            off_road,
        });
        poses.push(pose);
        // The move, and what it crossed.
        let (x0, y0) = (car.x, car.y);
        car.step(controls, FRAME_DT_S);
        let moved = ((car.x - x0).powi(2) + (car.y - y0).powi(2)).sqrt();
        if off_road {
            off_road_m += moved;
        }
        let front_before = s + EGO_FRONT_M;
        (s, d) = project(road, car.x, car.y, s);
        let front_after = s + EGO_FRONT_M;
        let next_time = time_s + FRAME_DT_S;
        for light in lights {
            let (state, age) = light.cycle.state_and_age(next_time);
            if front_before < light.s && light.s <= front_after && state == LightState::Red {
                events.push(Event {
                    red_for_s: Some(age),
                    ..event(Infraction::RedLight, None)
                });
            }
        }
        best_s = best_s.max(s);
        step += 1;
        if best_s >= end_s - END_TOLERANCE_M {
            break RouteEnd::Completed;
        }
        if d.abs() > DEVIATION_LIMIT_M {
            events.push(event(Infraction::RouteDeviation, None));
            break RouteEnd::RouteDeviation;
        }
        if best_s - progress_mark.1 >= BLOCKED_PROGRESS_M {
            progress_mark = (next_time, best_s);
        } else if next_time - progress_mark.0 > BLOCKED_S {
            events.push(event(Infraction::Blocked, None));
            break RouteEnd::Blocked;
        }
        if next_time >= time_limit {
            events.push(event(Infraction::Timeout, None));
            break RouteEnd::Timeout;
        }
    };
    let covered = if end == RouteEnd::Completed {
        length
    } else {
        best_s - start_s
    };
    let completion = (100.0 * f64::from(covered / length.max(1e-3))).clamp(0.0, 100.0);
    let penalty = penalty(&events);
    let offsets: Vec<f32> = records
        .iter()
        .skip(options.takeover_steps)
        .map(|r| r.route_d.abs())
        .collect();
    Ok(RouteResult {
        route: route_name,
        policy: policy.name(),
        length_m: length,
        driven_m: best_s - start_s,
        completion,
        penalty,
        driving_score: completion * penalty,
        end,
        events,
        off_road_m,
        creep_s: records.iter().filter(|r| r.creeping).count() as f32 * FRAME_DT_S,
        mean_offset_m: offsets.iter().sum::<f32>() / offsets.len().max(1) as f32,
        max_offset_m: offsets.iter().copied().fold(0.0, f32::max),
        steps: step,
        time_ratio: step as f32 / expert_steps_to_end as f32,
        seconds: started.elapsed().as_secs_f64(),
        records,
        poses,
    })
}

fn median(mut values: Vec<f64>) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    if values.len() % 2 == 1 {
        values[mid]
    } else {
        (values[mid - 1] + values[mid]) / 2.0
    }
}

/// Scores over routes, as the leaderboard reports them.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub policy: String,
    pub routes: usize,
    pub driving_score: f64,
    pub completion: f64,
    pub penalty: f64,
    pub km: f64,
    /// Events per km driven, by infraction.
    pub per_km: Vec<(String, f64)>,
    /// Seconds of creeping over all routes.
    pub creep_s: f64,
    /// The median over routes of [`RouteResult::time_ratio`].
    pub time_ratio: f64,
    /// The mean over routes of [`RouteResult::mean_offset_m`].
    pub mean_offset_m: f64,
    pub steps_per_s: f64,
}

pub fn summarise(results: &[RouteResult]) -> Summary {
    let n = results.len().max(1) as f64;
    let mean = |f: &dyn Fn(&RouteResult) -> f64| results.iter().map(f).sum::<f64>() / n;
    let km = results.iter().map(|r| f64::from(r.driven_m)).sum::<f64>() / 1000.0;
    let per_km = Infraction::ALL
        .iter()
        .map(|&kind| {
            let count = results
                .iter()
                .flat_map(|r| &r.events)
                .filter(|e| e.kind == kind)
                .count();
            (kind.name().to_string(), count as f64 / km.max(1e-6))
        })
        .collect();
    let steps: usize = results.iter().map(|r| r.steps).sum();
    let seconds: f64 = results.iter().map(|r| r.seconds).sum();
    Summary {
        policy: results
            .first()
            .map_or_else(String::new, |r| r.policy.clone()),
        routes: results.len(),
        driving_score: mean(&|r| r.driving_score),
        completion: mean(&|r| r.completion),
        penalty: mean(&|r| r.penalty),
        km,
        per_km,
        creep_s: results.iter().map(|r| f64::from(r.creep_s)).sum(),
        time_ratio: median(results.iter().map(|r| f64::from(r.time_ratio)).collect()),
        mean_offset_m: mean(&|r| f64::from(r.mean_offset_m)),
        steps_per_s: steps as f64 / seconds.max(1e-9),
    }
}
