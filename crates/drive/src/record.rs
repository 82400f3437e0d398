//! Closed-loop data, as DAgger collects it: while a policy drives a route,
//! every step's camera image and scan (what the policy saw, from where its
//! own driving brought the ego) are written as a KITTI odometry sequence,
//! and each frame's sidecar record carries the expert's plan from that
//! state ([`ExpertPlan`]): what the expert would do from there is the
//! frame's target, not what the policy did. A dataset reads such a
//! sequence as any other (`fusenav_data::targets::targets_from_plan`).
//!
//! The sequence ends before the first collision (the scans of an ego inside
//! another box teach nothing). It is written under `<id>.partial` and moved
//! into place when the route ends, its poses last: a stopped recording
//! leaves no sequence that a dataset would read.

use std::path::{Path, PathBuf};

use fusenav_core::nav::HORIZON;
use fusenav_core::se3::{cam0_poses_from_first, relative, yaw};
use fusenav_core::Pose;
use fusenav_kitti::calib::format_sci_digits;
use fusenav_kitti::sidecar::{
    bev_path, frames_path, sequence_info_path, write_bev, write_frames, write_sequence_info,
    ExpertPlan, FrameRecord, SequenceInfo,
};
use fusenav_kitti::Observation;
use fusenav_synth::bev::bev_grid;
use fusenav_synth::expert::{RoadUser, EGO_FRONT_M, FRAME_DT_S};
use fusenav_synth::geometry::V3;
use fusenav_synth::trajectory::velo_pose_on_ground;
use fusenav_synth::writer::SequenceWriter;
use fusenav_synth::SequenceRenderer;

use crate::policy::{DrivingPolicy, Plan, StepContext};
use crate::{DriveError, RouteResult};

/// The expert steers back onto the route's line over this many frames
/// (smoothly, as the generator's swerves recover).
pub const RETURN_FRAMES: usize = 30;

/// A policy that drives while its steps are recorded.
pub struct Recording<'p> {
    policy: &'p mut dyn DrivingPolicy,
    /// Into `<root>/sequences/<id>.partial`, until the route ends.
    partial: SequenceWriter,
    root: PathBuf,
    id: String,
    poses: Vec<Pose>,
    records: Vec<FrameRecord>,
}

fn io_error(path: &Path, e: std::io::Error) -> DriveError {
    DriveError::Policy(format!("{}: {e}", path.display()))
}

fn kitti_error(e: fusenav_kitti::KittiError) -> DriveError {
    DriveError::Policy(e.to_string())
}

impl<'p> Recording<'p> {
    /// Records `policy`'s drive of route `id` into `root` (a KITTI odometry
    /// root); an earlier recording of the route there is replaced when this
    /// one ends.
    pub fn new(
        policy: &'p mut dyn DrivingPolicy,
        root: &Path,
        id: &str,
    ) -> Result<Self, DriveError> {
        let partial = root.join("sequences").join(format!("{id}.partial"));
        if partial.exists() {
            std::fs::remove_dir_all(&partial).map_err(|e| io_error(&partial, e))?;
        }
        Ok(Self {
            policy,
            partial: SequenceWriter { dir: partial },
            root: root.to_path_buf(),
            id: id.to_string(),
            poses: Vec::new(),
            records: Vec::new(),
        })
    }

    fn record_step(&mut self, context: &StepContext) -> Result<(), DriveError> {
        let world = context.world;
        let knowledge = world
            .expert_knowledge
            .as_ref()
            .ok_or_else(|| DriveError::Policy("recording needs a route the expert drove".into()))?;
        let step = context.step;
        let frame = context.sensors();
        if let Observation::Present(image) = &frame.image {
            fusenav_kitti::image::write_png(&self.partial.image_path(step), image)
                .map_err(kitti_error)?;
        }
        if let Observation::Present(scan) = &frame.scan {
            fusenav_kitti::velodyne::write_scan(&self.partial.scan_path(step), scan)
                .map_err(kitti_error)?;
        }
        let bev = bev_grid(context.scene, &context.pose);
        write_bev(&bev_path(&self.partial.dir, step), &bev).map_err(kitti_error)?;

        let (path_s, mut labels) = knowledge.replan(
            context.time_s,
            context.route_s,
            context.speed_m_s,
            context.accel_m_s2,
            &road_users(context),
            HORIZON,
        );
        labels.plan = Some(ExpertPlan {
            path: expert_path(world, &context.pose, &path_s, context.route_d),
            goal: context.goal,
        });
        self.records.push(FrameRecord {
            expert: Some(labels),
            ..world.scene_record(step, &context.pose, context.scene)
        });
        self.poses.push(context.pose);
        Ok(())
    }

