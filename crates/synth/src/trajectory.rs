//! The ego's drive: a slice of a real KITTI odometry trajectory (human
//! driving), or a seeded procedural road with a simple driver. Either way the
//! result is Velodyne poses at the frame times plus the ground line of the
//! road, which extends beyond the drive at both ends.

use std::path::Path;

use fusenav_core::se3::{cam0_poses_from_first, velo_pose_from_cam0_pose};
use fusenav_core::Pose;
use fusenav_kitti::poses::read_poses;
use fusenav_kitti::times::{read_times, TimeCheck};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Result, SynthError};
use crate::expert::FRAME_DT_S;
use crate::geometry::V3;
use crate::road::Road;

use fusenav_core::nav::SENSOR_HEIGHT_M;
/// Frames of the source trajectory before and after a slice that still
/// shape the road.
pub const ROAD_MARGIN_FRAMES: usize = 150;
/// Frames after it for the expert, who may drive further than the human.
pub const EXPERT_ROAD_AHEAD_FRAMES: usize = 450;
/// Extra road beyond each end of the drive, metres.
const ROAD_EXTENSION_M: f32 = 80.0;
const PROCEDURAL_DT_S: f64 = 0.1;
/// Half the base of the central difference of a driven pose's heading.
const HEADING_BASE_M: f32 = 2.0;

#[derive(Clone, Debug)]
pub struct Trajectory {
    /// Velodyne poses in the world frame (the source's first Velodyne frame).
    pub velo_poses: Vec<Pose>,
    /// Seconds since the first frame of the drive.
    pub times: Vec<f64>,
    /// The ground under the driven line, from before the drive to after it.
    pub road_line: Vec<V3>,
    /// The ego's arc length along `road_line` at each frame.
    pub ego_s: Vec<f32>,
}

impl Trajectory {
    /// Frames `start..start + frames` of KITTI odometry sequence `sequence`
    /// under `odometry_root` (`poses/NN.txt`, `sequences/NN/times.txt`); the
    /// road follows the source from 150 frames before the slice to
    /// `road_ahead_frames` after it.
    pub fn kitti(
        odometry_root: &Path,
        sequence: &str,
        (start, frames): (usize, usize),
        road_ahead_frames: usize,
        cam0_from_velo: &Pose,
    ) -> Result<Self> {
        let poses_path = odometry_root.join("poses").join(format!("{sequence}.txt"));
        let times_path = odometry_root
            .join("sequences")
            .join(sequence)
            .join("times.txt");
        let cam0 = read_poses(&poses_path)?;
        let times = read_times(&times_path, TimeCheck::Strict)?.secs;
        if start + frames > cam0.len() || cam0.len() != times.len() || frames < 2 {
            return Err(SynthError::sequence(
                sequence,
                format!(
                    "frames {start}..{} asked of a trajectory of {} poses and {} times (at least 2 frames)",
                    start + frames,
                    cam0.len(),
                    times.len()
                ),
            ));
        }
        let velo: Vec<Pose> = cam0
            .iter()
            .map(|p| velo_pose_from_cam0_pose(p, cam0_from_velo))
            .collect();
        let road_from = start.saturating_sub(ROAD_MARGIN_FRAMES);
        let road_to = (start + frames + road_ahead_frames).min(velo.len());
        let ground: Vec<V3> = velo[road_from..road_to].iter().map(ground_under).collect();
        let t0 = times[start];
        Ok(Self::with_road(
            velo[start..start + frames].to_vec(),
            times[start..start + frames]
                .iter()
                .map(|t| t - t0)
                .collect(),
            &ground,
            start - road_from,
        ))
    }

    /// A seeded drive of `frames` frames at 10 Hz over straights, bends and
    /// turns at junctions, with stops, over gentle hills.
    pub fn procedural(seed: u64, frames: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let route = Route::random(&mut rng, frames as f32 * 1.4 + 2.0 * ROAD_EXTENSION_M);
        let (mut s, mut v) = (ROAD_EXTENSION_M, 0.0f32);
        let mut stops: Vec<f32> = route
            .stops
            .iter()
            .copied()
            .filter(|&x| x > s + 20.0)
            .collect();
        let mut dwell = 0usize;
        let mut poses = Vec::with_capacity(frames);
        let dt = PROCEDURAL_DT_S as f32;
        for _ in 0..frames {
            poses.push(route.pose(s));
            let braking = stops.first().map_or(f32::INFINITY, |&stop| {
                (2.0 * 2.0 * (stop - s - 1.0).max(0.0)).sqrt()
            });
            if let Some(&stop) = stops.first() {
                if stop - s < 1.5 && v < 0.3 {
                    v = 0.0;
                    dwell += 1;
                    if dwell > 30 {
                        stops.remove(0);
                        dwell = 0;
                    }
                    continue;
                }
            }
            v = (v + 1.2 * dt).min(route.speed_limit(s)).min(braking);
            s += v * dt;
        }
        let ground: Vec<V3> = route.line.clone();
        let mut out = Self::with_road(
            poses,
            (0..frames).map(|i| i as f64 * PROCEDURAL_DT_S).collect(),
            &ground,
            0,
        );
        out.ego_s = out
            .velo_poses
            .iter()
            .map(|p| route.arc_length_near(p))
            .collect();
        out
    }

