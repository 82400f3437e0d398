//! The targets of docs/targets.md, from the ego (Velodyne-frame) poses of a
//! sequence: where the driver actually went, or where the expert would have
//! gone from there (closed-loop recordings).

use fusenav_core::nav::{RelativePose, Waypoints, GOAL_DISTANCE_M};
pub use fusenav_core::nav::{HORIZON, WAYPOINTS, WAYPOINT_STRIDE};
pub use fusenav_core::se3::{pose_from_relative_vector, relative_pose_vector};
use fusenav_core::se3::{relative, yaw};
use fusenav_core::Pose;
use fusenav_kitti::sidecar::ExpertPlan;
use nalgebra::{Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// The command looks this many frames ahead.
pub const COMMAND_HORIZON: usize = 20;
/// Under this distance over the command horizon the command is "stop".
pub const STOP_DISTANCE_M: f64 = 1.0;
/// A heading change beyond this over the horizon is a turn.
pub const TURN_THRESHOLD_DEG: f64 = 12.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Command {
    Straight = 0,
    Left = 1,
    Right = 2,
    Stop = 3,
}

impl Command {
    pub const ALL: [Command; 4] = [
        Command::Straight,
        Command::Left,
        Command::Right,
        Command::Stop,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn from_index(i: usize) -> Option<Self> {
        Self::ALL.get(i).copied()
    }

    /// The command of a drive of `distance_m` with a heading change of
    /// `heading_deg` over the command horizon (docs/targets.md).
    pub fn of_drive(distance_m: f64, heading_deg: f64) -> Self {
        if distance_m < STOP_DISTANCE_M {
            Command::Stop
        } else if heading_deg > TURN_THRESHOLD_DEG {
            Command::Left
        } else if heading_deg < -TURN_THRESHOLD_DEG {
            Command::Right
        } else {
            Command::Straight
        }
    }

    /// The command seen in a mirror.
    pub fn mirrored(self) -> Self {
        match self {
            Command::Left => Command::Right,
            Command::Right => Command::Left,
            other => other,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Targets {
    /// Ego-frame (x, y) at t + 2k, metres.
    pub waypoints: Waypoints,
    pub command: Command,
    /// dT_t = T_{t-1}^-1 T_t as (translation m, rotation vector rad).
    pub relative_pose: RelativePose,
    /// Ego-frame (x, y) of the first future frame more than 30 m along the path.
    pub goal: [f32; 2],
}

/// The targets of frame `t`, or `None` when t has no previous frame or too
/// few future frames.
pub fn targets_at(ego_poses: &[Pose], t: usize) -> Option<Targets> {
    if t == 0 || t + HORIZON >= ego_poses.len() {
        return None;
    }
    let here = &ego_poses[t];
    let future: Vec<Pose> = ego_poses[t + 1..=t + HORIZON]
        .iter()
        .map(|pose| relative(here, pose))
        .collect();
    Some(targets_of_future(
        &relative(&ego_poses[t - 1], here),
        &future,
        goal_at(ego_poses, t),
    ))
}

/// The targets of frame `t` of a drive that another driver drove, where
/// the expert's `plan` from there says what it would have done (the motion
/// target stays the frame's own); `None` without a previous frame or with a
/// plan shorter than the horizon.
pub fn targets_from_plan(ego_poses: &[Pose], t: usize, plan: &ExpertPlan) -> Option<Targets> {
    if t == 0 || t >= ego_poses.len() || plan.path.len() < HORIZON {
        return None;
    }
    let future: Vec<Pose> = plan.path[..HORIZON]
        .iter()
        .map(|&[x, y, yaw]| {
            Pose::from_parts(
                Translation3::new(f64::from(x), f64::from(y), 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, f64::from(yaw)),
            )
        })
        .collect();
    Some(targets_of_future(
        &relative(&ego_poses[t - 1], &ego_poses[t]),
        &future,
        plan.goal,
    ))
}

/// The targets of a frame from its motion `dT_t` and the ego's poses at
/// the next [`HORIZON`] frames in its own frame.
fn targets_of_future(motion: &Pose, future: &[Pose], goal: [f32; 2]) -> Targets {
    let in_ego = |pose: &Pose| {
        let p = pose.translation.vector;
        [p.x as f32, p.y as f32]
    };
    let waypoints = std::array::from_fn(|k| in_ego(&future[WAYPOINT_STRIDE * (k + 1) - 1]));
    let path = &future[..COMMAND_HORIZON];
    let travelled: f64 = path.first().map_or(0.0, |p| p.translation.vector.norm())
        + path
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .sum::<f64>();
    let heading_change = yaw(&path[COMMAND_HORIZON - 1]).to_degrees();
    Targets {
        waypoints,
        command: Command::of_drive(travelled, heading_change),
        relative_pose: relative_pose_vector(motion),
        goal,
    }
}

/// The goal of frame t, as a global planner would give it: the ego-frame
/// (x, y) of the first future frame more than [`GOAL_DISTANCE_M`] along the
/// path (the last frame if none).
pub fn goal_at(ego_poses: &[Pose], t: usize) -> [f32; 2] {
    let mut distance = 0.0;
    let mut goal_frame = ego_poses.len().saturating_sub(1);
    for i in t + 1..ego_poses.len() {
        distance += (ego_poses[i].translation.vector - ego_poses[i - 1].translation.vector).norm();
        if distance > f64::from(GOAL_DISTANCE_M) {
            goal_frame = i;
            break;
        }
    }
    let p = relative(&ego_poses[t], &ego_poses[goal_frame])
        .translation
        .vector;
    [p.x as f32, p.y as f32]
}

#[cfg(test)]
mod tests {
    use super::*;
    use fusenav_core::se3::exp;
    use nalgebra::Vector6;

    /// Driving at `speed` m a frame while turning `yaw_rate` rad a frame.
    fn drive(frames: usize, speed: f64, yaw_rate: f64) -> Vec<Pose> {
        let step = exp(&Vector6::new(speed, 0.0, 0.0, 0.0, 0.0, yaw_rate));
        let mut poses = vec![Pose::identity()];
        for _ in 1..frames {
            let last = *poses.last().unwrap();
            poses.push(last * step);
        }
        poses
    }

    #[test]
    fn straight_driving_gives_straight_waypoints_and_goal() {
        let poses = drive(60, 1.0, 0.0);
        let t = targets_at(&poses, 5).unwrap();
        assert_eq!(t.command, Command::Straight);
        for (k, w) in t.waypoints.iter().enumerate() {
            assert!((w[0] - 2.0 * (k + 1) as f32).abs() < 1e-5 && w[1].abs() < 1e-5);
        }
        // The first frame beyond the goal distance, at 1 m a frame.
        let beyond = GOAL_DISTANCE_M.floor() + 1.0;
        assert!((t.goal[0] - beyond).abs() < 1e-4, "{:?}", t.goal);
        assert!((t.relative_pose[0] - 1.0).abs() < 1e-6);
        let back = pose_from_relative_vector(&t.relative_pose);
        assert!((back.translation.x - 1.0).abs() < 1e-6);
    }

    #[test]
    fn turns_and_stops() {
        // 1 degree a frame: 20 degrees over the horizon.
        let left = targets_at(&drive(40, 0.8, 1f64.to_radians()), 3).unwrap();
        assert_eq!(left.command, Command::Left);
        assert!(left.waypoints[9][1] > 1.0, "a left turn moves to +y");
        let right = targets_at(&drive(40, 0.8, -1f64.to_radians()), 3).unwrap();
        assert_eq!(right.command, Command::Right);
        let gentle = targets_at(&drive(40, 0.8, 0.5f64.to_radians()), 3).unwrap();
        assert_eq!(gentle.command, Command::Straight);
        let stopped = targets_at(&drive(40, 0.04, 0.0), 3).unwrap();
        assert_eq!(stopped.command, Command::Stop);
        // The goal falls back to the last frame when the path is short.
        assert!((stopped.goal[0] - 0.04 * 36.0).abs() < 1e-4);
    }

    /// A plan that says what the poses drove gives the same targets as the
    /// poses, but for the goal it carries.
    #[test]
    fn a_plan_of_the_driven_path_gives_the_driven_targets() {
        let poses = drive(60, 0.8, 1f64.to_radians());
        let t = 5;
        let path = (1..=HORIZON)
            .map(|k| {
                let p = relative(&poses[t], &poses[t + k]);
                let v = p.translation.vector;
                [v.x as f32, v.y as f32, yaw(&p) as f32]
            })
            .collect();
        let plan = ExpertPlan {
            path,
            goal: [25.0, 3.0],
        };
        let (driven, planned) = (
            targets_at(&poses, t).unwrap(),
            targets_from_plan(&poses, t, &plan).unwrap(),
        );
        assert_eq!(planned.command, driven.command);
        assert_eq!(planned.relative_pose, driven.relative_pose);
        assert_eq!(planned.goal, [25.0, 3.0]);
        for (a, b) in planned.waypoints.iter().zip(&driven.waypoints) {
            assert!((a[0] - b[0]).abs() < 1e-4 && (a[1] - b[1]).abs() < 1e-4);
        }
        // A plan to stop is a stop, whatever the poses did.
        let stop = ExpertPlan {
            path: vec![[0.1, 0.0, 0.0]; HORIZON],
            goal: [25.0, 3.0],
        };
        assert_eq!(
            targets_from_plan(&poses, t, &stop).unwrap().command,
            Command::Stop
        );
        let short = ExpertPlan {
            path: vec![[0.1, 0.0, 0.0]; HORIZON - 1],
            ..stop
        };
        assert!(targets_from_plan(&poses, t, &short).is_none());
        assert!(targets_from_plan(&poses, 0, &plan).is_none());
    }

    #[test]
    fn needs_a_previous_frame_and_the_horizon() {
        let poses = drive(30, 1.0, 0.0);
        assert!(targets_at(&poses, 0).is_none());
        assert!(targets_at(&poses, 9).is_some());
        assert!(targets_at(&poses, 10).is_none());
    }
}
