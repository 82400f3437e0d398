//! The model's inputs in plain Rust: one frame's data ([`FrameInput`], built
//! from decoded KITTI data by [`FrameInput::from_sensors`]) and a training or
//! inference sample of `T` frames with its goal and motion prior
//! ([`NavSample`]); `batch` turns samples into tensors.

use fusenav_core::nav::RelativePose;
use fusenav_core::{ImageSize, Projection};
use fusenav_data::{FrameData, SampleData};
use fusenav_kitti::Scan;
use fusenav_points::{
    preprocess, ImageQuality, PreparedPoints, PreprocessConfig, IMAGE_QUALITY_FEATURES,
};
use image::RgbImage;

use crate::error::ModelError;
use crate::prior::{motion_prior, Motions};

pub const IMAGE_WIDTH: usize = 416;
pub const IMAGE_HEIGHT: usize = 128;
/// Per-channel normalisation (the ImageNet statistics).
const IMAGE_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
const IMAGE_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// One frame, decoded and preprocessed, not yet a tensor.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameInput {
    /// `[3, 128, 416]` normalised; zeros when the image is missing.
    pub image: Vec<f32>,
    pub image_present: bool,
    pub image_quality: [f32; IMAGE_QUALITY_FEATURES],
    /// `pixel_from_velo` of the resized image, row-major 3x4.
    pub pixel_from_velo: [f32; 12],
    pub points: PreparedPoints,
    pub lidar_present: bool,
}

impl FrameInput {
    /// The model input of one frame from what `fusenav-kitti` decodes: the
    /// image is resized to 416x128 and the projection scaled with it
    /// ([`Projection::resized`]); the scan is cropped, sampled and grouped as
    /// `preprocess` says. A missing image or an empty scan is marked absent.
    ///
    /// `projection` takes Velodyne points to pixels of the image as stored
    /// (for KITTI data `Calibration::projection(2, size)`; augmentations and
    /// corruptions may have changed it).
    pub fn from_sensors(
        image: Option<&RgbImage>,
        scan: Option<&Scan>,
        projection: &Projection,
        preprocess_config: &PreprocessConfig,
    ) -> Result<Self, ModelError> {
        let projection =
            projection.resized(ImageSize::new(IMAGE_WIDTH as u32, IMAGE_HEIGHT as u32));
        let points = preprocess(scan.map_or(&[][..], |s| &s.points[..]), preprocess_config)?;
        let (pixels, image_quality) = match image {
            Some(image) => {
                let small = resize_to_input(image)?;
                (normalise(&small), ImageQuality::measure(&small).features())
            }
            None => (
                vec![0.0; 3 * IMAGE_HEIGHT * IMAGE_WIDTH],
                [0.0; IMAGE_QUALITY_FEATURES],
            ),
        };
        Ok(Self {
            image: pixels,
            image_present: image.is_some(),
            image_quality,
            pixel_from_velo: matrix_row_major(&projection),
            lidar_present: points.valid.first().copied().unwrap_or(false),
            points,
        })
    }

    /// [`FrameInput::from_sensors`] of a decoded frame, with its projection.
    pub fn from_frame(
        frame: &FrameData,
        preprocess_config: &PreprocessConfig,
    ) -> Result<Self, ModelError> {
        let projection = frame.projection.ok_or(ModelError::NoCalibration)?;
        Self::from_sensors(
            frame.image.present(),
            frame.scan.present(),
            &projection,
            preprocess_config,
        )
    }
}

/// The image at the network's input size with a triangle filter as wide as
/// the scale step (what `image`'s `Triangle` does), by fast_image_resize's
/// SIMD kernels, about ten times faster than `image::imageops::resize`
/// (bench/README.md, Design measurements).
pub fn resize_to_input(image: &RgbImage) -> Result<RgbImage, ModelError> {
    use fast_image_resize::{images::ImageRef, FilterType, PixelType, ResizeAlg, ResizeOptions};
    let failed = |e: &dyn std::fmt::Display| ModelError::Image(e.to_string());
    let source = ImageRef::new(
        image.width(),
        image.height(),
        image.as_raw(),
        PixelType::U8x3,
    )
    .map_err(|e| failed(&e))?;
    let mut small = RgbImage::new(IMAGE_WIDTH as u32, IMAGE_HEIGHT as u32);
    let mut target = fast_image_resize::images::Image::from_slice_u8(
        IMAGE_WIDTH as u32,
        IMAGE_HEIGHT as u32,
        &mut small,
        PixelType::U8x3,
    )
    .map_err(|e| failed(&e))?;
    let options = ResizeOptions::new().resize_alg(ResizeAlg::Convolution(FilterType::Bilinear));
    fast_image_resize::Resizer::new()
        .resize(&source, &mut target, &options)
        .map_err(|e| failed(&e))?;
    Ok(small)
}