    fn with_road(velo_poses: Vec<Pose>, times: Vec<f64>, ground: &[V3], first: usize) -> Self {
        let mut along = vec![0.0f32];
        for w in ground.windows(2) {
            along.push(along[along.len() - 1] + (w[1] - w[0]).xy().norm());
        }
        let ego_s = (0..velo_poses.len())
            .map(|i| along[(first + i).min(along.len() - 1)] + ROAD_EXTENSION_M)
            .collect();
        let road_line = extend(ground, ROAD_EXTENSION_M);
        Self {
            velo_poses,
            times,
            road_line,
            ego_s,
        }
    }

    /// The same route driven as `s` says (the ego's arc length along
    /// `road`, the ego road laid along `road_line`, at each 10 Hz frame):
    /// on the road's line, or beside it where a swerve takes it, level
    /// sideways, pitched with its slope.
    pub fn driven(&self, road: &Road, s: &[f32], swerves: &[Swerve]) -> Self {
        let velo_poses = s
            .iter()
            .map(|&s| {
                // Heading and slope by a central difference over about two
                // vertices: the segments' own headings kink at every vertex.
                let (p, _) = road.sample(s);
                let (ahead, _) = road.sample(s + HEADING_BASE_M);
                let (behind, _) = road.sample(s - HEADING_BASE_M);
                let chord = ahead - behind;
                let heading = chord.y.atan2(chord.x);
                let (offset, rate) = Swerve::total_offset_at(swerves, s);
                let left = V3::new(-heading.sin(), heading.cos(), 0.0);
                velo_pose_on_ground(
                    p + left * offset,
                    heading + rate.atan(),
                    chord.z / chord.xy().norm().max(1e-3),
                )
            })
            .collect();
        Self {
            velo_poses,
            times: (0..s.len())
                .map(|i| i as f64 * f64::from(FRAME_DT_S))
                .collect(),
            road_line: self.road_line.clone(),
            ego_s: s.to_vec(),
        }
    }

    pub fn len(&self) -> usize {
        self.velo_poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.velo_poses.is_empty()
    }

    /// Cam-0 poses as KITTI's `poses/NN.txt` has them ([`cam0_poses_from_first`]).
    pub fn cam0_poses(&self, cam0_from_velo: &Pose) -> Vec<Pose> {
        cam0_poses_from_first(&self.velo_poses, cam0_from_velo)
    }
}

fn ground_under(pose: &Pose) -> V3 {
    let t = pose.translation.vector;
    V3::new(t.x as f32, t.y as f32, t.z as f32 - SENSOR_HEIGHT_M)
}

/// The line with straight pieces of `length` added at both ends, along its
/// end directions (taken over several metres, robust to standing still).
fn extend(line: &[V3], length: f32) -> Vec<V3> {
    let direction = |from: V3, mut points: Box<dyn Iterator<Item = &V3> + '_>| {
        points
            .find(|p| (**p - from).xy().norm() > 3.0)
            .map_or(V3::x(), |p| {
                let d = from - *p;
                V3::new(d.x, d.y, 0.0).normalize()
            })
    };
    let (first, last) = (line[0], line[line.len() - 1]);
    let back = direction(first, Box::new(line.iter()));
    let ahead = direction(last, Box::new(line.iter().rev()));
    let mut out = vec![first + back * length];
    out.extend_from_slice(line);
    out.push(last + ahead * length);
    out
}

/// A procedural road: a dense ground line with speed limits and stop points.
struct Route {
    line: Vec<V3>,
    /// Heading and speed limit at each point of `line`, 0.5 m apart.
    heading: Vec<f32>,
    limit: Vec<f32>,
    stops: Vec<f32>,
}

const ROUTE_STEP_M: f32 = 0.5;

