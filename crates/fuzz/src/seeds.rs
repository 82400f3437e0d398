//! The seed inputs: the real KITTI fixtures (scans cut to their first
//! points, camera images downscaled, the calibration, pose and timestamp
//! files), the repository's configs and shipped checkpoints, and the
//! fusenav formats written by fusenav's own writers.

use std::path::{Path, PathBuf};

use fusenav_core::Pose;
use fusenav_kitti::sidecar::{sequence_info_to_text, SequenceInfo};
use fusenav_kitti::velodyne::BYTES_PER_POINT;
use fusenav_kitti::Scan;
use image::{DynamicImage, GrayImage, ImageFormat};

use crate::container::Parts;

/// Points kept of each real scan: small seeds make a million runs quick;
/// the parser's work does not depend on the length.
pub const SCAN_POINTS: usize = 1024;
/// Camera images are downscaled to this width (height keeps the aspect).
pub const IMAGE_WIDTH: u32 = 64;
/// Lines kept of the poses and times files.
pub const TEXT_LINES: usize = 40;

#[derive(Clone)]
pub struct Seeds {
    pub scans: Vec<Vec<u8>>,
    /// Downscaled camera images: RGB, grey, RGBA and 16-bit RGB.
    pub pngs: Vec<Vec<u8>>,
    /// 8x3 images for the file trees.
    pub tiny_pngs: Vec<Vec<u8>>,
    /// BEV grids, 64x64 grey PNGs of class indices (from real scans).
    pub bevs: Vec<Vec<u8>>,
    pub cam_to_cam: Vec<u8>,
    pub velo_to_cam: Vec<u8>,
    pub imu_to_velo: Vec<u8>,
    pub odometry_calibs: Vec<Vec<u8>>,
    pub object_calibs: Vec<Vec<u8>>,
    pub poses: Vec<Vec<u8>>,
    pub times: Vec<Vec<u8>>,
    pub raw_timestamps: Vec<Vec<u8>>,
    pub oxts: Vec<Vec<u8>>,
    pub sequence_json: Vec<Vec<u8>>,
    pub frames_jsonl: Vec<Vec<u8>>,
    pub synth_configs: Vec<Vec<u8>>,
    pub train_configs: Vec<Vec<u8>>,
    pub configs: Vec<Vec<u8>>,
    /// The shipped models: `network.json`, `config.json`, `model.bpk`.
    pub checkpoints: Vec<Parts>,
}

/// The repository's root (configs/, models/).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))
}

fn head_lines(bytes: &[u8], skip: usize, n: usize) -> Vec<u8> {
    let text = String::from_utf8_lossy(bytes);
    text.lines()
        .skip(skip)
        .take(n)
        .flat_map(|l| format!("{l}\n").into_bytes())
        .collect()
}

pub fn png_bytes(image: &DynamicImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut bytes), ImageFormat::Png)
        .expect("PNG encoding in memory");
    bytes
}

fn grey_png(width: u32, height: u32, pixels: Vec<u8>) -> Vec<u8> {
    png_bytes(&DynamicImage::ImageLuma8(
        GrayImage::from_raw(width, height, pixels).expect("pixel count"),
    ))
}

/// Three oxts records in the raw devkit's format (30 numbers: lat, lon,
/// alt, roll, pitch, yaw, velocities, accelerations, rates, accuracies,
/// status), as a drive of 2011-09-26 near Karlsruhe has them.
const OXTS: [&str; 3] = [
    "49.015003823272 8.4342971002335 116.43032836914 0.035752 0.00903 -2.6087069803847 -6.7835237048907 3.9591519394053 7.8531723234375 -0.063405186752295 0.25106 -0.18217036521436 0.15587418842411 9.4935138210599 0.36004627752303 0.53024082221958 9.5071538069837 -0.016001391018434 0.0066318917095074 -0.0050891926922453 -0.016110108624779 0.0062780453426437 -0.0052145802007359 0.49305415797833 0.053851648071345 4 10 4 4 0",
    "49.015004536212 8.4342869870004 116.42806243896 0.035713 0.009258 -2.6099427547218 -6.8046108024016 3.9377437698883 7.8612487573047 -0.039627498452398 0.2386 0.32193648791919 -0.082102946426698 9.5847606694712 0.29025993296467 -0.020564282632208 9.5960766271474 0.0053806048466339 0.0011548622306101 -0.01349218103718 0.0059305003211624 0.0012806620845613 -0.013323937283339 0.49305415797833 0.053851648071345 4 10 4 4 0",
    "49.015005247428 8.4342768624007 116.42542266846 0.035519 0.009361 -2.6112162734211 -6.8243001451099 3.9147693584513 7.8674564398452 -0.061924062186932 0.26394 -0.16640289567225 0.13219604547651 9.6103547566001 0.36123036593211 0.43148813733399 9.6236963152897 0.0034713838627412 -0.0022226932208981 -0.01282008591969 0.0035718669466227 -0.0021152283208461 -0.012668697232102 0.49305415797833 0.053851648071345 4 10 4 4 0",
];

