//! The `fusenav` binary end to end: real fixtures in, reports out; broken
//! input gives exit code 1 and an error naming the file, never a panic.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixtures() -> PathBuf {
    fusenav_kitti::fixtures::kitti_fixtures().unwrap_or_else(|msg| panic!("{msg}"))
}

fn fusenav(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fusenav"))
        .args(args)
        .output()
        .expect("the fusenav binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A writable two-frame copy of the raw fixture drive.
fn small_raw_copy(dir: &Path) -> PathBuf {
    let src = fixtures().join("raw/2011_09_26");
    let date = dir.join("2011_09_26");
    let drive = date.join("2011_09_26_drive_unknown_sync");
    for name in ["calib_cam_to_cam.txt", "calib_velo_to_cam.txt"] {
        fs::create_dir_all(&date).unwrap();
        fs::copy(src.join(name), date.join(name)).unwrap();
    }
    for (sub, ext) in [("image_02/data", "png"), ("velodyne_points/data", "bin")] {
        fs::create_dir_all(drive.join(sub)).unwrap();
        for i in 0..2 {
            let name = format!("{i:010}.{ext}");
            let from = src
                .join("2011_09_26_drive_unknown_sync")
                .join(sub)
                .join(&name);
            fs::copy(from, drive.join(sub).join(&name)).unwrap();
        }
    }
    drive
}

#[test]
fn inspect_reports_the_raw_fixture() {
    let out = fusenav(&["inspect".as_ref(), fixtures().join("raw").as_os_str()]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        stdout.contains("raw sequence 2011_09_26_drive_unknown_sync: 20 frames"),
        "{stdout}"
    );
    assert!(stdout.contains("1242x375"), "{stdout}");
    assert!(
        stdout.contains("of those within 35 deg azimuth: 99.9"),
        "{stdout}"
    );
    assert!(
        text(&out.stderr).contains("10 Hz"),
        "the assumed rate is said once"
    );
}

#[test]
fn broken_input_fails_cleanly_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let drive = small_raw_copy(dir.path());
    let scan = drive.join("velodyne_points/data/0000000001.bin");
    let bytes = fs::read(&scan).unwrap();
    fs::write(&scan, &bytes[..bytes.len() - 3]).unwrap();
    let out = fusenav(&["inspect".as_ref(), drive.as_os_str()]);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("0000000001.bin: scan of"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");

    let out = fusenav(&["inspect".as_ref(), dir.path().join("nowhere").as_os_str()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("nowhere: no such folder"));
}

#[test]
fn convert_then_inspect() {
    let dir = tempfile::tempdir().unwrap();
    let drive = small_raw_copy(dir.path());
    let root = dir.path().join("odometry");
    let out = fusenav(&[
        "convert".as_ref(),
        drive.as_os_str(),
        root.as_os_str(),
        "--sequence".as_ref(),
        "07".as_ref(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = fusenav(&["inspect".as_ref(), root.as_os_str()]);
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("odometry sequence 07: 2 frames"),
        "{stdout}"
    );
}

#[test]
fn run_with_video_writes_a_picture_of_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let drive = small_raw_copy(dir.path());
    let (out_dir, video) = (dir.path().join("out"), dir.path().join("video"));
    let out = fusenav(&[
        "run".as_ref(),
        drive.as_os_str(),
        "--model".as_ref(),
        "models/full".as_ref(),
        "--out".as_ref(),
        out_dir.as_os_str(),
        "--video".as_ref(),
        video.as_os_str(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let lines = fs::read_to_string(out_dir.join("frames.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 2);
    for i in 0..2 {
        let picture = image::open(video.join(format!("{i:06}.png")))
            .unwrap()
            .to_rgb8();
        // The camera image above the bird's-eye view (384 px) and the chart.
        assert_eq!(picture.dimensions(), (1242, 375 + 384));
        let camera_pixel = picture.get_pixel(600, 200).0;
        assert_ne!(camera_pixel, [20, 20, 24], "the camera image is drawn");
    }
}

#[test]
fn model_summary_writes_the_memory_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = fusenav(&[
        "model".as_ref(),
        "summary".as_ref(),
        "--variant".as_ref(),
        "full".as_ref(),
        "--repeats".as_ref(),
        "2".as_ref(),
        "--out".as_ref(),
        dir.path().as_os_str(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let json: serde_json::Value =
        serde_json::from_slice(&fs::read(dir.path().join("memory.json")).unwrap()).unwrap();
    let summary = &json[0]["summary"];
    assert_eq!(json[0]["variant"], "full");
    assert_eq!(summary["modules"].as_array().unwrap().len(), 5);
    let total = summary["total"]["peak_bytes"].as_u64().unwrap();
    assert!(
        total > 1_000_000,
        "a streaming step allocates megabytes, not {total} bytes"
    );
    assert!(fs::read_to_string(dir.path().join("memory.md"))
        .unwrap()
        .contains("| total (streaming step) | 429743 |"));
    let chart = image::open(dir.path().join("memory.png")).unwrap();
    assert!(chart.width() > 100);
}

#[test]
fn unknown_names_are_rejected_with_the_possible_values() {
    let out = fusenav(&[
        "eval".as_ref(),
        "--model".as_ref(),
        "cv".as_ref(),
        "--part".as_ref(),
        "training".as_ref(),
    ]);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("invalid value 'training' for '--part <PART>'"),
        "{stderr}"
    );
    assert!(
        stderr.contains("[possible values: train, val, test]"),
        "{stderr}"
    );

    let out = fusenav(&[
        "model".as_ref(),
        "summary".as_ref(),
        "--variant".as_ref(),
        "fullest".as_ref(),
    ]);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(
            "[possible values: full, no-transformer, plain-pointnet, fixed-fusion, \
             no-temporal, camera-only, lidar-only]"
        ),
        "{stderr}"
    );
}

/// The default config and the configs named from `configs/` are the
/// repository's when the working directory has none; a missing input names
/// both places tried.
#[test]
fn configs_are_found_from_another_working_directory() {
    let dir = tempfile::tempdir().unwrap();
    let repository = Path::new(env!("CARGO_MANIFEST_DIR"));
    let run = |args: &[&std::ffi::OsStr]| {
        Command::new(env!("CARGO_BIN_EXE_fusenav"))
            .args(args)
            .current_dir(dir.path())
            .output()
            .expect("the fusenav binary runs")
    };
    // No KITTI poses where --kitti-odometry points: synth stops once it has
    // read its default config, before generating anything.
    let out = run(&[
        "synth".as_ref(),
        "--out".as_ref(),
        dir.path().join("out").as_os_str(),
        "--kitti-odometry".as_ref(),
        dir.path().join("no-kitti").as_os_str(),
    ]);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let config = repository.join("configs/synth_default.toml");
    assert!(
        stderr.contains(&format!(
            "{}: its sequences drive real KITTI trajectories",
            config.display()
        )),
        "{stderr}"
    );

    // The training config is found; its dataset root is not.
    let out = run(&[
        "train".as_ref(),
        "--config".as_ref(),
        "configs/train_full.toml".as_ref(),
        "--data".as_ref(),
        "nowhere".as_ref(),
    ]);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    for tried in [dir.path().join("nowhere"), repository.join("nowhere")] {
        assert!(stderr.contains(&tried.display().to_string()), "{stderr}");
    }
    assert!(!dir.path().join("runs").exists(), "nothing was written");
}
