//! The targets of docs/targets.md, from the ego (Velodyne-frame) poses of a
//! sequence: where the human driver actually went.

use fusenav_core::nav::{RelativePose, Waypoints, GOAL_DISTANCE_M};
pub use fusenav_core::nav::{HORIZON, WAYPOINTS, WAYPOINT_STRIDE};
pub use fusenav_core::se3::{pose_from_relative_vector, relative_pose_vector};
use fusenav_core::se3::{relative, yaw};
use fusenav_core::Pose;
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
    let in_ego = |pose: &Pose| {
        let p = relative(here, pose).translation.vector;
        [p.x as f32, p.y as f32]
    };
    let waypoints = std::array::from_fn(|k| in_ego(&ego_poses[t + WAYPOINT_STRIDE * (k + 1)]));

    let travelled = |from: usize, to: usize| -> f64 {
        ego_poses[from..=to]
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .sum()
    };
    let end = t + COMMAND_HORIZON;
    let heading_change = yaw(&relative(here, &ego_poses[end])).to_degrees();
    let command = Command::of_drive(travelled(t, end), heading_change);

    let relative_pose = relative_pose_vector(&relative(&ego_poses[t - 1], here));

    Some(Targets {
        waypoints,
        command,
        relative_pose,
        goal: goal_at(ego_poses, t),
    })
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

    #[test]
    fn needs_a_previous_frame_and_the_horizon() {
        let poses = drive(30, 1.0, 0.0);
        assert!(targets_at(&poses, 0).is_none());
        assert!(targets_at(&poses, 9).is_some());
        assert!(targets_at(&poses, 10).is_none());
    }
}