/// Frame records of `frames.jsonl` as fusenav's generator writes them.
pub fn frame_record(index: usize) -> String {
    format!(
        r#"{{"index":{index},"light":"day","weather":"rain","severity":3,"traffic":"dense","dynamic_nearby":1,"objects":[{{"id":7,"class":"cyclist","moving":true,"center_m":[10.0,-2.0,-0.9],"size_m":[1.8,0.6,1.7],"yaw_rad":0.1,"velocity_mps":[5.0,0.2,0.0]}},{{"id":9,"class":"car","moving":false,"center_m":[22.5,4.0,-0.8],"size_m":[4.2,1.8,1.5],"yaw_rad":-3.1,"velocity_mps":[0.0,0.0,0.0]}}]}}"#
    )
}

impl Seeds {
    pub fn load() -> Result<Self, String> {
        let kitti = fusenav_kitti::fixtures::kitti_fixtures()?;
        let repo = repo_root();
        let date = kitti.join("raw/2011_09_26");
        let drive = date.join("2011_09_26_drive_unknown_sync");

        let mut scans = Vec::new();
        let mut bevs = Vec::new();
        for path in [0, 7, 13, 19]
            .iter()
            .map(|i| drive.join(format!("velodyne_points/data/{i:010}.bin")))
            .chain((0..2).map(|i| kitti.join(format!("object/training/velodyne/{i:06}.bin"))))
        {
            let bytes = read(&path)?;
            if bevs.len() < 2 {
                let scan = Scan::from_bytes(&path, &bytes).map_err(|e| e.to_string())?;
                let grid = fusenav_data::bev::occupancy_from_scans([(Pose::identity(), &scan)]);
                bevs.push(grey_png(
                    fusenav_kitti::sidecar::BEV_COLS as u32,
                    fusenav_kitti::sidecar::BEV_ROWS as u32,
                    grid.cells.iter().map(|&c| c as u8).collect(),
                ));
            }
            scans.push(bytes[..(SCAN_POINTS * BYTES_PER_POINT).min(bytes.len())].to_vec());
        }
        scans.push(Vec::new());
        // A BEV with an invalid class and one of the wrong size.
        bevs.push(grey_png(
            64,
            64,
            (0..64 * 64).map(|i| (i % 4) as u8).collect(),
        ));
        bevs.push(grey_png(32, 32, vec![0; 32 * 32]));

        let mut pngs = Vec::new();
        let mut tiny_pngs = Vec::new();
        for path in [
            drive.join("image_02/data/0000000000.png"),
            drive.join("image_02/data/0000000012.png"),
            kitti.join("object/training/image_2/000000.png"),
            kitti.join("object/training/image_2/000001.png"),
        ] {
            let image = fusenav_kitti::image::read_image(&path).map_err(|e| e.to_string())?;
            let height = (image.height() * IMAGE_WIDTH).div_ceil(image.width());
            let small = DynamicImage::ImageRgb8(image::imageops::resize(
                &image,
                IMAGE_WIDTH,
                height,
                image::imageops::FilterType::Triangle,
            ));
            pngs.push(png_bytes(&small));
            if tiny_pngs.is_empty() {
                pngs.push(png_bytes(&DynamicImage::ImageLuma8(small.to_luma8())));
                pngs.push(png_bytes(&DynamicImage::ImageRgba8(small.to_rgba8())));
                pngs.push(png_bytes(&DynamicImage::ImageRgb16(
                    small
                        .resize_exact(32, 10, image::imageops::FilterType::Nearest)
                        .to_rgb16(),
                )));
            }
            tiny_pngs.push(png_bytes(&small.resize_exact(
                8,
                3,
                image::imageops::FilterType::Nearest,
            )));
        }

        let cam_to_cam = read(&date.join("calib_cam_to_cam.txt"))?;
        let velo_to_cam = read(&date.join("calib_velo_to_cam.txt"))?;
        let imu_to_velo = read(&date.join("calib_imu_to_velo.txt"))?;
        let object_calibs = (0..2)
            .map(|i| read(&kitti.join(format!("object/training/calib/{i:06}.txt"))))
            .collect::<Result<Vec<_>, _>>()?;
        let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        let raw_calib = fusenav_kitti::calib::parse_raw_calib(
            Path::new("calib_cam_to_cam.txt"),
            &text(&cam_to_cam),
            Path::new("calib_velo_to_cam.txt"),
            &text(&velo_to_cam),
        )
        .map_err(|e| e.to_string())?;
        let object_calib = fusenav_kitti::calib::parse_object_calib(
            Path::new("000000.txt"),
            &text(&object_calibs[0]),
        )
        .map_err(|e| e.to_string())?;
        let odometry_calibs = vec![
            raw_calib.to_odometry_text().into_bytes(),
            object_calib.to_odometry_text().into_bytes(),
        ];

        let poses_dir = kitti.join("odometry/poses");
        let poses = vec![
            head_lines(&read(&poses_dir.join("00.txt"))?, 0, TEXT_LINES),
            head_lines(&read(&poses_dir.join("04.txt"))?, 100, TEXT_LINES),
            head_lines(&read(&poses_dir.join("10.txt"))?, 500, TEXT_LINES),
        ];
        let times_dir = kitti.join("odometry/sequences");
        let times = vec![
            head_lines(&read(&times_dir.join("00/times.txt"))?, 0, TEXT_LINES),
            head_lines(&read(&times_dir.join("04/times.txt"))?, 200, TEXT_LINES),
        ];
        let raw_timestamps = vec![
            (0..20)
                .map(|i| format!("2011-09-26 13:02:{:012.9}\n", 25.964389445 + i as f64 * 0.1036))
                .collect::<String>()
                .into_bytes(),
            b"2011-09-26 13:02:59.964389445\n2011-09-26 13:03:00.074054742\n2011-12-31 23:59:59.999999999\n2012-01-01 00:00:00.100000000\n"
                .to_vec(),
        ];
        let oxts = OXTS.iter().map(|l| format!("{l}\n").into_bytes()).collect();

        let configs_dir = repo.join("configs");
        let mut synth_configs = Vec::new();
        let mut train_configs = Vec::new();
        let mut configs = Vec::new();
        let mut names: Vec<PathBuf> = std::fs::read_dir(&configs_dir)
            .map_err(|e| format!("{}: {e}", configs_dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        names.sort();
        for path in names {
            let bytes = read(&path)?;
            let name = path.file_name().unwrap().to_string_lossy();
            if name.starts_with("synth") {
                synth_configs.push(bytes.clone());
            } else {
                train_configs.push(bytes.clone());
            }
            configs.push(bytes);
        }
        let quick = fusenav_synth::SynthConfig::from_toml(
            Path::new("synth_quick.toml"),
            &text(&synth_configs[synth_configs.len() - 1]),
        )
        .map_err(|e| e.to_string())?;
        let info = SequenceInfo {
            generator: "fusenav-synth".into(),
            version: "0.1.0".into(),
            seed: 7,
            options: serde_json::to_value(&quick).map_err(|e| e.to_string())?,
        };
        let sequence_json = vec![sequence_info_to_text(Path::new("sequence.json"), &info)
            .map_err(|e| e.to_string())?
            .into_bytes()];
        let frames_jsonl = vec![
            (0..4).map(|i| frame_record(i) + "\n").collect::<String>().into_bytes(),
            format!(
                "{}\n{}\n",
                frame_record(0),
                frame_record(1).replace(
                    r#""objects":[{"#,
                    r#""expert":{"reason":"following","speed_mps":8.0,"road_speed_mps":13.9,"light":["red",35.0],"lead":[12.0,7.5]},"objects":[{"#
                )
            )
            .into_bytes(),
        ];

        let mut checkpoints = Vec::new();
        let models = repo.join("models");
        let mut dirs: Vec<PathBuf> = std::fs::read_dir(&models)
            .map_err(|e| format!("{}: {e}", models.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("network.json").is_file())
            .collect();
        dirs.sort();
        for dir in dirs {
            let mut parts = Parts::new();
            for name in ["network.json", "config.json", "model.bpk"] {
                parts.push((name.to_string(), read(&dir.join(name))?));
            }
            checkpoints.push(parts);
        }
        if checkpoints.is_empty() {
            return Err(format!("{}: no checkpoint folders", models.display()));
        }
        Ok(Self {
            scans,
            pngs,
            tiny_pngs,
            bevs,
            cam_to_cam,
            velo_to_cam,
            imu_to_velo,
            odometry_calibs,
            object_calibs,
            poses,
            times,
            raw_timestamps,
            oxts,
            sequence_json,
            frames_jsonl,
            synth_configs,
            train_configs,
            configs,
            checkpoints,
        })
    }

    /// What the report says about the seeds' sizes.
    pub fn describe(&self) -> String {
        let sizes = |v: &[Vec<u8>]| v.iter().map(Vec::len).max().unwrap_or(0);
        let image_sizes: Vec<String> = self
            .pngs
            .iter()
            .chain(&self.tiny_pngs)
            .chain(&self.bevs)
            .filter_map(|b| fusenav_kitti::image::png_size(Path::new("seed.png"), b).ok())
            .map(|s| s.to_string())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        format!(
            "seeds: {} scans of up to {SCAN_POINTS} points, PNG images {}, poses/times of {TEXT_LINES} lines, {} configs, {} checkpoints (model.bpk up to {} bytes)",
            self.scans.len(),
            image_sizes.join(", "),
            self.configs.len(),
            self.checkpoints.len(),
            self.checkpoints
                .iter()
                .flat_map(|c| c.iter().map(|(_, b)| b.len()))
                .max()
                .unwrap_or(0),
        ) + &format!(", text seeds up to {} bytes", sizes(&self.poses))
    }
}
