//! Every reader of fusenav as a fuzz target: how its inputs are made
//! (mutated seeds, sometimes arbitrary bytes) and what is run on them (the
//! in-memory parser the path reader calls, then what opening a sequence
//! does with the result).

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use burn::prelude::*;
use fusenav_core::ImageSize;
use fusenav_kitti::calib::{
    parse_object_calib, parse_odometry_calib, parse_raw_calib, parse_raw_velo_from_imu, Calibration,
};
use fusenav_kitti::dataset::DatasetConfig;
use fusenav_kitti::error::text_from_bytes;
use fusenav_kitti::image::{decode_png, png_size};
use fusenav_kitti::oxts::{imu_poses, parse_oxts};
use fusenav_kitti::poses::{parse_pose_matrices, parse_poses, path_length, poses_to_text};
use fusenav_kitti::sidecar::{
    frames_to_text, parse_bev, parse_frames, parse_sequence_info, sequence_info_to_text,
};
use fusenav_kitti::times::{parse_raw_timestamps_with, parse_times_with, TimeCheck};
use fusenav_kitti::velodyne::check_size;
use fusenav_kitti::{Scan, VeloPoint};

use crate::container::{self, Parts};
use crate::mutate::{mutate, Kind, NUMBERS};
use crate::rng::Rng;
use crate::seeds::Seeds;
use crate::tree;

pub type Generate = Box<dyn Fn(&mut Rng) -> Vec<u8>>;
/// Runs the reader on an input; true when the reader accepted it (the
/// share accepted tells how deep the mutations get).
pub type Run = Box<dyn Fn(&[u8]) -> bool>;
/// A text reader's parser: true when it accepted the text.
type Parse = Box<dyn Fn(&Path, &str) -> bool>;

pub struct Target {
    pub name: &'static str,
    pub about: &'static str,
    /// Slow readers (a checkpoint builds a network) get `--slow-executions`.
    pub slow: bool,
    pub generate: Generate,
    pub run: Run,
}

fn tokens(list: &[&str]) -> Vec<Vec<u8>> {
    list.iter().map(|t| t.as_bytes().to_vec()).collect()
}

/// Inputs for a one-file reader: a mutated seed, or once in 32 arbitrary
/// bytes (for text readers, half of those a jumble of the format's tokens).
fn one_file(seeds: Vec<Vec<u8>>, kind: Kind, dictionary: Vec<Vec<u8>>) -> Generate {
    Box::new(move |rng| {
        if rng.one_in(32) {
            return arbitrary(rng, kind, &dictionary);
        }
        let mut input = rng.pick(&seeds).clone();
        mutate(rng, &mut input, kind, &seeds, &dictionary);
        input
    })
}

pub fn arbitrary(rng: &mut Rng, kind: Kind, dictionary: &[Vec<u8>]) -> Vec<u8> {
    if kind == Kind::Text && rng.one_in(2) {
        let mut out = Vec::new();
        for _ in 0..rng.below(40) {
            match rng.below(4) {
                0 if !dictionary.is_empty() => {
                    out.extend_from_slice(rng.pick(dictionary).as_slice())
                }
                1 => out.extend_from_slice(rng.pick(NUMBERS).as_bytes()),
                2 => out.push(*rng.pick(b" \n\t:,=\"")),
                _ => out.extend((0..rng.below(8)).map(|_| rng.between(0x20, 0x7e) as u8)),
            }
        }
        out
    } else {
        let max = if rng.one_in(4) { 4096 } else { 256 };
        let n = rng.below(max);
        rng.bytes(n)
    }
}

fn text(path: &Path, bytes: &[u8]) -> Option<String> {
    text_from_bytes(path, bytes.to_vec()).ok()
}

/// What opening and inspecting a sequence does with a calibration.
fn use_calibration(calib: &Calibration) {
    let projection = calib.projection(2, ImageSize::new(1242, 375));
    let _ = projection.project([10.0, 1.0, -0.5]);
    let _ = projection.resized(ImageSize::new(416, 128));
    let _ = calib.cam0_from_velo();
    let _ = parse_odometry_calib(Path::new("again.txt"), &calib.to_odometry_text());
}

