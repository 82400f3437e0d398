//! The expert driver: times the ego along its route at 10 Hz from
//! privileged state, as TransFuser's autopilot does, so that every change
//! of speed has a cause the sensors can see. Its speed comes from the road
//! (a speed limit per stretch, at most [`DriverStyle::lateral_accel`] in
//! curves), from the vehicles ahead (the intelligent driver model, IDM),
//! from traffic lights (it stops at the stop line for red, and for amber
//! it can stop for), from pedestrians on crossings (it yields) and from
//! parked cars that stick out into its lane (it creeps past), with bounded
//! acceleration and jerk. The vehicles ahead drive by the same
//! rules, so they queue at red lights and move off on green.
//!
//! Everything here is one-dimensional, along the ego road's arc length `s`;
//! the caller turns arc lengths into poses and shapes.

use fusenav_core::driving::Ahead;
pub use fusenav_core::driving::DriverStyle;
use fusenav_kitti::sidecar::{
    DriveReason, ExpertRecord, LightState, EXPERT_LOOKAHEAD_M, ROAD_AHEAD_SAMPLES,
    ROAD_AHEAD_STEP_M,
};

use crate::objects::EGO_HALF_EXTENTS;
use crate::road::PROFILE;

/// The frame period of the generated sequences.
pub const FRAME_DT_S: f32 = 0.1;
/// Simulation steps per frame.
const SUBSTEPS: usize = 4;
/// Length of the vehicles ahead (the generator's car).
pub const VEHICLE_LENGTH_M: f32 = 4.3;
/// From the ego's arc length (its Velodyne) to its front bumper.
pub const EGO_FRONT_M: f32 = 2.7;
/// Going on at amber, the expert plans to reach the line this long before
/// red: a frame, and the lag of a controller that follows its plan
/// (closed loop, `fusenav drive --model expert` crossed 0.3 s into red
/// without it).
const AMBER_CLEAR_MARGIN_S: f32 = 0.5;
/// From a crossing's centre line to its stop line.
pub const CROSSING_STOP_M: f32 = 3.5;
/// Half the length of a zebra crossing along the road.
pub const CROSSING_HALF_M: f32 = 2.0;

/// The speed the road allows at each arc length: the stretch's limit, at
/// most `sqrt(lateral_accel / curvature)` in curves, and reachable from
/// what follows at the comfortable deceleration (so that the driver slows
/// before a curve, not in it).
#[derive(Clone, Debug)]
pub struct SpeedProfile {
    step_m: f32,
    /// The stretch's speed limit.
    limit: Vec<f32>,
    /// The limits alone with braking ahead: below `limit` where a lower
    /// one follows.
    posted: Vec<f32>,
    /// The speed allowed, curves and braking ahead included.
    allowed: Vec<f32>,
    /// The same without the obstacles.
    unobstructed: Vec<f32>,
}

/// Lowers `speeds` (one every `step_m`) to what the driver can brake to
/// from each at its planned deceleration, so that it slows before a curve
/// or an obstacle, not at it.
fn brake_ahead(speeds: &mut [f32], step_m: f32, style: &DriverStyle) {
    // Planned below the comfortable deceleration: IDM lags a falling
    // desired speed.
    let planned_decel = 0.7 * style.comfort_decel;
    for i in (0..speeds.len().saturating_sub(1)).rev() {
        let reachable = (speeds[i + 1].powi(2) + 2.0 * planned_decel * step_m).sqrt();
        speeds[i] = speeds[i].min(reachable);
    }
}

impl SpeedProfile {
    /// From samples of the road's heading every `step_m` and the speed
    /// limit of each.
    pub fn new(step_m: f32, headings: &[f32], limits: &[f32], style: &DriverStyle) -> Self {
        // The curvature over a window of about 6 m either side.
        let window = ((6.0 / step_m) as usize).max(1);
        let n = headings.len();
        let curvature = |i: usize| {
            let (a, b) = (i.saturating_sub(window), (i + window).min(n - 1));
            let turn = headings[b] - headings[a];
            turn.sin().atan2(turn.cos()).abs() / ((b - a).max(1) as f32 * step_m)
        };
        let mut allowed: Vec<f32> = (0..n)
            .map(|i| limits[i].min((style.lateral_accel / curvature(i).max(1e-6)).sqrt()))
            .collect();
        brake_ahead(&mut allowed, step_m, style);
        let mut posted = limits.to_vec();
        brake_ahead(&mut posted, step_m, style);
        Self {
            step_m,
            limit: limits.to_vec(),
            posted,
            unobstructed: allowed.clone(),
            allowed,
        }
    }

    /// The same road with obstacles that narrow the lane: each a stretch of
    /// arc lengths the driver passes at no more than `passing_speed`.
    pub fn with_obstacles(
        mut self,
        stretches: &[(f32, f32)],
        passing_speed: f32,
        style: &DriverStyle,
    ) -> Self {
        for (i, speed) in self.allowed.iter_mut().enumerate() {
            let s = i as f32 * self.step_m;
            if stretches.iter().any(|&(from, to)| (from..=to).contains(&s)) {
                *speed = speed.min(passing_speed);
            }
        }
        brake_ahead(&mut self.allowed, self.step_m, style);
        self
    }

    /// Whether an obstacle, not the road, sets the speed allowed at `s`.
    pub fn obstructed(&self, s: f32) -> bool {
        let i = self.index(s);
        self.allowed[i] < self.unobstructed[i] - 0.5
    }

    fn index(&self, s: f32) -> usize {
        ((s / self.step_m).max(0.0) as usize).min(self.allowed.len() - 1)
    }

