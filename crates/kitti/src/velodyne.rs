//! Velodyne `.bin` scans: float32 little-endian `x, y, z, reflectance`, 16
//! bytes a point, in the Velodyne frame (x forward, y left, z up, metres).
//!
//! A scan is read with one `read` into a buffer of points and a checked cast:
//! no per-number parsing.

use std::fs::File;
use std::io::{Read, Write};
use std::path::Path;

use bytemuck::{Pod, Zeroable};

use crate::error::{KittiError, Result};

pub const BYTES_PER_POINT: usize = std::mem::size_of::<VeloPoint>();

/// The largest scan read: an HDL-64E sweep is about 120k points (2 MB), so
/// 64 MB is 30 times that; anything larger (a huge sparse file) is refused
/// before a buffer is allocated for it.
pub const MAX_SCAN_BYTES: u64 = 64 << 20;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct VeloPoint {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub reflectance: f32,
}

impl VeloPoint {
    pub fn xyz(&self) -> [f32; 3] {
        [self.x, self.y, self.z]
    }

    pub fn is_finite(&self) -> bool {
        self.x.is_finite()
            && self.y.is_finite()
            && self.z.is_finite()
            && self.reflectance.is_finite()
    }

    pub fn range_m(&self) -> f32 {
        (self.x * self.x + self.y * self.y + self.z * self.z).sqrt()
    }

    /// Elevation above the sensor's horizontal plane, radians.
    pub fn elevation(&self) -> f32 {
        self.z.atan2((self.x * self.x + self.y * self.y).sqrt())
    }
}

/// One LiDAR sweep. Points with a NaN or infinite number are dropped on
/// reading and counted in `dropped_non_finite`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scan {
    pub points: Vec<VeloPoint>,
    pub dropped_non_finite: usize,
}

impl Scan {
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Builds a scan from file bytes; `path` is only for the error message.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self> {
        check_size(path, bytes.len() as u64)?;
        let mut points = vec![VeloPoint::zeroed(); bytes.len() / BYTES_PER_POINT];
        bytemuck::cast_slice_mut::<VeloPoint, u8>(&mut points).copy_from_slice(bytes);
        Ok(Self::from_raw_points(points))
    }

    fn from_raw_points(mut points: Vec<VeloPoint>) -> Self {
        if cfg!(target_endian = "big") {
            for p in &mut points {
                for v in bytemuck::cast_mut::<VeloPoint, [u32; 4]>(p) {
                    *v = u32::from_le(*v);
                }
            }
        }
        let before = points.len();
        points.retain(VeloPoint::is_finite);
        Self {
            dropped_non_finite: before - points.len(),
            points,
        }
    }

    /// The file bytes of this scan.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut bytes = bytemuck::cast_slice::<VeloPoint, u8>(&self.points).to_vec();
        if cfg!(target_endian = "big") {
            for chunk in bytes.chunks_exact_mut(4) {
                chunk.reverse();
            }
        }
        bytes
    }
}

/// Checks a scan file's length: at most [`MAX_SCAN_BYTES`], whole points.
pub fn check_size(path: &Path, len: u64) -> Result<()> {
    if len > MAX_SCAN_BYTES {
        Err(KittiError::TooLarge {
            path: path.to_path_buf(),
            len,
            limit: MAX_SCAN_BYTES,
            what: "Velodyne scan",
        })
    } else if len % BYTES_PER_POINT as u64 == 0 {
        Ok(())
    } else {
        Err(KittiError::ScanSize {
            path: path.to_path_buf(),
            len,
        })
    }
}

/// Reads a scan with a single read straight into the point buffer (the
/// checks and the conversion are [`Scan::from_bytes`]'s, without its copy).
pub fn read_scan(path: &Path) -> Result<Scan> {
    let io_err = |e| KittiError::io(path, e);
    let mut file = File::open(path).map_err(io_err)?;
    let len = file.metadata().map_err(io_err)?.len();
    check_size(path, len)?;
    let mut points = vec![VeloPoint::zeroed(); len as usize / BYTES_PER_POINT];
    file.read_exact(bytemuck::cast_slice_mut(&mut points))
        .map_err(io_err)?;
    // The file may have grown since its size was read; a scan is what was there then.
    let mut rest = [0u8; 1];
    if file.read(&mut rest).map_err(io_err)? != 0 {
        return Err(KittiError::layout(
            path,
            "scan changed size while being read",
        ));
    }
    Ok(Scan::from_raw_points(points))
}

/// Writes a scan atomically.
pub fn write_scan(path: &Path, scan: &Scan) -> Result<()> {
    fusenav_core::atomic::write_with(path, |out| out.write_all(&scan.to_bytes()))
        .map_err(|e| KittiError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_and_counts_non_finite_points() {
        let points = [
            VeloPoint {
                x: 1.0,
                y: 2.0,
                z: 3.0,
                reflectance: 0.5,
            },
            VeloPoint {
                x: f32::NAN,
                y: 0.0,
                z: 0.0,
                reflectance: 0.1,
            },
            VeloPoint {
                x: 4.0,
                y: f32::INFINITY,
                z: 0.0,
                reflectance: 0.1,
            },
            VeloPoint {
                x: -1.0,
                y: -2.0,
                z: -3.0,
                reflectance: 0.0,
            },
        ];
        let bytes = bytemuck::cast_slice::<VeloPoint, u8>(&points);
        let scan = Scan::from_bytes(Path::new("x.bin"), bytes).unwrap();
        assert_eq!(scan.points, vec![points[0], points[3]]);
        assert_eq!(scan.dropped_non_finite, 2);
    }

    #[test]
    fn rejects_a_partial_point() {
        let err = Scan::from_bytes(Path::new("a/000001.bin"), &[0u8; 33]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "a/000001.bin: scan of 33 bytes is not a whole number of 16-byte points (x, y, z, reflectance as float32)"
        );
    }

    #[test]
    fn an_empty_file_is_an_empty_scan() {
        let scan = Scan::from_bytes(Path::new("e.bin"), &[]).unwrap();
        assert!(scan.is_empty());
    }
}