const CALIB_KEYS: &[&str] = &[
    "P0:",
    "P1:",
    "P2:",
    "P3:",
    "Tr:",
    "R0_rect:",
    "Tr_velo_to_cam:",
    "Tr_imu_to_velo:",
    "P_rect_00:",
    "P_rect_01:",
    "P_rect_02:",
    "P_rect_03:",
    "R_rect_00:",
    "S_rect_02:",
    "R:",
    "T:",
    "K_00:",
    "D_00:",
    "calib_time:",
    ":",
    " ",
    "\n",
    "delta_f:",
    "delta_c:",
];

const JSON_TOKENS: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    ",",
    ":",
    "\"",
    "null",
    "true",
    "false",
    "\"index\"",
    "\"light\"",
    "\"objects\"",
    "\"expert\"",
    "\"severity\"",
    "\"night\"",
    "\"fog\"",
    "\"dense\"",
    "\"car\"",
    "\"kind\"",
    "\"variant\"",
    "\"fusion\"",
    "\"transfuser\"",
    "\\u0000",
    "\\ud800",
    "1e400",
    "\n",
];

const TOML_TOKENS: &[&str] = &[
    "[",
    "]",
    "[[",
    "]]",
    "=",
    "\"",
    "'",
    "\n",
    "#",
    "{",
    "}",
    ",",
    ".",
    "true",
    "false",
    "[model]",
    "[dataset]",
    "[recipe]",
    "[camera]",
    "[lidar]",
    "[[sequence]]",
    "[[sequence.scenario]]",
    "split",
    "custom",
    "kind",
    "variant",
    "frames",
    "severity",
    "batch_size",
    "learning_rate",
    "scale",
    "beams",
    "1979-05-27T07:32:00Z",
    "inf",
    "nan",
    "\"\"\"",
    "'''",
    "\\u0000",
];

