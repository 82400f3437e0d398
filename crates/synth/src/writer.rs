//! Output in the KITTI odometry layout plus the fusenav sidecar. Every file
//! is written atomically; a frame is done when its image, scan and BEV grid
//! all exist, so a run that stopped anywhere resumes at the first frame
//! that is not, and writes the same bytes an uninterrupted run would have.

use std::path::{Path, PathBuf};

use fusenav_kitti::calib::format_sci_digits;
use fusenav_kitti::image::write_png;
use fusenav_kitti::poses::write_poses;
use fusenav_kitti::sidecar::{
    bev_path, frames_path, sequence_info_path, sequence_info_to_text, write_bev, write_frames,
    write_sequence_info, FrameRecord, SequenceInfo,
};
use fusenav_kitti::velodyne::write_scan;

use crate::error::{Result, SynthError};
use crate::sequence::{FrameOutput, SequenceRenderer};

pub const GENERATOR: &str = "fusenav-synth";

pub struct SequenceWriter {
    pub dir: PathBuf,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SynthError + '_ {
    move |e| SynthError::io(path, e)
}

impl SequenceWriter {
    pub fn image_path(&self, index: usize) -> PathBuf {
        self.dir.join("image_2").join(format!("{index:06}.png"))
    }

    pub fn scan_path(&self, index: usize) -> PathBuf {
        self.dir.join("velodyne").join(format!("{index:06}.bin"))
    }

    /// Opens `out_root/sequences/{id}` for `renderer`'s sequence: refuses a
    /// folder made with other options, then writes the per-sequence files
    /// (calibration, times, poses, sidecar records), which are the same
    /// bytes on every run.
    pub fn open(
        out_root: &Path,
        renderer: &SequenceRenderer,
        records: &[FrameRecord],
    ) -> Result<Self> {
        let dir = out_root.join("sequences").join(&renderer.sequence.id);
        let info_path = sequence_info_path(&dir);
        let info = sequence_info(renderer)?;
        if info_path.exists() {
            let existing = std::fs::read_to_string(&info_path).map_err(io(&info_path))?;
            if existing != sequence_info_to_text(&info_path, &info)? {
                return Err(SynthError::OptionsChanged { path: info_path });
            }
        } else {
            write_sequence_info(&info_path, &info)?;
        }
        let calib_path = dir.join("calib.txt");
        fusenav_core::atomic::write(
            &calib_path,
            renderer.calibration.to_odometry_text().as_bytes(),
        )
        .map_err(io(&calib_path))?;
        let times: String = renderer
            .trajectory
            .times
            .iter()
            .map(|&t| format_sci_digits(t, 6) + "\n")
            .collect();
        let times_path = dir.join("times.txt");
        fusenav_core::atomic::write(&times_path, times.as_bytes()).map_err(io(&times_path))?;
        let poses_path = out_root
            .join("poses")
            .join(format!("{}.txt", renderer.sequence.id));
        write_poses(
            &poses_path,
            &renderer
                .trajectory
                .cam0_poses(&renderer.calibration.cam0_from_velo()),
        )?;
        write_frames(&frames_path(&dir), records)?;
        Ok(Self { dir })
    }

    pub fn frame_done(&self, index: usize) -> bool {
        self.image_path(index).is_file()
            && self.scan_path(index).is_file()
            && bev_path(&self.dir, index).is_file()
    }

    /// Writes a frame's files; returns the bytes written.
    pub fn write_frame(&self, index: usize, frame: &FrameOutput) -> Result<u64> {
        let (image, scan, bev) = (
            self.image_path(index),
            self.scan_path(index),
            bev_path(&self.dir, index),
        );
        let (png, rest) = rayon::join(
            || write_png(&image, &frame.render.image),
            || write_scan(&scan, &frame.scan).and_then(|()| write_bev(&bev, &frame.bev)),
        );
        png?;
        rest?;
        [image, scan, bev].iter().try_fold(0, |total, path| {
            Ok(total + std::fs::metadata(path).map_err(io(path))?.len())
        })
    }
}

fn sequence_info(renderer: &SequenceRenderer) -> Result<SequenceInfo> {
    let options = serde_json::json!({
        "camera": renderer.config.camera,
        "lidar": renderer.config.lidar,
        "lights": renderer.config.lights,
        "sequence": renderer.sequence,
        "source": renderer.source_description(),
    });
    Ok(SequenceInfo {
        generator: GENERATOR.into(),
        version: env!("CARGO_PKG_VERSION").into(),
        seed: renderer.config.seed,
        options,
    })
}
