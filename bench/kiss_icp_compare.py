"""fusenav's ego-motion on a real raw KITTI drive against KISS-ICP's.

Usage: python kiss_icp_compare.py RAW_DRIVE_DIR FUSENAV_TRAJECTORY

RAW_DRIVE_DIR is a KITTI raw `*_sync` folder (its date folder holds the
calibration); FUSENAV_TRAJECTORY the `trajectory.txt` that `fusenav run`
wrote for it (cam0 poses, KITTI format). KISS-ICP runs with its default
configuration on the Velodyne scans; both trajectories are compared in the
Velodyne frame: path length, heading change (yaw about the Velodyne's z) and
the end-point gap, over all frames and from frame 1 on (KISS-ICP's first
registration starts from no motion and falls short). One JSON line on stdout.
"""

import argparse
import json
import math
from pathlib import Path

import numpy as np
from kiss_icp.config import load_config
from kiss_icp.kiss_icp import KissICP


def read_calib(path):
    values = {}
    for line in Path(path).read_text().splitlines():
        key, _, rest = line.partition(":")
        try:
            values[key.strip()] = np.array([float(v) for v in rest.split()])
        except ValueError:
            pass
    return values


def cam0_from_velo(date_dir):
    velo = read_calib(date_dir / "calib_velo_to_cam.txt")
    cam = read_calib(date_dir / "calib_cam_to_cam.txt")
    velo_to_cam = np.eye(4)
    velo_to_cam[:3, :3] = velo["R"].reshape(3, 3)
    velo_to_cam[:3, 3] = velo["T"]
    rect = np.eye(4)
    rect[:3, :3] = cam["R_rect_00"].reshape(3, 3)
    return rect @ velo_to_cam


def read_poses(path):
    poses = []
    for line in Path(path).read_text().split("\n"):
        if line.strip():
            pose = np.eye(4)
            pose[:3, :4] = np.array([float(v) for v in line.split()]).reshape(3, 4)
            poses.append(pose)
    return poses


def kiss_icp_poses(scans):
    odometry = KissICP(config=load_config(None))
    poses = []
    for scan in scans:
        points = np.fromfile(scan, dtype=np.float32).reshape(-1, 4)[:, :3].astype(np.float64)
        odometry.register_frame(points, np.array([]))
        poses.append(odometry.last_pose.copy())
    return poses


def summary(poses):
    steps = [np.linalg.inv(a) @ b for a, b in zip(poses, poses[1:])]
    path = sum(float(np.linalg.norm(s[:3, 3])) for s in steps)
    end = np.linalg.inv(poses[0]) @ poses[-1]
    yaw = math.degrees(math.atan2(end[1, 0], end[0, 0]))
    return path, yaw, end[:3, 3]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("drive", type=Path)
    parser.add_argument("trajectory", type=Path)
    args = parser.parse_args()
    scans = sorted((args.drive / "velodyne_points" / "data").glob("*.bin"))
    tr = cam0_from_velo(args.drive.parent)
    fusenav = [np.linalg.inv(tr) @ p @ tr for p in read_poses(args.trajectory)]
    if len(fusenav) != len(scans):
        raise SystemExit(
            f"{args.trajectory}: {len(fusenav)} poses for {len(scans)} scans in {args.drive}"
        )
    kiss = kiss_icp_poses(scans)
    result = {"frames": len(scans)}
    for first, suffix in [(0, ""), (1, "_from_frame_1")]:
        kiss_path, kiss_yaw, kiss_end = summary(kiss[first:])
        path, yaw, end = summary(fusenav[first:])
        result |= {
            f"kiss_icp_path_m{suffix}": round(kiss_path, 3),
            f"fusenav_path_m{suffix}": round(path, 3),
            f"path_gap_percent{suffix}": round(100.0 * (path - kiss_path) / kiss_path, 2),
            f"kiss_icp_heading_deg{suffix}": round(kiss_yaw, 3),
            f"fusenav_heading_deg{suffix}": round(yaw, 3),
            f"heading_gap_deg{suffix}": round(yaw - kiss_yaw, 3),
            f"end_gap_m{suffix}": round(float(np.linalg.norm(end - kiss_end)), 3),
        }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