    pub fn allowed(&self, s: f32) -> f32 {
        self.allowed[self.index(s)]
    }

    pub fn limit(&self, s: f32) -> f32 {
        self.limit[self.index(s)]
    }

    /// Whether a lower limit ahead, not a curve, holds the road's speed
    /// below the limit at `s`.
    pub fn slowing_for_limit(&self, s: f32) -> bool {
        let i = self.index(s);
        self.posted[i] < self.limit[i] - 0.5 && self.posted[i] <= self.unobstructed[i] + 0.25
    }

    /// The end of the road.
    pub fn length(&self) -> f32 {
        self.allowed.len() as f32 * self.step_m
    }
}

/// A fixed-time signal plan: green, amber, red, repeating from `offset_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightCycle {
    pub green_s: f32,
    pub amber_s: f32,
    pub red_s: f32,
    pub offset_s: f32,
}

impl LightCycle {
    pub fn state(&self, t: f32) -> LightState {
        self.state_and_age(t).0
    }

    /// The state at `t` and how long it has shown then.
    pub fn state_and_age(&self, t: f32) -> (LightState, f32) {
        let period = self.green_s + self.amber_s + self.red_s;
        let phase = (t + self.offset_s).rem_euclid(period);
        if phase < self.green_s {
            (LightState::Green, phase)
        } else if phase < self.green_s + self.amber_s {
            (LightState::Amber, phase - self.green_s)
        } else {
            (LightState::Red, phase - self.green_s - self.amber_s)
        }
    }
}

/// A traffic light for the ego's direction; its stop line at arc length `s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrafficLight {
    pub s: f32,
    pub cycle: LightCycle,
}

/// A pedestrian crossing centred at arc length `s` (zebra-striped or not).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    pub s: f32,
    pub zebra: bool,
}

/// Someone walking across the road at a crossing, from lateral offset `d0`
/// to `d1`, starting at `t0`, `along_m` from the crossing's centre line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Walker {
    pub crossing: usize,
    pub along_m: f32,
    pub t0: f32,
    pub speed: f32,
    pub d0: f32,
    pub d1: f32,
}

impl Walker {
    /// The time span of the walk.
    pub fn walking(&self) -> (f32, f32) {
        (self.t0, self.t0 + (self.d1 - self.d0).abs() / self.speed)
    }

    /// Lateral offset at time `t`, while walking.
    pub fn offset(&self, t: f32) -> Option<f32> {
        let walked = (t - self.t0) * self.speed;
        let span = (self.d1 - self.d0).abs();
        (0.0..=span)
            .contains(&walked)
            .then(|| self.d0 + (self.d1 - self.d0).signum() * walked)
    }

    /// On the carriageway (with a margin) now or within `lead_s` seconds:
    /// a driver does not start across a crossing someone is stepping onto.
    fn in_the_way(&self, t: f32, lead_s: f32) -> bool {
        let margin = 0.8;
        let on_road =
            |d: f32| (PROFILE.right_edge - margin..=PROFILE.left_edge + margin).contains(&d);
        [t, t + lead_s]
            .iter()
            .any(|&t| self.offset(t).is_some_and(on_road))
    }
}

/// A vehicle that enters the ego lane ahead of the ego at `enter_t` (at
/// `enter_ahead_m` in front of it), drives by the expert's rules at up to
/// `speed_factor` times the road's speed, and turns off at `exit_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vehicle {
    pub enter_t: f32,
    pub enter_ahead_m: f32,
    pub speed_factor: f32,
    pub exit_s: f32,
}

/// What the expert knows of the world.
#[derive(Clone, Debug, Default)]
pub struct ExpertWorld {
    pub lights: Vec<TrafficLight>,
    /// The speed limit signs: (arc length, posted limit).
    pub speed_signs: Vec<(f32, f32)>,
    pub crossings: Vec<Crossing>,
    pub walkers: Vec<Walker>,
    pub vehicles: Vec<Vehicle>,
}

/// The expert's drive: the ego's arc length and its labels at each frame,
/// and the track of every vehicle that drove ahead of it.
#[derive(Clone, Debug)]
pub struct ExpertDrive {
    pub s: Vec<f32>,
    pub records: Vec<ExpertRecord>,
    /// `(time, arc length)` at every frame a vehicle was on the road.
    pub vehicle_tracks: Vec<Vec<(f32, f32)>>,
}

#[derive(Clone, Copy, Debug)]
struct Mover {
    s: f32,
    v: f32,
    a: f32,
    /// Committed to pass the light at this stop line on amber.
    passing_amber: Option<f32>,
}

/// What stands ahead of a mover: the gap to it, its speed, and why.
#[derive(Clone, Copy, Debug)]
struct Obstacle {
    gap_m: f32,
    speed: f32,
    reason: DriveReason,
}

impl Obstacle {
    fn ahead(self) -> Ahead {
        Ahead {
            gap_m: self.gap_m,
            speed: self.speed,
        }
    }
}

