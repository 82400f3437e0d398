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

/// What to do with timestamps that do not increase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeCheck {
    /// An error naming the line (datasets for training and evaluation).
    Strict,
    /// Keep them and list the frames (a robot's stream: report and go on).
    Lenient,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Timestamps {
    /// Seconds since the sequence's first frame.
    pub secs: Vec<f64>,
    pub source: TimeSource,
    /// Frames whose timestamp is not after the previous one's (only with
    /// [`TimeCheck::Lenient`]; a strict read fails instead).
    pub non_increasing: Vec<usize>,
}

impl Timestamps {
    pub fn assumed(frames: usize) -> Self {
        Self {
            secs: (0..frames).map(|i| i as f64 / ASSUMED_RATE_HZ).collect(),
            source: TimeSource::Assumed,
            non_increasing: Vec::new(),
        }
    }
}

fn check_increasing(
    path: &Path,
    secs: Vec<f64>,
    lines: &[usize],
    check: TimeCheck,
) -> Result<Timestamps> {
    let mut non_increasing = Vec::new();
    for i in 1..secs.len() {
        if secs[i] <= secs[i - 1] {
            if check == TimeCheck::Strict {
                return Err(KittiError::TimesNotMonotonic {
                    path: path.to_path_buf(),
                    line: lines[i],
                    previous: secs[i - 1],
                    value: secs[i],
                });
            }
            non_increasing.push(i);
        }
    }
    Ok(Timestamps {
        secs,
        source: TimeSource::File,
        non_increasing,
    })
}

/// Parses odometry `times.txt`; timestamps must strictly increase.
pub fn parse_times(path: &Path, text: &str) -> Result<Timestamps> {
    parse_times_with(path, text, TimeCheck::Strict)
}

/// Parses odometry `times.txt`, checking the order as `check` says.
pub fn parse_times_with(path: &Path, text: &str, check: TimeCheck) -> Result<Timestamps> {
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
    check_increasing(path, secs, &lines, check)
}

/// Parses a raw drive's `timestamps.txt` into seconds since its first line.
pub fn parse_raw_timestamps(path: &Path, text: &str) -> Result<Timestamps> {
    parse_raw_timestamps_with(path, text, TimeCheck::Strict)
}

pub fn parse_raw_timestamps_with(path: &Path, text: &str, check: TimeCheck) -> Result<Timestamps> {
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
    check_increasing(path, secs, &lines, check)
}

pub fn read_times(path: &Path, check: TimeCheck) -> Result<Timestamps> {
    parse_times_with(path, &read_text(path)?, check)
}

pub fn read_raw_timestamps(path: &Path, check: TimeCheck) -> Result<Timestamps> {
    parse_raw_timestamps_with(path, &read_text(path)?, check)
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
    fn lenient_reading_lists_repeated_and_backward_stamps() {
        let t = parse_times_with(
            Path::new("times.txt"),
            "0.0\n0.1\n0.1\n0.05\n0.3\n",
            TimeCheck::Lenient,
        )
        .unwrap();
        assert_eq!(t.non_increasing, vec![2, 3]);
        assert_eq!(t.secs.len(), 5);
    }

    #[test]
    fn assumes_ten_hertz() {
        let t = Timestamps::assumed(3);
        assert_eq!(t.source, TimeSource::Assumed);
        assert!((t.secs[2] - 0.2).abs() < 1e-12);
    }
}