impl Route {
    fn random(rng: &mut ChaCha8Rng, length: f32) -> Self {
        let cruise = rng.random_range(8.0..13.0f32);
        let (hill_amplitude, hill_wavelength) = (
            rng.random_range(0.0..3.0f32),
            rng.random_range(300.0..700.0f32),
        );
        let mut route = Route {
            line: Vec::new(),
            heading: Vec::new(),
            limit: Vec::new(),
            stops: Vec::new(),
        };
        let (mut x, mut y, mut heading) = (0.0f32, 0.0f32, 0.0f32);
        let mut push = |route: &mut Route, curvature: f32, meters: f32, limit: f32| {
            for _ in 0..(meters / ROUTE_STEP_M).ceil() as usize {
                let s = route.line.len() as f32 * ROUTE_STEP_M;
                let z = hill_amplitude * (std::f32::consts::TAU * s / hill_wavelength).sin();
                route.line.push(V3::new(x, y, z));
                route.heading.push(heading);
                route.limit.push(limit);
                heading += curvature * ROUTE_STEP_M;
                x += heading.cos() * ROUTE_STEP_M;
                y += heading.sin() * ROUTE_STEP_M;
            }
        };
        while (route.line.len() as f32) * ROUTE_STEP_M < length {
            push(&mut route, 0.0, rng.random_range(40.0..130.0), cruise);
            let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            if rng.random_bool(0.45) {
                // A turn at a junction, sometimes after a stop.
                if rng.random_bool(0.5) {
                    route.stops.push(route.line.len() as f32 * ROUTE_STEP_M);
                }
                let radius = rng.random_range(9.0..14.0f32);
                push(
                    &mut route,
                    sign / radius,
                    radius * std::f32::consts::FRAC_PI_2,
                    (2.0 * radius).sqrt(),
                );
            } else {
                let radius = rng.random_range(60.0..160.0f32);
                let angle = rng.random_range(0.25..0.8f32);
                push(
                    &mut route,
                    sign / radius,
                    radius * angle,
                    cruise.min((2.5 * radius).sqrt()),
                );
            }
        }
        // Brake before slow parts: the limit falls off at 2 m/s^2 ahead of them.
        for i in (0..route.limit.len() - 1).rev() {
            let reachable = (route.limit[i + 1].powi(2) + 2.0 * 2.0 * ROUTE_STEP_M).sqrt();
            route.limit[i] = route.limit[i].min(reachable);
        }
        route
    }

    fn index(&self, s: f32) -> usize {
        ((s / ROUTE_STEP_M) as usize).min(self.line.len() - 1)
    }

    fn speed_limit(&self, s: f32) -> f32 {
        self.limit[self.index(s)]
    }

    fn arc_length_near(&self, pose: &Pose) -> f32 {
        let p = pose.translation.vector;
        let (best, _) =
            self.line
                .iter()
                .enumerate()
                .fold((0, f32::INFINITY), |(bi, bd), (i, q)| {
                    let d = (q.x - p.x as f32).powi(2) + (q.y - p.y as f32).powi(2);
                    if d < bd {
                        (i, d)
                    } else {
                        (bi, bd)
                    }
                });
        best as f32 * ROUTE_STEP_M + ROAD_EXTENSION_M
    }

    /// The Velodyne pose at arc length `s`: on the line, level sideways,
    /// pitched with the hill.
    fn pose(&self, s: f32) -> Pose {
        let i = self.index(s);
        let j = (i + 1).min(self.line.len() - 1);
        let f = (s / ROUTE_STEP_M - i as f32).clamp(0.0, 1.0);
        let p = self.line[i] + (self.line[j] - self.line[i]) * f;
        let slope = (self.line[j].z - self.line[i].z) / ROUTE_STEP_M;
        velo_pose_on_ground(p, self.heading[i], slope)
    }
}

/// A swerve of the recovery data: from arc length `start_s` the ego leaves
/// its line sideways by `offset_m` (positive to the left) over `onset_m`,
/// then steers back onto it over `recover_m`. What a driven model meets once
/// it has drifted, and how the expert gets back: the recovery is the
/// example, the onset not (nothing the sensors see causes it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Swerve {
    pub start_s: f32,
    pub onset_m: f32,
    pub recover_m: f32,
    pub offset_m: f32,
}

/// Swerves start this far apart along the route, metres.
const SWERVE_GAP_M: std::ops::Range<f32> = 40.0..90.0;
const SWERVE_ONSET_M: std::ops::Range<f32> = 8.0..14.0;
const SWERVE_RECOVER_M: std::ops::Range<f32> = 18.0..35.0;
/// Within the ego lane (its lines at -1.95 and +1.75 m): the ego's side
/// stays clear of the parked cars and of the oncoming lane.
const SWERVE_LEFT_M: std::ops::Range<f32> = 0.5..1.3;
const SWERVE_RIGHT_M: std::ops::Range<f32> = 0.5..1.0;

