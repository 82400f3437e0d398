//! What `fusenav inspect` reports about a folder of KITTI data.

use std::fmt::Write as _;

use crate::calib::format_3x4;
use crate::error::Result;
use crate::poses::path_length;
use crate::sequence::{colour_projection, Layout, Numbering, Observation, Sequence};
use crate::times::TimeSource;
use fusenav_core::ImageSize;

/// Points count as "ahead of the car" beyond this forward distance...
pub const AHEAD_MIN_X_M: f32 = 5.0;
/// ...and above this elevation (the lowest beam of the HDL-64E is at -24.9 deg;
/// below -13 deg the camera's field of view ends).
pub const AHEAD_MIN_ELEVATION_DEG: f32 = -13.0;
/// Of the points ahead, those within this azimuth of straight ahead are in
/// the view of KITTI's cameras (about +-40 deg wide). On full 360-degree scans
/// many points ahead (x > 5 m) are beside the car, out of any camera's view,
/// so both shares are reported: the second is the calibration check.
pub const IN_VIEW_MAX_AZIMUTH_DEG: f32 = 35.0;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct ScanStats {
    pub scans_read: usize,
    pub min_points: usize,
    pub max_points: usize,
    pub total_points: usize,
    pub dropped_non_finite: usize,
    pub empty_scans: usize,
    /// Points ahead of the car, and how many of them project inside the image.
    pub ahead: usize,
    pub ahead_inside: usize,
    /// The same for the points ahead that are also within
    /// [`IN_VIEW_MAX_AZIMUTH_DEG`] of straight ahead.
    pub in_view: usize,
    pub in_view_inside: usize,
}

impl ScanStats {
    pub fn mean_points(&self) -> f64 {
        let with_points = self.scans_read - self.empty_scans;
        if with_points == 0 {
            0.0
        } else {
            self.total_points as f64 / with_points as f64
        }
    }

    /// Share of the points ahead of the car that land inside the image.
    pub fn inside_share(&self) -> Option<f64> {
        (self.ahead > 0).then(|| self.ahead_inside as f64 / self.ahead as f64)
    }

    /// Share of the points ahead and in the camera's view that land inside
    /// the image: near 1 when the calibration is right.
    pub fn in_view_share(&self) -> Option<f64> {
        (self.in_view > 0).then(|| self.in_view_inside as f64 / self.in_view as f64)
    }
}

#[derive(Clone, Debug)]
pub struct SequenceReport {
    pub layout: Layout,
    pub name: String,
    pub frames: usize,
    pub images_present: usize,
    pub scans_present: usize,
    pub image_sizes: Vec<ImageSize>,
    pub time_source: TimeSource,
    pub duration_secs: f64,
    pub poses: Option<usize>,
    pub path_length_m: Option<f64>,
    pub calibration: Option<String>,
    pub scans: ScanStats,
    /// Gaps in the frame numbers, files that are not frames.
    pub numbering: Numbering,
}