pub fn all(seeds: &Seeds, scratch: &Path) -> Vec<Target> {
    let mut targets = Vec::new();
    let mut text_target = |name: &'static str,
                           about: &'static str,
                           seeds: Vec<Vec<u8>>,
                           dictionary: &[&str],
                           file: &'static str,
                           parse: Parse| {
        let path = PathBuf::from(format!("fuzz/{file}"));
        targets.push(Target {
            name,
            about,
            slow: false,
            generate: one_file(seeds, Kind::Text, tokens(dictionary)),
            run: Box::new(move |b| text(&path, b).is_some_and(|t| parse(&path, &t))),
        });
    };

    let velo_text = String::from_utf8_lossy(&seeds.velo_to_cam).into_owned();
    text_target(
        "calib_cam_to_cam",
        "raw `calib_cam_to_cam.txt` (`parse_raw_calib`)",
        vec![seeds.cam_to_cam.clone()],
        CALIB_KEYS,
        "calib_cam_to_cam.txt",
        Box::new(move |path, t| {
            parse_raw_calib(path, t, Path::new("velo.txt"), &velo_text)
                .map(|c| use_calibration(&c))
                .is_ok()
        }),
    );
    let cam_text = String::from_utf8_lossy(&seeds.cam_to_cam).into_owned();
    text_target(
        "calib_velo_to_cam",
        "raw `calib_velo_to_cam.txt` (`parse_raw_calib`)",
        vec![seeds.velo_to_cam.clone()],
        CALIB_KEYS,
        "calib_velo_to_cam.txt",
        Box::new(move |path, t| {
            parse_raw_calib(Path::new("cam.txt"), &cam_text, path, t)
                .map(|c| use_calibration(&c))
                .is_ok()
        }),
    );
    text_target(
        "calib_imu_to_velo",
        "raw `calib_imu_to_velo.txt` (`parse_raw_velo_from_imu`)",
        vec![seeds.imu_to_velo.clone()],
        CALIB_KEYS,
        "calib_imu_to_velo.txt",
        Box::new(|path, t| {
            parse_raw_velo_from_imu(path, t)
                .map(|pose| pose.inverse() * pose)
                .is_ok()
        }),
    );
    text_target(
        "odometry_calib",
        "odometry `calib.txt` (`parse_odometry_calib`)",
        seeds.odometry_calibs.clone(),
        CALIB_KEYS,
        "calib.txt",
        Box::new(|path, t| {
            parse_odometry_calib(path, t)
                .map(|c| use_calibration(&c))
                .is_ok()
        }),
    );
    text_target(
        "object_calib",
        "object `calib/%06d.txt` (`parse_object_calib`)",
        seeds.object_calibs.clone(),
        CALIB_KEYS,
        "000000.txt",
        Box::new(|path, t| {
            parse_object_calib(path, t)
                .map(|c| use_calibration(&c))
                .is_ok()
        }),
    );
    text_target(
        "poses",
        "`poses/NN.txt` (`parse_poses`, `parse_pose_matrices`)",
        seeds.poses.clone(),
        &[" ", "\n", "1", "0"],
        "00.txt",
        Box::new(|path, t| {
            let _ = parse_pose_matrices(path, t);
            parse_poses(path, t)
                .map(|poses| {
                    let _ = path_length(&poses);
                    let _ = fusenav_kitti::poses::travelled_distances(&poses);
                    let _ = poses_to_text(&poses);
                })
                .is_ok()
        }),
    );
    text_target(
        "times",
        "odometry `times.txt` (`parse_times_with`, strict and lenient)",
        seeds.times.clone(),
        &["\n", " ", "e+01", "-"],
        "times.txt",
        Box::new(|path, t| {
            let _ = parse_times_with(path, t, TimeCheck::Strict);
            parse_times_with(path, t, TimeCheck::Lenient)
                .map(|times| assert!(times.secs.iter().all(|s| s.is_finite())))
                .is_ok()
        }),
    );
    text_target(
        "raw_timestamps",
        "raw `timestamps.txt` (`parse_raw_timestamps_with`, strict and lenient)",
        seeds.raw_timestamps.clone(),
        &[
            "\n",
            " ",
            "-",
            ":",
            ".",
            "2011-09-26",
            "13:02:25",
            "9999-12-31",
            "0000-01-01",
            "262143-12-31",
        ],
        "timestamps.txt",
        Box::new(|path, t| {
            let _ = parse_raw_timestamps_with(path, t, TimeCheck::Strict);
            parse_raw_timestamps_with(path, t, TimeCheck::Lenient)
                .map(|times| assert!(times.secs.iter().all(|s| s.is_finite())))
                .is_ok()
        }),
    );
    let first_oxts = parse_oxts(
        Path::new("oxts.txt"),
        &String::from_utf8_lossy(&seeds.oxts[0]),
    )
    .expect("the oxts seed parses");
    text_target(
        "oxts",
        "raw `oxts/data/%010d.txt` (`parse_oxts`, then `imu_poses`)",
        seeds.oxts.clone(),
        &[" ", "\n", "90", "-90", "180"],
        "0000000000.txt",
        Box::new(move |path, t| {
            parse_oxts(path, t)
                .map(|record| {
                    let _ = imu_poses(&[first_oxts, record]);
                    let _ = imu_poses(&[record, first_oxts]);
                })
                .is_ok()
        }),
    );
    text_target(
        "sequence_json",
        "sidecar `fusenav/sequence.json` (`parse_sequence_info`)",
        seeds.sequence_json.clone(),
        JSON_TOKENS,
        "sequence.json",
        Box::new(|path, t| {
            parse_sequence_info(path, t)
                .map(|info| sequence_info_to_text(path, &info))
                .is_ok()
        }),
    );
    text_target(
        "frames_jsonl",
        "sidecar `fusenav/frames.jsonl` (`parse_frames`)",
        seeds.frames_jsonl.clone(),
        JSON_TOKENS,
        "frames.jsonl",
        Box::new(|path, t| {
            parse_frames(path, t)
                .map(|frames| frames_to_text(path, &frames))
                .is_ok()
        }),
    );
    text_target(
        "synth_config",
        "`fusenav_synth::SynthConfig` TOML (`from_toml`: parse and validate)",
        seeds.synth_configs.clone(),
        TOML_TOKENS,
        "synth.toml",
        Box::new(|path, t| fusenav_synth::SynthConfig::from_toml(path, t).is_ok()),
    );
    text_target(
        "train_config",
        "`fusenav_train::TrainConfig` TOML (`from_toml`)",
        seeds.train_configs.clone(),
        TOML_TOKENS,
        "train.toml",
        Box::new(|path, t| fusenav_train::TrainConfig::from_toml(path, t).is_ok()),
    );
    text_target(
        "dataset_config",
        "the `[dataset]` table of any config (`DatasetConfig::from_toml`)",
        seeds.configs.clone(),
        TOML_TOKENS,
        "config.toml",
        Box::new(|path, t| {
            DatasetConfig::from_toml(path, t)
                .map(|config| config.window.valid_frames(100).count())
                .is_ok()
        }),
    );

    targets.insert(
        0,
        Target {
            name: "velodyne",
            about: "Velodyne scans (`Scan::from_bytes`, the checks `read_scan` makes)",
            slow: false,
            generate: one_file(seeds.scans.clone(), Kind::Binary, Vec::new()),
            run: Box::new(|b| {
                let path = Path::new("fuzz/0000000000.bin");
                let _ = check_size(path, b.len() as u64);
                let Ok(scan) = Scan::from_bytes(path, b) else {
                    return false;
                };
                assert!(scan.points.iter().all(VeloPoint::is_finite));
                assert_eq!(scan.points.len() + scan.dropped_non_finite, b.len() / 16);
                let _ = scan.to_bytes();
                true
            }),
        },
    );
    let png_tokens = tokens(&["IHDR", "IDAT", "IEND", "PLTE", "tRNS", "acTL", "fcTL"]);
    targets.insert(
        1,
        Target {
            name: "png",
            about: "camera images (`decode_png`, the header reader `png_size`)",
            slow: false,
            generate: one_file(seeds.pngs.clone(), Kind::Png, png_tokens.clone()),
            run: Box::new(|b| {
                let path = Path::new("fuzz/0000000000.png");
                let header = png_size(path, b);
                let Ok(image) = decode_png(path, b) else {
                    return false;
                };
                let size = header.expect("a decoded PNG has a header");
                assert_eq!((image.width(), image.height()), (size.width, size.height));
                true
            }),
        },
    );
    targets.push(Target {
        name: "bev",
        about: "sidecar `fusenav/bev/%06d.png` (`parse_bev`)",
        slow: false,
        generate: one_file(seeds.bevs.clone(), Kind::Png, png_tokens),
        run: Box::new(|b| {
            parse_bev(Path::new("fuzz/000000.png"), b)
                .map(|grid| assert_eq!(grid.cells.len(), 64 * 64))
                .is_ok()
        }),
    });
    targets.push(checkpoint_target(seeds, scratch.join("checkpoint")));
    targets.push(tree::target(seeds, scratch.join("tree")));
    targets
}