impl ExpertWorld {
    /// The light or crossing that makes a mover with its front at `front`
    /// stop, at time `t`.
    fn stop_ahead(
        &self,
        front: f32,
        mover: &mut Mover,
        t: f32,
        style: &DriverStyle,
    ) -> Option<Obstacle> {
        let lights = self.lights.iter().filter_map(|light| {
            let gap = light.s - front;
            if !(0.0..EXPERT_LOOKAHEAD_M).contains(&gap) {
                return None;
            }
            let (state, age) = light.cycle.state_and_age(t);
            let stop = match state {
                LightState::Green => false,
                LightState::Red => mover.passing_amber != Some(light.s),
                LightState::Amber => {
                    // It goes on only where it can neither stop comfortably
                    // nor fail to clear the line before red at its speed,
                    // with a margin (else it brakes harder: a stop line is
                    // not run).
                    let can_stop = mover.v * mover.v <= 2.0 * style.comfort_decel * gap;
                    let can_clear =
                        gap <= mover.v * (light.cycle.amber_s - age - AMBER_CLEAR_MARGIN_S);
                    if !can_stop && can_clear && mover.passing_amber.is_none() {
                        mover.passing_amber = Some(light.s);
                    }
                    mover.passing_amber != Some(light.s)
                }
            };
            stop.then_some(Obstacle {
                gap_m: gap,
                speed: 0.0,
                reason: DriveReason::RedLight,
            })
        });
        let crossings = self
            .crossings
            .iter()
            .enumerate()
            .filter_map(|(i, crossing)| {
                let gap = crossing.s - CROSSING_STOP_M - front;
                if !(0.0..EXPERT_LOOKAHEAD_M).contains(&gap) {
                    return None;
                }
                // Time to reach the crossing at the current speed, and a second.
                let lead_s = (gap / mover.v.max(1.0)).min(4.0) + 1.0;
                self.walkers
                    .iter()
                    .any(|w| w.crossing == i && w.in_the_way(t, lead_s))
                    .then_some(Obstacle {
                        gap_m: gap,
                        speed: 0.0,
                        reason: DriveReason::Yielding,
                    })
            });
        lights
            .chain(crossings)
            .min_by(|a, b| a.gap_m.total_cmp(&b.gap_m))
    }

    /// The next speed sign ahead of `front` within the lookahead (the signs
    /// lie in order along the road), for the labels.
    fn speed_sign_ahead(&self, front: f32) -> Option<(f32, f32)> {
        self.speed_signs
            .iter()
            .map(|&(s, limit)| (limit, s - front))
            .find(|(_, gap)| (0.0..EXPERT_LOOKAHEAD_M).contains(gap))
    }

    /// The next light ahead of `front` within the lookahead, for the labels.
    fn light_ahead(&self, front: f32, t: f32) -> Option<(LightState, f32)> {
        self.lights
            .iter()
            .map(|l| (l, l.s - front))
            .filter(|(_, gap)| (0.0..EXPERT_LOOKAHEAD_M).contains(gap))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(l, gap)| (l.cycle.state(t), gap))
    }
}

/// Drives `frames` frames from arc length `s0`, at rest or at the road's
/// speed (`rolling`).
pub fn drive(
    profile: &SpeedProfile,
    world: &ExpertWorld,
    style: &DriverStyle,
    s0: f32,
    rolling: bool,
    frames: usize,
) -> ExpertDrive {
    let dt = FRAME_DT_S / SUBSTEPS as f32;
    let view = |front_offset_m| View {
        profile,
        world,
        style,
        front_offset_m,
    };
    let (ego_view, vehicle_view) = (view(EGO_FRONT_M), view(VEHICLE_LENGTH_M / 2.0));
    let start_speed = if rolling { profile.allowed(s0) } else { 0.0 };
    let mut ego = Mover {
        s: s0,
        v: start_speed,
        a: 0.0,
        passing_amber: None,
    };
    // Vehicles on the road (index into world.vehicles) and their tracks.
    let mut active: Vec<(usize, Mover)> = Vec::new();
    let mut tracks = vec![Vec::new(); world.vehicles.len()];
    let mut entered = vec![false; world.vehicles.len()];
    let mut s = Vec::with_capacity(frames);
    let mut records = Vec::with_capacity(frames);
    for frame in 0..frames {
        let t = frame as f32 * FRAME_DT_S;
        // Vehicles enter ahead of the ego, where the lane is free.
        for (i, vehicle) in world.vehicles.iter().enumerate() {
            if entered[i] || vehicle.enter_t > t {
                continue;
            }
            let at = ego.s + vehicle.enter_ahead_m;
            let free = active
                .iter()
                .all(|(_, m)| (m.s - at).abs() > VEHICLE_LENGTH_M + 10.0);
            if free && at < vehicle.exit_s {
                entered[i] = true;
                let v = profile.allowed(at) * vehicle.speed_factor;
                active.push((
                    i,
                    Mover {
                        s: at,
                        v: v.min(ego.v + 3.0),
                        a: 0.0,
                        passing_amber: None,
                    },
                ));
            }
        }
        active.retain(|(i, m)| m.s < world.vehicles[*i].exit_s && m.s < profile.length());
        active.sort_by(|a, b| b.1.s.total_cmp(&a.1.s));
        for (i, m) in &active {
            tracks[*i].push((t, m.s));
        }
        s.push(ego.s);
        records.push(record(&ego_view, &ego, &active, t));
        for step in 0..SUBSTEPS {
            let t = t + step as f32 * dt;
            // Front to back: each vehicle follows the one ahead of it.
            let mut leader: Option<Mover> = None;
            for (i, m) in active.iter_mut() {
                let desired = profile.allowed(m.s + m.v * style.anticipation_s)
                    * world.vehicles[*i].speed_factor;
                vehicle_view.advance(m, leader.as_ref(), desired, t, dt);
                leader = Some(*m);
            }
            let leader = leader.filter(|l| l.s > ego.s);
            let desired = profile.allowed(ego.s + ego.v * style.anticipation_s);
            ego_view.advance(&mut ego, leader.as_ref(), desired, t, dt);
        }
    }
    ExpertDrive {
        s,
        records,
        vehicle_tracks: tracks,
    }
}