/// Inspects one sequence, reading at most `max_scans` scans spread evenly over it.
pub fn inspect_sequence(sequence: &Sequence, max_scans: usize) -> Result<SequenceReport> {
    let images_present = sequence.frames.iter().filter(|f| f.image.exists()).count();
    let with_scans: Vec<usize> = (0..sequence.len())
        .filter(|&i| sequence.frames[i].scan.exists())
        .collect();
    let mut scans = ScanStats {
        min_points: usize::MAX,
        ..ScanStats::default()
    };
    let step = with_scans.len().div_ceil(max_scans.max(1)).max(1);
    let min_elevation = AHEAD_MIN_ELEVATION_DEG.to_radians();
    let max_azimuth = IN_VIEW_MAX_AZIMUTH_DEG.to_radians();
    for &i in with_scans.iter().step_by(step) {
        let observation = sequence.read_scan(i)?;
        scans.scans_read += 1;
        let Observation::Present(scan) = observation else {
            scans.empty_scans += 1;
            continue;
        };
        scans.min_points = scans.min_points.min(scan.points.len());
        scans.max_points = scans.max_points.max(scan.points.len());
        scans.total_points += scan.points.len();
        scans.dropped_non_finite += scan.dropped_non_finite;
        if let Some(projection) = colour_projection(sequence, i)? {
            for p in scan
                .points
                .iter()
                .filter(|p| p.x > AHEAD_MIN_X_M && p.elevation() > min_elevation)
            {
                let inside = usize::from(projection.project(p.xyz()).inside);
                scans.ahead += 1;
                scans.ahead_inside += inside;
                if p.y.atan2(p.x).abs() < max_azimuth {
                    scans.in_view += 1;
                    scans.in_view_inside += inside;
                }
            }
        }
    }
    if scans.min_points == usize::MAX {
        scans.min_points = 0;
    }
    let calibration = sequence.calibration(0).map(|c| {
        let mut text = String::new();
        for (i, p) in c.pixel_from_rect.iter().enumerate() {
            let _ = writeln!(text, "P{i}: {}", format_3x4(p));
        }
        let tr: nalgebra::Matrix3x4<f64> = c.rect_from_velo.fixed_view::<3, 4>(0, 0).into_owned();
        let _ = write!(text, "rect_from_velo: {}", format_3x4(&tr));
        text
    });
    Ok(SequenceReport {
        layout: sequence.layout,
        name: sequence.name.clone(),
        frames: sequence.len(),
        images_present,
        scans_present: with_scans.len(),
        image_sizes: sequence.check_image_sizes()?,
        time_source: sequence.times.source,
        duration_secs: sequence.times.secs.last().copied().unwrap_or(0.0),
        poses: sequence.cam0_poses.as_ref().map(Vec::len),
        path_length_m: sequence.cam0_poses.as_deref().map(path_length),
        calibration,
        scans,
        numbering: sequence.numbering.clone(),
    })
}

impl std::fmt::Display for SequenceReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} sequence {}: {} frames",
            self.layout, self.name, self.frames
        )?;
        let sizes: Vec<String> = self.image_sizes.iter().map(ToString::to_string).collect();
        writeln!(
            f,
            "  images: {} present{}",
            self.images_present,
            if sizes.is_empty() {
                String::new()
            } else {
                format!(", {}", sizes.join(" / "))
            }
        )?;
        writeln!(f, "  scans: {} present", self.scans_present)?;
        if let Some((first, last)) = self.numbering.span {
            if (first, last) != (0, self.frames.saturating_sub(1) as u64) {
                writeln!(f, "  files numbered {first}..={last}")?;
            }
        }
        write!(f, "{}", self.numbering)?;
        let s = &self.scans;
        if s.scans_read > 0 {
            writeln!(
                f,
                "  points per scan ({} read): min {}, mean {:.0}, max {}; {} empty; {} non-finite points dropped",
                s.scans_read, s.min_points, s.mean_points(), s.max_points, s.empty_scans, s.dropped_non_finite
            )?;
        }
        match (s.inside_share(), s.in_view_share()) {
            (Some(share), Some(in_view)) => writeln!(
                f,
                "  points ahead (x > {AHEAD_MIN_X_M} m, elevation > {AHEAD_MIN_ELEVATION_DEG} deg) inside image_2: \
                 {:.2}% of {}; of those within {IN_VIEW_MAX_AZIMUTH_DEG} deg azimuth: {:.2}% of {}",
                100.0 * share,
                s.ahead,
                100.0 * in_view,
                s.in_view
            )?,
            _ if s.scans_read > 0 => writeln!(f, "  projection share: needs a calibration and an image")?,
            _ => {}
        }
        match self.time_source {
            TimeSource::File => writeln!(f, "  times: {:.1} s", self.duration_secs)?,
            TimeSource::Assumed => writeln!(f, "  times: no timestamp file, 10 Hz assumed")?,
        }
        match (self.poses, self.path_length_m) {
            (Some(n), Some(len)) => writeln!(f, "  poses: {n}, path length {len:.1} m")?,
            _ => writeln!(f, "  poses: none")?,
        }
        match &self.calibration {
            Some(text) => {
                writeln!(f, "  calibration (frame 0):")?;
                for line in text.lines() {
                    writeln!(f, "    {line}")?;
                }
            }
            None => writeln!(f, "  calibration: none")?,
        }
        Ok(())
    }
}