fn matrix_row_major(projection: &Projection) -> [f32; 12] {
    std::array::from_fn(|i| projection.pixel_from_velo[(i / 4, i % 4)] as f32)
}

/// `[3, H, W]` channel-major, normalised per channel.
fn normalise(image: &RgbImage) -> Vec<f32> {
    let plane = (image.width() * image.height()) as usize;
    let mut out = vec![0.0; 3 * plane];
    for (i, pixel) in image.pixels().enumerate() {
        for c in 0..3 {
            out[c * plane + i] = (f32::from(pixel[c]) / 255.0 - IMAGE_MEAN[c]) / IMAGE_STD[c];
        }
    }
    out
}

/// `T` consecutive frames (oldest first), the goal in the ego frame of the
/// last and the motions into the last frames.
#[derive(Clone, Debug, PartialEq)]
pub struct NavSample {
    pub frames: Vec<FrameInput>,
    /// Ego `(x, y)` metres.
    pub goal: [f32; 2],
    /// The LiDAR odometry of the last frames, newest first ([`Motions`]):
    /// `[0]` the motion prior; None where a frame has none (the first, a
    /// scan missing, no match).
    pub motions: Motions,
}

impl NavSample {
    /// The network input of a sample: its last `steps` frames prepared as
    /// the runtime prepares a streamed frame, the goal of its targets, and
    /// the motions between its scans (registered, or the sample's
    /// registered motions where it carries them).
    pub fn from_sample(
        sample: &SampleData,
        steps: usize,
        preprocess_config: &PreprocessConfig,
    ) -> Result<Self, ModelError> {
        let mut inputs = Self::from_run(sample, &[sample.targets.goal], steps, preprocess_config)?;
        Ok(inputs.remove(0))
    }

    /// The network inputs of consecutive samples read together as `span`
    /// ([`fusenav_data::SampleRun`]), one a goal of `goals` (oldest first,
    /// the last at the span's frame t): what [`NavSample::from_sample`]
    /// gives each, every frame prepared and every motion registered once.
    pub fn from_run(
        span: &SampleData,
        goals: &[[f32; 2]],
        steps: usize,
        preprocess_config: &PreprocessConfig,
    ) -> Result<Vec<Self>, ModelError> {
        let history = &span.history;
        let first_current = history.len().saturating_sub(goals.len());
        let first_read = (first_current + 1).saturating_sub(steps);
        let frames: Vec<FrameInput> = history[first_read..]
            .iter()
            .map(|frame| {
                FrameInput::from_frame(frame, preprocess_config).map_err(|e| ModelError::Frame {
                    sequence: span.sequence.clone(),
                    frame: frame.index,
                    source: Box::new(e),
                })
            })
            .collect::<Result<_, _>>()?;
        // The motion of each history frame onto the one before.
        let from_scans: Vec<Option<RelativePose>>;
        let registered = match &span.registered_motion {
            Some(registered) => registered,
            None => {
                let scans: Vec<_> = history.iter().map(|f| f.scan.present()).collect();
                from_scans = (0..scans.len())
                    .map(|k| {
                        let previous = scans[k.checked_sub(1)?];
                        motion_prior(previous, scans[k], &preprocess_config.registration)
                    })
                    .collect();
                &from_scans
            }
        };
        Ok(goals
            .iter()
            .enumerate()
            .map(|(j, &goal)| {
                let current = first_current + j;
                let own = (current + 1).saturating_sub(steps)..=current;
                Self {
                    frames: frames[own.start() - first_read..=current - first_read].to_vec(),
                    goal,
                    motions: std::array::from_fn(|age| {
                        current
                            .checked_sub(age)
                            .and_then(|k| registered.get(k).copied().flatten())
                    }),
                }
            })
            .collect())
    }
}