/// A road user that the expert's own drive never met (the generator's
/// ambient agents), seen along the ego road where a replan starts: the
/// arc length of its back and its offset (left positive), their rates,
/// and its half width across the road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoadUser {
    pub back_s: f32,
    pub d: f32,
    pub v_s: f32,
    pub v_d: f32,
    pub half_width_m: f32,
    /// The ego's corridor across the road over the replan: from the
    /// route's line to the ego's own offset (it steers back).
    pub corridor: (f32, f32),
}

/// The room the expert keeps beside a road user it passes.
const PASSING_ROOM_M: f32 = 0.2;

impl RoadUser {
    /// As a mover ahead (no faster backwards than standing), `tau` seconds
    /// on at constant velocity, where it is in the ego's corridor.
    fn in_the_way(&self, tau: f32) -> Option<Mover> {
        let d = self.d + self.v_d * tau;
        let reach = EGO_HALF_EXTENTS.y + self.half_width_m + PASSING_ROOM_M;
        let (lo, hi) = self.corridor;
        (d > lo - reach && d < hi + reach).then(|| Mover {
            // A vehicle's centre, as the followed vehicles are placed.
            s: self.back_s + self.v_s * tau + VEHICLE_LENGTH_M / 2.0,
            v: self.v_s.max(0.0),
            a: 0.0,
            passing_amber: None,
        })
    }
}

/// What the expert knew of a route when it drove it: enough to plan again
/// from wherever another driver brought the ego (the labels of data that a
/// closed-loop driver records, as DAgger asks).
#[derive(Clone, Debug)]
pub struct ExpertKnowledge {
    pub profile: SpeedProfile,
    pub world: ExpertWorld,
    pub style: DriverStyle,
    /// [`ExpertDrive::vehicle_tracks`]: the vehicles ahead keep their plans
    /// whoever drives the ego.
    pub vehicle_tracks: Vec<Vec<(f32, f32)>>,
}

impl ExpertKnowledge {
    /// The expert's drive from the ego at arc length `s`, speed `v` and
    /// acceleration `a` at time `t0`: its arc length at each of the next
    /// `frames` frames, and its labels at `t0`. The vehicles ahead drive
    /// their tracks; the lights, crossings and the road are the route's;
    /// the `others` are followed (or waited for) while in the ego's way.
    pub fn replan(
        &self,
        t0: f32,
        s: f32,
        v: f32,
        a: f32,
        others: &[RoadUser],
        frames: usize,
    ) -> (Vec<f32>, ExpertRecord) {
        let view = View {
            profile: &self.profile,
            world: &self.world,
            style: &self.style,
            front_offset_m: EGO_FRONT_M,
        };
        let mut ego = Mover {
            s,
            v: v.max(0.0),
            a,
            passing_amber: None,
        };
        let ahead_at = |t: f32| {
            let mut movers = self.vehicles_at(t);
            movers.extend(
                others
                    .iter()
                    .filter_map(|o| o.in_the_way(t - t0))
                    .map(|m| (usize::MAX, m)),
            );
            movers.sort_by(|a, b| b.1.s.total_cmp(&a.1.s));
            movers
        };
        let labels = record(&view, &ego, &ahead_at(t0), t0);
        let dt = FRAME_DT_S / SUBSTEPS as f32;
        let mut path = Vec::with_capacity(frames);
        for frame in 0..frames {
            for step in 0..SUBSTEPS {
                let t = t0 + (frame * SUBSTEPS + step) as f32 * dt;
                let leader = ahead_at(t)
                    .into_iter()
                    .map(|(_, m)| m)
                    .rfind(|m| m.s > ego.s);
                let desired = self
                    .profile
                    .allowed(ego.s + ego.v * self.style.anticipation_s);
                view.advance(&mut ego, leader.as_ref(), desired, t, dt);
            }
            path.push(ego.s);
        }
        (path, labels)
    }

    /// The vehicles on the road at time `t`, front first, placed along
    /// their tracks (linear between frames).
    fn vehicles_at(&self, t: f32) -> Vec<(usize, Mover)> {
        let mut movers: Vec<(usize, Mover)> = self
            .vehicle_tracks
            .iter()
            .enumerate()
            .filter_map(|(i, track)| {
                let k = track.partition_point(|&(tk, _)| tk <= t + 1e-4);
                let (&(t0, s0), &(t1, s1)) = (track.get(k.checked_sub(1)?)?, track.get(k)?);
                let v = (s1 - s0) / (t1 - t0).max(1e-3);
                Some((
                    i,
                    Mover {
                        s: s0 + v * (t - t0).max(0.0),
                        v,
                        a: 0.0,
                        passing_amber: None,
                    },
                ))
            })
            .collect();
        movers.sort_by(|a, b| b.1.s.total_cmp(&a.1.s));
        movers
    }
}

/// What a mover sees: the world, the road, how it drives, and where its
/// front is.
struct View<'a> {
    profile: &'a SpeedProfile,
    world: &'a ExpertWorld,
    style: &'a DriverStyle,
    front_offset_m: f32,
}