impl Swerve {
    /// The swerves along arc lengths `from_s..to_s`, one every
    /// [`SWERVE_GAP_M`], to either side.
    pub fn along(rng: &mut impl Rng, from_s: f32, to_s: f32) -> Vec<Swerve> {
        let mut swerves = Vec::new();
        let mut start_s = from_s + rng.random_range(SWERVE_GAP_M);
        loop {
            let swerve = Swerve {
                start_s,
                onset_m: rng.random_range(SWERVE_ONSET_M),
                recover_m: rng.random_range(SWERVE_RECOVER_M),
                offset_m: if rng.random_bool(0.5) {
                    rng.random_range(SWERVE_LEFT_M)
                } else {
                    -rng.random_range(SWERVE_RIGHT_M)
                },
            };
            if swerve.start_s + swerve.onset_m + swerve.recover_m > to_s {
                return swerves;
            }
            start_s += swerve.onset_m + swerve.recover_m + rng.random_range(SWERVE_GAP_M);
            swerves.push(swerve);
        }
    }

    /// The lateral offset at arc length `s` and its rate along the route
    /// (metres per metre): a smoothstep out, a smoothstep back.
    pub fn offset_at(&self, s: f32) -> (f32, f32) {
        let smooth = |x: f32| (x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x));
        let u = s - self.start_s;
        if u <= 0.0 || u >= self.onset_m + self.recover_m {
            (0.0, 0.0)
        } else if u < self.onset_m {
            let (f, df) = smooth(u / self.onset_m);
            (self.offset_m * f, self.offset_m * df / self.onset_m)
        } else {
            let (f, df) = smooth((u - self.onset_m) / self.recover_m);
            (
                self.offset_m * (1.0 - f),
                -self.offset_m * df / self.recover_m,
            )
        }
    }

    /// The offset and rate of all `swerves` at arc length `s`.
    pub fn total_offset_at(swerves: &[Swerve], s: f32) -> (f32, f32) {
        swerves
            .iter()
            .map(|w| w.offset_at(s))
            .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
    }

    /// Whether arc length `s` is on the way out.
    pub fn in_onset(&self, s: f32) -> bool {
        (self.start_s..self.start_s + self.onset_m).contains(&s)
    }
}

/// The Velodyne pose above ground point `p`: heading `heading`, level
/// sideways, pitched with the road's `slope` (rise over run).
pub fn velo_pose_on_ground(p: V3, heading: f32, slope: f32) -> Pose {
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), f64::from(heading))
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -f64::from(slope.atan()));
    Pose::from_parts(
        Translation3::new(
            f64::from(p.x),
            f64::from(p.y),
            f64::from(p.z + SENSOR_HEIGHT_M),
        ),
        rotation,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn procedural_drives_are_seeded_and_plausible() {
        let a = Trajectory::procedural(5, 300);
        let b = Trajectory::procedural(5, 300);
        assert_eq!(a.velo_poses, b.velo_poses);
        let speeds: Vec<f64> = a
            .velo_poses
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm() / PROCEDURAL_DT_S)
            .collect();
        assert!(speeds.iter().all(|&v| v < 14.0));
        assert!(speeds.iter().copied().fold(0.0, f64::max) > 6.0);
        assert!(a.ego_s.windows(2).all(|w| w[1] >= w[0] - 0.5));
    }

    #[test]
    fn a_swerve_leaves_the_line_smoothly_and_comes_back() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let swerves = Swerve::along(&mut rng, 0.0, 1000.0);
        assert!((8..=20).contains(&swerves.len()), "{}", swerves.len());
        for pair in swerves.windows(2) {
            let end = pair[0].start_s + pair[0].onset_m + pair[0].recover_m;
            assert!(pair[1].start_s >= end + SWERVE_GAP_M.start);
        }
        let w = swerves[0];
        let mut previous = w.offset_at(w.start_s - 1.0).0;
        assert_eq!(previous, 0.0);
        let mut peak: f32 = 0.0;
        let mut s = w.start_s - 1.0;
        while s < w.start_s + w.onset_m + w.recover_m + 1.0 {
            s += 0.05;
            let (offset, rate) = w.offset_at(s);
            // Continuous, its rate the slope of the offset, within the lane.
            assert!((offset - previous).abs() <= 0.05 * rate.abs() + 1e-3);
            assert!(rate.abs() < 0.25, "{rate}");
            assert!((-1.0..=1.3).contains(&offset), "{offset}");
            peak = peak.max(offset.abs());
            previous = offset;
        }
        assert!((peak - w.offset_m.abs()).abs() < 1e-2);
        assert_eq!(w.offset_at(s).0, 0.0);
        assert!(w.in_onset(w.start_s + 0.5 * w.onset_m));
        assert!(!w.in_onset(w.start_s + w.onset_m + 1.0));
    }
}
