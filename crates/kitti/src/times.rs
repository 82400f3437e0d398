//! Frame timestamps: odometry `times.txt` (seconds, one a line) and raw
//! `timestamps.txt` (`2011-09-26 13:02:25.964389445`, one a line).

use std::path::Path;

use chrono::NaiveDateTime;

use crate::error::{parse_number, read_text, KittiError, Result};

/// The frame rate assumed when a sequence has no timestamps, as KITTI records.
pub const ASSUMED_RATE_HZ: f64 = 10.0;

/// Where a sequence's timestamps came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeSource {
    File,
    /// No timestamp file: frames are assumed [`ASSUMED_RATE_HZ`] apart.
    Assumed,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Timestamps {
    /// Seconds since the sequence's first frame.
    pub secs: Vec<f64>,
    pub source: TimeSource,
}

impl Timestamps {
    pub fn assumed(frames: usize) -> Self {
        Self {
            secs: (0..frames).map(|i| i as f64 / ASSUMED_RATE_HZ).collect(),
            source: TimeSource::Assumed,
        }
    }
}

fn check_increasing(path: &Path, secs: &[f64], lines: &[usize]) -> Result<()> {
    for i in 1..secs.len() {
        if secs[i] <= secs[i - 1] {
            return Err(KittiError::TimesNotMonotonic {
                path: path.to_path_buf(),
                line: lines[i],
                previous: secs[i - 1],
                value: secs[i],
            });
        }
    }
    Ok(())
}

/// Parses odometry `times.txt`; timestamps must strictly increase.
pub fn parse_times(path: &Path, text: &str) -> Result<Timestamps> {
    let mut secs = Vec::new();
    let mut lines = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let token = line.trim();
        if token.is_empty() {
            continue;
        }
        secs.push(parse_number(path, i + 1, token)?);
        lines.push(i + 1);
    }
    check_increasing(path, &secs, &lines)?;
    Ok(Timestamps {
        secs,
        source: TimeSource::File,
    })
}

/// Parses a raw drive's `timestamps.txt` into seconds since its first line.
pub fn parse_raw_timestamps(path: &Path, text: &str) -> Result<Timestamps> {
    let mut stamps: Vec<NaiveDateTime> = Vec::new();
    let mut lines = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let token = line.trim();
        if token.is_empty() {
            continue;
        }
        let stamp = NaiveDateTime::parse_from_str(token, "%Y-%m-%d %H:%M:%S%.f").map_err(|_| {
            KittiError::syntax(
                path,
                i + 1,
                format!("`{token}` is not a `YYYY-MM-DD HH:MM:SS.fffffffff` timestamp"),
            )
        })?;
        stamps.push(stamp);
        lines.push(i + 1);
    }
    let secs: Vec<f64> = match stamps.first() {
        Some(&first) => stamps
            .iter()
            .map(|s| {
                let d = *s - first;
                d.num_seconds() as f64 + f64::from(d.subsec_nanos()) * 1e-9
            })
            .collect(),
        None => Vec::new(),
    };
    check_increasing(path, &secs, &lines)?;
    Ok(Timestamps {
        secs,
        source: TimeSource::File,
    })
}

pub fn read_times(path: &Path) -> Result<Timestamps> {
    parse_times(path, &read_text(path)?)
}

pub fn read_raw_timestamps(path: &Path) -> Result<Timestamps> {
    parse_raw_timestamps(path, &read_text(path)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_timestamps_are_seconds_since_the_first() {
        let text = "2011-09-26 13:02:25.964389445\n2011-09-26 13:02:26.074054742\n2011-09-26 13:02:26.174001000\n";
        let t = parse_raw_timestamps(Path::new("timestamps.txt"), text).unwrap();
        assert_eq!(t.secs[0], 0.0);
        assert!((t.secs[1] - 0.109665297).abs() < 1e-9);
        assert!((t.secs[2] - 0.209611555).abs() < 1e-9);
    }

    #[test]
    fn rejects_time_going_back() {
        let err = parse_times(Path::new("times.txt"), "0.0\n0.1\n0.05\n").unwrap_err();
        assert_eq!(
            err.to_string(),
            "times.txt:3: timestamp 0.05 s does not increase (previous 0.1 s)"
        );
    }

    #[test]
    fn assumes_ten_hertz() {
        let t = Timestamps::assumed(3);
        assert_eq!(t.source, TimeSource::Assumed);
        assert!((t.secs[2] - 0.2).abs() < 1e-12);
    }
}