impl View<'_> {
    /// The nearest of the vehicle ahead, the stops ahead of `m` and the end
    /// of the road.
    fn obstacle(&self, m: &mut Mover, leader: Option<&Mover>, t: f32) -> Option<Obstacle> {
        let front = m.s + self.front_offset_m;
        let lead = leader.map(|l| Obstacle {
            gap_m: l.s - VEHICLE_LENGTH_M / 2.0 - front,
            speed: l.v,
            reason: DriveReason::Following,
        });
        let stop = self.world.stop_ahead(front, m, t, self.style);
        if m.passing_amber.is_some_and(|line| front > line + 1.0) {
            m.passing_amber = None;
        }
        let end = Obstacle {
            gap_m: self.profile.length() - front,
            speed: 0.0,
            reason: DriveReason::Stopped,
        };
        lead.into_iter()
            .chain(stop)
            .chain((end.gap_m < EXPERT_LOOKAHEAD_M).then_some(end))
            .min_by(|a, b| a.gap_m.total_cmp(&b.gap_m))
    }

    /// One simulation step of `m` behind `leader`, towards `desired` speed.
    fn advance(&self, m: &mut Mover, leader: Option<&Mover>, desired: f32, t: f32, dt: f32) {
        let obstacle = self.obstacle(m, leader, t);
        // Going on at amber, it keeps its speed to the line.
        let desired = if m.passing_amber.is_some() {
            desired.max(m.v)
        } else {
            desired
        };
        let (wanted, _) = self.style.idm(m.v, desired, obstacle.map(Obstacle::ahead));
        m.a = self.style.bounded(m.a, wanted, dt);
        m.v = (m.v + m.a * dt).max(0.0);
        m.s = (m.s + m.v * dt).min(self.profile.length());
    }
}

