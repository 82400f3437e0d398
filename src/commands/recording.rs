//! `fusenav run --rrd FILE` (the `rerun` feature): a Rerun recording of the
//! run, on the timelines `frame` and `time`: the camera image with the
//! projected points and both paths (`camera/...`), the point cloud and the
//! paths in the ego frame (`ego/...`), the bird's-eye view with the
//! predicted BEV grid (`bev`), and each sensor's reliability and fusion
//! weight (`weights/...`). Open it with `rerun FILE`.

use std::path::Path;

use anyhow::Context;
use fusenav_eval::bev_colours::range_colour;
use fusenav_eval::draw::{GROUND_Z_M, PREDICTED, TRUTH};
use fusenav_runtime::FrameOutput;
use image::{Rgb, RgbImage};

use super::video::Scene;

pub struct Recording {
    stream: rerun::RecordingStream,
}

fn colour(c: Rgb<u8>) -> rerun::Color {
    rerun::Color::from_rgb(c[0], c[1], c[2])
}

fn image(picture: &RgbImage) -> rerun::Image {
    rerun::Image::from_rgb24(
        picture.as_raw().clone(),
        [picture.width(), picture.height()],
    )
}

impl Recording {
    pub fn new(path: &Path) -> anyhow::Result<Self> {
        let stream = rerun::RecordingStreamBuilder::new("fusenav")
            .save(path)
            .with_context(|| format!("creating the Rerun recording {}", path.display()))?;
        Ok(Self { stream })
    }

    /// Logs `output`'s frame, whose scene is `scene`.
    pub fn frame(&mut self, output: &FrameOutput, scene: &Scene) -> anyhow::Result<()> {
        let rec = &self.stream;
        rec.set_time_sequence("frame", output.index as i64);
        rec.set_duration_secs("time", output.stamp_secs);
        if let Some(picture) = scene.data.image.present() {
            rec.log("camera/image", &image(picture))?;
        }
        if let Some(projection) = scene.data.projection {
            let paths = [
                ("truth", &scene.truth, TRUTH),
                ("predicted", &scene.predicted, PREDICTED),
            ];
            for (name, path, c) in paths {
                let pixels: Vec<[f32; 2]> = path
                    .iter()
                    .map(|&[x, y]| projection.project([x, y, GROUND_Z_M]))
                    .filter(|hit| hit.depth_m > 1.0)
                    .map(|hit| [hit.u, hit.v])
                    .collect();
                rec.log(
                    format!("camera/path/{name}"),
                    &rerun::LineStrips2D::new([pixels]).with_colors([colour(c)]),
                )?;
            }
            if let Some(scan) = scene.data.scan.present() {
                let (pixels, colours): (Vec<[f32; 2]>, Vec<rerun::Color>) = scan
                    .points
                    .iter()
                    .step_by(3)
                    .filter_map(|p| {
                        let hit = projection.project(p.xyz());
                        hit.inside
                            .then(|| ([hit.u, hit.v], colour(range_colour(p.range_m()))))
                    })
                    .unzip();
                rec.log(
                    "camera/points",
                    &rerun::Points2D::new(pixels)
                        .with_colors(colours)
                        .with_radii([1.0]),
                )?;
            }
        }
        if let Some(scan) = scene.data.scan.present() {
            let colours: Vec<rerun::Color> = scan
                .points
                .iter()
                .map(|p| colour(range_colour(p.range_m())))
                .collect();
            rec.log(
                "ego/points",
                &rerun::Points3D::new(scan.points.iter().map(|p| p.xyz())).with_colors(colours),
            )?;
        }
        for (name, path, c) in [
            ("truth", &scene.truth, TRUTH),
            ("predicted", &scene.predicted, PREDICTED),
        ] {
            let strip: Vec<[f32; 3]> = path.iter().map(|&[x, y]| [x, y, GROUND_Z_M]).collect();
            rec.log(
                format!("ego/path/{name}"),
                &rerun::LineStrips3D::new([strip]).with_colors([colour(c)]),
            )?;
        }
        rec.log("bev", &image(&scene.bird_picture()))?;
        let weights = output
            .decision
            .as_ref()
            .and_then(|d| d.reliability.zip(d.fusion_weights));
        if let Some((reliability, weights)) = weights {
            let shares = [
                ("camera_reliability", reliability[0]),
                ("lidar_reliability", reliability[1]),
                ("camera_weight", weights[0]),
                ("lidar_weight", weights[1]),
            ];
            for (name, value) in shares {
                rec.log(
                    format!("weights/{name}"),
                    &rerun::Scalars::single(f64::from(value)),
                )?;
            }
        }
        Ok(())
    }

    /// Writes out what is buffered.
    pub fn finish(self) -> anyhow::Result<()> {
        self.stream.flush_blocking()?;
        Ok(())
    }
}