/// A checkpoint folder with one of its three files mutated (or missing,
/// or arbitrary bytes), loaded with `Network::load`.
fn checkpoint_target(seeds: &Seeds, dir: PathBuf) -> Target {
    let checkpoints = seeds.checkpoints.clone();
    let json = tokens(JSON_TOKENS);
    let generate: Generate = Box::new(move |rng| {
        let mut parts: Parts = rng.pick(&checkpoints).clone();
        let which = *rng.pick(&[0, 1, 1, 1, 2, 2]);
        match rng.below(16) {
            0 => {
                parts.remove(which);
            }
            1 => parts[which].1 = arbitrary(rng, Kind::Binary, &json),
            _ => {
                let kind = if which == 2 { Kind::Binary } else { Kind::Text };
                let others: Vec<Vec<u8>> = checkpoints.iter().map(|c| c[which].1.clone()).collect();
                mutate(rng, &mut parts[which].1, kind, &others, &json);
            }
        }
        container::encode(&parts)
    });
    let device = Device::flex();
    // What is on disk in `dir`: only files that changed are written again.
    let written: RefCell<Parts> = RefCell::new(Vec::new());
    let run: Run = Box::new(move |b| {
        let Some(parts) = container::decode(b) else {
            return false;
        };
        std::fs::create_dir_all(&dir).expect("the checkpoint scratch folder");
        let mut written = written.borrow_mut();
        for name in ["network.json", "config.json", "model.bpk"] {
            let path = dir.join(name);
            let now = parts.iter().find(|(n, _)| n == name);
            let before = written.iter().find(|(n, _)| n == name);
            if now.map(|p| &p.1) != before.map(|p| &p.1) {
                match now {
                    Some((_, bytes)) => {
                        std::fs::write(&path, bytes).expect("writing a checkpoint file")
                    }
                    None => {
                        let _ = std::fs::remove_file(&path);
                    }
                }
            }
        }
        *written = parts;
        drop(written);
        fusenav_model::Network::load(&dir, &device).is_ok()
    });
    Target {
        name: "checkpoint",
        about: "checkpoint folders (`fusenav_model::Network::load`: network.json, config.json, model.bpk)",
        slow: true,
        generate,
        run,
    }
}