    /// Ends the recording of `result`'s route: cuts it before the first
    /// collision and writes the sequence's files (calibration, times,
    /// sidecar, then the poses); returns the frames kept.
    pub fn finish(
        self,
        world: &SequenceRenderer,
        result: &RouteResult,
    ) -> Result<usize, DriveError> {
        let cut = result
            .events
            .iter()
            .filter(|e| e.kind.is_collision())
            .map(|e| e.step)
            .min()
            .unwrap_or(self.records.len())
            .min(self.records.len());
        for step in cut..self.records.len() {
            for path in [
                self.partial.image_path(step),
                self.partial.scan_path(step),
                bev_path(&self.partial.dir, step),
            ] {
                if path.exists() {
                    std::fs::remove_file(&path).map_err(|e| io_error(&path, e))?;
                }
            }
        }
        let write = |path: &Path, bytes: &[u8]| {
            fusenav_core::atomic::write(path, bytes).map_err(|e| io_error(path, e))
        };
        let dir = &self.partial.dir;
        write(
            &dir.join("calib.txt"),
            world.calibration.to_odometry_text().as_bytes(),
        )?;
        let times: String = (0..cut)
            .map(|k| format_sci_digits(k as f64 * f64::from(FRAME_DT_S), 6) + "\n")
            .collect();
        write(&dir.join("times.txt"), times.as_bytes())?;
        write_frames(&frames_path(dir), &self.records[..cut]).map_err(kitti_error)?;
        write_sequence_info(
            &sequence_info_path(dir),
            &SequenceInfo {
                generator: "fusenav-drive".into(),
                version: env!("CARGO_PKG_VERSION").into(),
                seed: world.config.seed,
                options: serde_json::json!({
                    "policy": result.policy,
                    "route": world.sequence,
                    "camera": world.config.camera,
                    "lidar": world.config.lidar,
                    "source": world.source_description(),
                }),
            },
        )
        .map_err(kitti_error)?;
        let finished = self.root.join("sequences").join(&self.id);
        if finished.exists() {
            std::fs::remove_dir_all(&finished).map_err(|e| io_error(&finished, e))?;
        }
        std::fs::rename(dir, &finished).map_err(|e| io_error(&finished, e))?;
        let cam0 = cam0_poses_from_first(&self.poses[..cut], &world.calibration.cam0_from_velo());
        let poses = self.root.join("poses").join(format!("{}.txt", self.id));
        fusenav_kitti::poses::write_poses(&poses, &cam0).map_err(kitti_error)?;
        Ok(cut)
    }
}

impl DrivingPolicy for Recording<'_> {
    fn name(&self) -> String {
        self.policy.name()
    }

    fn plan(&mut self, context: &StepContext) -> Result<Plan, DriveError> {
        let plan = self.policy.plan(context)?;
        self.record_step(context)?;
        Ok(plan)
    }
}

/// Road users are looked for this far ahead of the ego along its road.
const ROAD_USERS_AHEAD_M: f32 = 55.0;

/// The scene's agents near the ego road ahead, as the replanning expert
/// sees them: the ambient ones its rules never had to meet (the followed
/// vehicles are among them too, on the tracks the expert knows).
fn road_users(context: &StepContext) -> Vec<RoadUser> {
    let Some(road) = context.world.world.roads.roads.first() else {
        return Vec::new();
    };
    let corridor = (context.route_d.min(0.0), context.route_d.max(0.0));
    let window_centre = context.route_s + ROAD_USERS_AHEAD_M / 2.0;
    context
        .scene
        .agents
        .iter()
        .filter_map(|agent| {
            let (s, d) = crate::project(road, agent.center.x, agent.center.y, window_centre);
            // Outside the projection's window the nearest point is far away.
            if !(0.0..ROAD_USERS_AHEAD_M).contains(&(s - context.route_s)) || d.abs() > 8.0 {
                return None;
            }
            let (_, heading) = road.sample(s);
            let (cos, sin) = (heading.cos(), heading.sin());
            let (vx, vy) = (agent.velocity.x, agent.velocity.y);
            let (along, across) = (
                (agent.yaw - heading).cos().abs(),
                (agent.yaw - heading).sin().abs(),
            );
            let back_s = s - 0.5 * (agent.size.x * along + agent.size.y * across);
            // Beside the ego already: braking would not keep clear of it.
            if back_s < context.route_s + EGO_FRONT_M {
                return None;
            }
            Some(RoadUser {
                back_s,
                d,
                v_s: vx * cos + vy * sin,
                v_d: vy * cos - vx * sin,
                half_width_m: 0.5 * (agent.size.x * across + agent.size.y * along),
                corridor,
            })
        })
        .collect()
}

/// The ego-frame (x, y, yaw) of the expert at arc lengths `path_s` of the
/// route, seen from `pose`: on the route's line, back from the ego's
/// offset `offset_m` (left positive) over [`RETURN_FRAMES`].
pub fn expert_path(
    world: &SequenceRenderer,
    pose: &Pose,
    path_s: &[f32],
    offset_m: f32,
) -> Vec<[f32; 3]> {
    let Some(road) = world.world.roads.roads.first() else {
        return Vec::new();
    };
    path_s
        .iter()
        .enumerate()
        .map(|(k, &s)| {
            let f = ((k + 1) as f32 / RETURN_FRAMES as f32).min(1.0);
            let d = offset_m * (1.0 - f * f * (3.0 - 2.0 * f));
            let (centre, heading) = road.sample(s);
            let (x, y) = (centre.x - d * heading.sin(), centre.y + d * heading.cos());
            let (z, gradient) = world.world.roads.height(x, y);
            let slope = gradient[0] * heading.cos() + gradient[1] * heading.sin();
            let there = relative(pose, &velo_pose_on_ground(V3::new(x, y, z), heading, slope));
            let v = there.translation.vector;
            [v.x as f32, v.y as f32, yaw(&there) as f32]
        })
        .collect()
}