/// The ego's labels at time `t`: its speed, the road's, the light and the
/// vehicle ahead, and the reason that shapes its acceleration most.
fn record(view: &View, ego: &Mover, active: &[(usize, Mover)], t: f32) -> ExpertRecord {
    let front = ego.s + EGO_FRONT_M;
    let leader = active.iter().rev().map(|(_, m)| m).find(|m| m.s > ego.s);
    let lead = leader
        .map(|l| (l.s - VEHICLE_LENGTH_M / 2.0 - front, l.v))
        .filter(|(gap, _)| *gap < EXPERT_LOOKAHEAD_M);
    let mut probe = *ego;
    let obstacle = view.obstacle(&mut probe, leader, t);
    let (profile, world) = (view.profile, view.world);
    let road_speed = profile.allowed(ego.s);
    let (_, interaction) = view
        .style
        .idm(ego.v, road_speed, obstacle.map(Obstacle::ahead));
    let reason = match obstacle {
        // The obstacle brakes the ego, or holds it.
        Some(o) if interaction > 0.15 || (ego.v < 0.5 && o.gap_m < 15.0) => o.reason,
        _ if profile.obstructed(ego.s) => DriveReason::Obstacle,
        _ if profile.slowing_for_limit(ego.s) => DriveReason::SpeedLimit,
        _ if road_speed < profile.limit(ego.s) - 0.5 => DriveReason::Curve,
        _ => DriveReason::Free,
    };
    let stop_m = obstacle
        .filter(|o| matches!(o.reason, DriveReason::RedLight | DriveReason::Yielding))
        .map(|o| o.gap_m);
    ExpertRecord {
        reason,
        speed_mps: ego.v,
        road_speed_mps: road_speed,
        road_speed_ahead_mps: (0..ROAD_AHEAD_SAMPLES)
            .map(|k| profile.allowed(ego.s + k as f32 * ROAD_AHEAD_STEP_M))
            .collect(),
        light: world.light_ahead(front, t),
        speed_sign: world.speed_sign_ahead(front),
        lead,
        stop_m,
        plan: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(length_m: f32, limit: f32) -> SpeedProfile {
        let n = (length_m / 0.5) as usize;
        SpeedProfile::new(0.5, &vec![0.0; n], &vec![limit; n], &DriverStyle::default())
    }

    fn speeds(drive: &ExpertDrive) -> Vec<f32> {
        drive
            .s
            .windows(2)
            .map(|w| (w[1] - w[0]) / FRAME_DT_S)
            .collect()
    }

    #[test]
    fn on_a_free_road_it_speeds_up_to_the_limit_smoothly() {
        let profile = straight(1000.0, 12.0);
        let style = DriverStyle::default();
        let drive = drive(&profile, &ExpertWorld::default(), &style, 0.0, false, 300);
        let v = speeds(&drive);
        assert!((v[v.len() - 1] - 12.0).abs() < 0.3, "{}", v[v.len() - 1]);
        for w in v.windows(2) {
            let accel = (w[1] - w[0]) / FRAME_DT_S;
            assert!(accel <= style.max_accel + 0.05 && accel > -0.05, "{accel}");
        }
        assert!(drive.records[250..]
            .iter()
            .all(|r| r.reason == DriveReason::Free));
    }

    #[test]
    fn it_slows_before_a_curve_not_in_it() {
        let style = DriverStyle::default();
        // 200 m straight, then a 20 m radius curve.
        let n = 1200;
        let headings: Vec<f32> = (0..n)
            .map(|i| {
                let s = i as f32 * 0.5;
                if s < 200.0 {
                    0.0
                } else {
                    (s - 200.0) / 20.0
                }
            })
            .collect();
        let profile = SpeedProfile::new(0.5, &headings, &vec![13.9; n], &style);
        let curve_speed = (style.lateral_accel * 20.0).sqrt();
        assert!((profile.allowed(300.0) - curve_speed).abs() < 0.3);
        assert!(profile.allowed(150.0) > 13.0);
        let drive = drive(&profile, &ExpertWorld::default(), &style, 0.0, true, 400);
        let v = speeds(&drive);
        // The lateral acceleration stays about the bound entering the curve
        // (whose curvature the profile sees smoothed over 12 m), and on it.
        let entering = drive.s.iter().position(|&s| s >= 205.0).unwrap();
        assert!(
            v[entering].powi(2) / 20.0 <= 3.0,
            "{} at the curve",
            v[entering]
        );
        let inside = drive.s.iter().position(|&s| s >= 220.0).unwrap();
        assert!(v[inside] <= curve_speed + 0.2, "{} in the curve", v[inside]);
        let slowing = drive.records[..entering]
            .iter()
            .filter(|r| r.reason == DriveReason::Curve)
            .count();
        assert!(slowing > 10, "{slowing} frames labelled curve before it");
    }

    #[test]
    fn it_slows_to_a_lower_limit_before_its_sign_and_says_why() {
        let style = DriverStyle::default();
        // 50 km/h, then 30 km/h from the sign at 300 m on a straight road.
        let limits: Vec<f32> = (0..1200)
            .map(|i| if i as f32 * 0.5 < 300.0 { 13.9 } else { 8.3 })
            .collect();
        let profile = SpeedProfile::new(0.5, &[0.0; 1200], &limits, &style);
        let world = ExpertWorld {
            speed_signs: vec![(300.0, 8.3)],
            ..ExpertWorld::default()
        };
        let drive = drive(&profile, &world, &style, 0.0, true, 400);
        let v = speeds(&drive);
        let at_sign = drive
            .s
            .iter()
            .position(|&s| s + EGO_FRONT_M >= 300.0)
            .unwrap();
        // IDM lags a falling desired speed by a little.
        assert!(v[at_sign] < 8.3 + 1.0, "{} m/s at the sign", v[at_sign]);
        let before = drive.s.iter().position(|&s| s >= 200.0).unwrap();
        assert!(v[before] > 13.0, "{} m/s 100 m before it", v[before]);
        let slowing: Vec<_> = drive.records[..at_sign]
            .iter()
            .filter(|r| r.reason == DriveReason::SpeedLimit)
            .collect();
        assert!(
            slowing.len() > 10,
            "{} frames slowing for the limit",
            slowing.len()
        );
        // Its sign is ahead on every one of them, posting the new limit.
        assert!(slowing.iter().all(|r| r
            .speed_sign
            .is_some_and(|(limit, gap)| limit == 8.3 && gap > 0.0)));
        assert!(drive.records[..at_sign]
            .iter()
            .all(|r| r.reason != DriveReason::Curve));
    }

    /// Amber from 2 s to 5 s, then red for 20 s.
    const AMBER_AT_2_S: LightCycle = LightCycle {
        green_s: 40.0,
        amber_s: 3.0,
        red_s: 20.0,
        offset_s: 38.0,
    };

    /// The expert rolling at `speed` on a straight road towards a light
    /// of [`AMBER_AT_2_S`] that turns amber with its front `gap` from the
    /// line: the drive, and the frame its front crosses the line, if it does.
    fn drive_into_amber(speed: f32, gap: f32) -> (ExpertDrive, Option<usize>) {
        let line = EGO_FRONT_M + speed * 2.0 + gap;
        let world = ExpertWorld {
            lights: vec![TrafficLight {
                s: line,
                cycle: AMBER_AT_2_S,
            }],
            ..ExpertWorld::default()
        };
        let profile = straight(1000.0, speed);
        let drive = drive(&profile, &world, &DriverStyle::default(), 0.0, true, 120);
        let crossed = drive.s.iter().position(|s| s + EGO_FRONT_M > line);
        (drive, crossed)
    }

    #[test]
    fn at_amber_it_goes_on_only_where_it_clears_the_line_before_red() {
        // At 13.9 m/s. 30 m: too near to stop comfortably, 2.2 s to the
        // line. 45 m: too near to stop comfortably and 3.2 s to the line,
        // so it brakes harder.
        for (gap, goes_on) in [(30.0, true), (45.0, false)] {
            let (_, crossed) = drive_into_amber(13.9, gap);
            if let Some(k) = crossed {
                let t = k as f32 * FRAME_DT_S;
                assert_ne!(
                    AMBER_AT_2_S.state(t),
                    LightState::Red,
                    "gap {gap}: crossed at {t} s"
                );
            }
            assert_eq!(
                crossed.is_some(),
                goes_on,
                "gap {gap}: crossed at {crossed:?}"
            );
        }
    }

    /// The dilemma zone: where the light turns amber too near to stop
    /// comfortably and too far to clear the line before red, the expert
    /// brakes as hard as it must (up to its maximum deceleration) and stops
    /// before the line; only where even that cannot stop it does it go on.
    #[test]
    fn at_amber_it_never_crosses_on_red_where_it_could_stop() {
        let max_decel = DriverStyle::default().max_decel;
        let mut runs = Vec::new();
        for speed in [8.0f32, 11.1, 13.9] {
            for gap in (4..=60).map(|g| g as f32) {
                let (drive, crossed) = drive_into_amber(speed, gap);
                let Some(k) = crossed else { continue };
                let t = k as f32 * FRAME_DT_S;
                let stoppable = speed * speed <= 2.0 * max_decel * gap;
                if AMBER_AT_2_S.state(t) == LightState::Red && stoppable {
                    let v = (drive.s[k] - drive.s[k - 1]) / FRAME_DT_S;
                    runs.push(format!(
                        "{speed} m/s, {gap} m: {:.1} s into red at {v:.1} m/s",
                        t - 5.0
                    ));
                }
            }
        }
        assert!(runs.is_empty(), "{runs:#?}");
    }

    #[test]
    fn it_stops_at_the_line_for_red_and_goes_on_green() {
        let style = DriverStyle::default();
        let profile = straight(1000.0, 12.0);
        let world = ExpertWorld {
            lights: vec![TrafficLight {
                s: 150.0,
                // Red from 5 s to 25 s.
                cycle: AMBER_AT_2_S,
            }],
            ..ExpertWorld::default()
        };
        assert_eq!(world.lights[0].cycle.state(1.0), LightState::Green);
        assert_eq!(world.lights[0].cycle.state(6.0), LightState::Red);
        let (state, age) = world.lights[0].cycle.state_and_age(6.5);
        assert!(
            state == LightState::Red && (age - 1.5).abs() < 1e-4,
            "{age}"
        );
        let (state, age) = world.lights[0].cycle.state_and_age(3.0);
        assert!(
            state == LightState::Amber && (age - 1.0).abs() < 1e-4,
            "{age}"
        );
        let drive = drive(&profile, &world, &style, 0.0, true, 400);
        let front: Vec<f32> = drive.s.iter().map(|s| s + EGO_FRONT_M).collect();
        // Standing at 20 s, behind the line and close to it.
        let at_red = front[200];
        assert!(
            (140.0..150.0).contains(&at_red),
            "front at {at_red} m at 20 s"
        );
        assert!(drive.records[200].speed_mps < 0.1);
        assert_eq!(drive.records[200].reason, DriveReason::RedLight);
        assert_eq!(drive.records[200].light.map(|l| l.0), Some(LightState::Red));
        // Never over the line while red.
        for (k, f) in front.iter().enumerate() {
            let t = k as f32 * FRAME_DT_S;
            if world.lights[0].cycle.state(t) == LightState::Red {
                assert!(*f < 150.0, "over the line at {t} s");
            }
        }
        // Moving on after green (25 s).
        assert!(front[340] > 160.0, "{}", front[340]);
    }

    #[test]
    fn it_yields_to_a_pedestrian_on_the_crossing() {
        let style = DriverStyle::default();
        let profile = straight(800.0, 12.0);
        let world = ExpertWorld {
            crossings: vec![Crossing {
                s: 120.0,
                zebra: true,
            }],
            walkers: vec![Walker {
                crossing: 0,
                along_m: 0.5,
                t0: 6.0,
                speed: 1.2,
                d0: PROFILE.right_edge - 1.5,
                d1: PROFILE.left_edge + 1.5,
            }],
            ..ExpertWorld::default()
        };
        let drive = drive(&profile, &world, &style, 0.0, true, 300);
        let walker = &world.walkers[0];
        for (k, s) in drive.s.iter().enumerate() {
            let t = k as f32 * FRAME_DT_S;
            let front = s + EGO_FRONT_M;
            if walker.in_the_way(t, 0.0) {
                assert!(
                    front < 120.0 - CROSSING_HALF_M,
                    "on the crossing at {t} s while the pedestrian is on the road"
                );
            }
        }
        assert!(drive
            .records
            .iter()
            .any(|r| r.reason == DriveReason::Yielding && r.speed_mps < 0.5));
    }

    #[test]
    fn vehicles_queue_at_a_red_light_and_the_ego_follows() {
        let style = DriverStyle::default();
        let (profile, world) = (straight(1500.0, 13.0), queue_world());
        let drive = drive(&profile, &world, &style, 0.0, true, 600);
        // The vehicles never overlap each other or the ego.
        for frame in 0..600 {
            let t = frame as f32 * FRAME_DT_S;
            let mut at: Vec<f32> = drive
                .vehicle_tracks
                .iter()
                .filter_map(|track| track.iter().find(|(tt, _)| (tt - t).abs() < 1e-3))
                .map(|(_, s)| *s)
                .collect();
            at.push(drive.s[frame]);
            at.sort_by(f32::total_cmp);
            for w in at.windows(2) {
                assert!(w[1] - w[0] > VEHICLE_LENGTH_M, "overlap at {t} s: {at:?}");
            }
        }
        let following = drive
            .records
            .iter()
            .filter(|r| r.reason == DriveReason::Following)
            .count();
        assert!(following > 50, "{following} frames following");
        // The ego stops in the queue, behind the vehicles, short of the line.
        let stopped: Vec<_> = drive
            .records
            .iter()
            .zip(&drive.s)
            .filter(|(r, _)| r.speed_mps < 0.1)
            .collect();
        assert!(!stopped.is_empty());
        assert!(stopped.iter().all(|(_, &s)| s + EGO_FRONT_M < 300.0));
    }

    /// A red light at 300 m, red from 13 s to 38 s, and three vehicles
    /// entering 60 m ahead of the ego, 2 s apart.
    fn queue_world() -> ExpertWorld {
        ExpertWorld {
            lights: vec![TrafficLight {
                s: 300.0,
                cycle: LightCycle {
                    green_s: 30.0,
                    amber_s: 3.0,
                    red_s: 25.0,
                    offset_s: 20.0,
                },
            }],
            vehicles: (0..3)
                .map(|k| Vehicle {
                    enter_t: k as f32 * 2.0,
                    enter_ahead_m: 60.0,
                    speed_factor: 0.9,
                    exit_s: 1400.0,
                })
                .collect(),
            ..ExpertWorld::default()
        }
    }

    fn knowledge(
        profile: SpeedProfile,
        world: ExpertWorld,
        drive: &ExpertDrive,
    ) -> ExpertKnowledge {
        ExpertKnowledge {
            profile,
            world,
            style: DriverStyle::default(),
            vehicle_tracks: drive.vehicle_tracks.clone(),
        }
    }

    /// Planning again from its own state, the expert drives on as it did.
    #[test]
    fn replanned_from_its_own_drive_it_drives_the_same() {
        let (profile, world) = (straight(1500.0, 13.0), queue_world());
        let style = DriverStyle::default();
        let drive = drive(&profile, &world, &style, 0.0, true, 600);
        let expert = knowledge(profile, world, &drive);
        let v = speeds(&drive);
        for k in [40, 150, 260, 400] {
            let t = k as f32 * FRAME_DT_S;
            let a = (v[k] - v[k - 1]) / FRAME_DT_S;
            let (path, labels) =
                expert.replan(t, drive.s[k], drive.records[k].speed_mps, a, &[], 20);
            assert_eq!(labels.reason, drive.records[k].reason, "frame {k}");
            for (j, s) in path.iter().enumerate() {
                let own = drive.s[k + 1 + j];
                assert!(
                    (s - own).abs() < 0.5,
                    "frame {k} + {}: {s} against {own}",
                    j + 1
                );
            }
        }
    }

    /// Brought too close behind a vehicle at speed, the expert brakes hard
    /// and stays behind it.
    #[test]
    fn replanned_too_close_behind_a_vehicle_it_brakes_and_stays_behind() {
        let (profile, world) = (straight(1500.0, 13.0), queue_world());
        let style = DriverStyle::default();
        let drive = drive(&profile, &world, &style, 0.0, true, 600);
        let expert = knowledge(profile, world, &drive);
        let k = 150;
        let t = k as f32 * FRAME_DT_S;
        let leader = expert.vehicles_at(t).last().unwrap().1;
        let s0 = leader.s - VEHICLE_LENGTH_M / 2.0 - EGO_FRONT_M - 4.0;
        let v0 = leader.v + 4.0;
        let (path, labels) = expert.replan(t, s0, v0, 0.0, &[], 20);
        assert_eq!(labels.reason, DriveReason::Following);
        let own_speed = (path[9] - path[8]) / FRAME_DT_S;
        assert!(own_speed < v0 - 2.0, "{own_speed} after 1 s from {v0}");
        for (j, s) in path.iter().enumerate() {
            let t = t + (j + 1) as f32 * FRAME_DT_S;
            let ahead = expert.vehicles_at(t).last().unwrap().1.s;
            assert!(
                ahead - VEHICLE_LENGTH_M / 2.0 - (s + EGO_FRONT_M) > 0.0,
                "into the vehicle at {t} s"
            );
        }
    }

    /// A cyclist in the ego's way is followed; one beside the corridor, or
    /// leaving it, is passed.
    #[test]
    fn replanned_it_follows_a_road_user_in_its_way_and_passes_one_beside_it() {
        let expert = ExpertKnowledge {
            profile: straight(1000.0, 12.0),
            world: ExpertWorld::default(),
            style: DriverStyle::default(),
            vehicle_tracks: Vec::new(),
        };
        let back_s = 100.0 + EGO_FRONT_M + 12.0;
        let cyclist = |d: f32, v_d: f32| RoadUser {
            back_s,
            d,
            v_s: 4.0,
            v_d,
            half_width_m: 0.3,
            corridor: (0.0, 0.0),
        };
        let replan = |others: &[RoadUser]| expert.replan(0.0, 100.0, 11.0, 0.0, others, 20);
        let (free, _) = replan(&[]);
        let (behind, labels) = replan(&[cyclist(-0.8, 0.0)]);
        assert_eq!(labels.reason, DriveReason::Following);
        assert!(
            behind[19] < free[19] - 3.0,
            "{} against {}",
            behind[19],
            free[19]
        );
        for (j, s) in behind.iter().enumerate() {
            let back = back_s + 4.0 * (j + 1) as f32 * FRAME_DT_S;
            assert!(
                s + EGO_FRONT_M < back,
                "into the cyclist at frame {}",
                j + 1
            );
        }
        let (beside, labels) = replan(&[cyclist(-1.6, 0.0)]);
        assert_eq!(labels.reason, DriveReason::Free);
        assert_eq!(beside, free);
        // Riding out of the way at 1.5 m/s: in it only at first.
        let (leaving, _) = replan(&[cyclist(-0.8, -1.5)]);
        assert!(
            leaving[19] > behind[19] + 0.3,
            "{} against {}",
            leaving[19],
            behind[19]
        );
    }

    /// A car sticking out into the lane: the expert slows before it, creeps
    /// past at the passing speed, says why, and speeds up again after.
    #[test]
    fn it_creeps_past_an_obstacle_and_says_why() {
        let style = DriverStyle::default();
        let profile = straight(800.0, 12.0).with_obstacles(&[(300.0, 310.0)], 3.0, &style);
        let drive = drive(&profile, &ExpertWorld::default(), &style, 0.0, true, 600);
        let v = speeds(&drive);
        let passing: Vec<f32> = drive
            .s
            .iter()
            .zip(&v)
            .filter(|(&s, _)| (300.0..=310.0).contains(&s))
            .map(|(_, &v)| v)
            .collect();
        // At the passing speed beside it; speeding up as its end comes into
        // the anticipation's reach.
        let crawling = passing.iter().filter(|&&v| v < 3.1).count();
        assert!(
            passing.iter().all(|&v| v < 4.0) && crawling * 3 > passing.len() * 2,
            "{passing:?}"
        );
        let before = drive.s.iter().position(|&s| s > 270.0).unwrap();
        assert!(v[before] < 11.0, "not slowing 30 m before: {}", v[before]);
        assert!(drive.records[before..]
            .iter()
            .zip(&drive.s[before..])
            .take_while(|(_, &s)| s < 300.0)
            .any(|(r, _)| r.reason == DriveReason::Obstacle));
        let after = drive.s.iter().position(|&s| s > 450.0).unwrap();
        assert!(v[after] > 11.0 && drive.records[after].reason == DriveReason::Free);
    }
}
