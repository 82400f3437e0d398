//! Regression tests of defects found in the readers (issue 17 and the fuzz
//! driver `crates/fuzz`): each names the bug it guards against.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use fusenav_kitti::inspect::inspect_sequence;
use fusenav_kitti::sequence::{open_odometry_sequence_with, open_raw_drive, open_raw_drive_with};
use fusenav_kitti::times::TimeCheck;
use fusenav_kitti::{KittiError, Observation};

/// A raw date folder in `dir` whose drive links the first `frames` frames
/// of the fixture drive (symlinks: nothing is copied but the calibration).
fn linked_drive(dir: &Path, frames: usize) -> PathBuf {
    let date = dir.join("2011_09_26");
    fs::create_dir_all(&date).unwrap();
    for name in [
        "calib_cam_to_cam.txt",
        "calib_velo_to_cam.txt",
        "calib_imu_to_velo.txt",
    ] {
        fs::copy(common::raw_date_dir().join(name), date.join(name)).unwrap();
    }
    let drive = date.join("2011_09_26_drive_unknown_sync");
    for (sub, ext) in [("image_02/data", "png"), ("velodyne_points/data", "bin")] {
        fs::create_dir_all(drive.join(sub)).unwrap();
        for i in 0..frames {
            link(
                &common::raw_drive_dir()
                    .join(sub)
                    .join(format!("{i:010}.{ext}")),
                &drive.join(sub).join(format!("{i:010}.{ext}")),
            );
        }
    }
    drive
}

fn link(from: &Path, to: &Path) {
    #[cfg(unix)]
    std::os::unix::fs::symlink(from, to).unwrap();
    #[cfg(not(unix))]
    fs::copy(from, to).unwrap();
}

fn fixture_scan() -> PathBuf {
    common::raw_drive_dir().join("velodyne_points/data/0000000000.bin")
}

/// Issue 17: a stray `velodyne_points/data/9999999999.bin` in a raw drive
/// without timestamps (as the fixture drive is) made `open_raw_drive_with`
/// size the sequence by the largest file number: 10^10 assumed timestamps,
/// "memory allocation of 80000000000 bytes failed", and `inspect` and `run`
/// aborted. The frames are the files that exist; the gap is reported.
#[test]
fn a_stray_scan_number_is_a_reported_gap_not_ten_billion_frames() {
    let dir = tempfile::tempdir().unwrap();
    let drive_dir = linked_drive(dir.path(), 3);
    assert!(!drive_dir.join("velodyne_points/timestamps.txt").exists());
    let stray = drive_dir.join("velodyne_points/data/9999999999.bin");
    link(&fixture_scan(), &stray);

    let drive = open_raw_drive_with(&drive_dir, TimeCheck::Lenient).unwrap();
    assert_eq!(drive.len(), 4, "three frames and the stray scan");
    assert_eq!(drive.times.secs.len(), 4);
    assert_eq!(drive.frames[3].id, "9999999999");
    assert_eq!(drive.frames[3].scan, stray);
    assert_eq!(drive.read_image(3).unwrap(), Observation::Missing);
    assert!(matches!(
        drive.read_scan(3).unwrap(),
        Observation::Present(_)
    ));
    assert_eq!(drive.numbering.span, Some((0, 9_999_999_999)));
    assert_eq!(drive.numbering.gaps, vec![(3, 9_999_999_998)]);

    let report = inspect_sequence(&open_raw_drive(&drive_dir).unwrap(), 20)
        .unwrap()
        .to_string();
    assert!(
        report.contains("raw sequence 2011_09_26_drive_unknown_sync: 4 frames"),
        "{report}"
    );
    assert!(report.contains("files numbered 0..=9999999999"), "{report}");
    assert!(
        report.contains("numbering gaps: 1 run(s) of 9999999996 frame number(s) with no scan and no image: 3..=9999999998"),
        "{report}"
    );
}

/// Issue 17: a scan named `18446744073709551615.bin` (u64::MAX) overflowed
/// the frame count's `i + 1` (a panic in debug builds, a count of 0 frames
/// in release ones). Numbers past u64 are names, not frame numbers.
#[test]
fn the_largest_frame_number_does_not_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let drive_dir = linked_drive(dir.path(), 2);
    let data = drive_dir.join("velodyne_points/data");
    link(&fixture_scan(), &data.join("18446744073709551615.bin"));
    link(&fixture_scan(), &data.join("18446744073709551616.bin"));
    link(&fixture_scan(), &data.join("5.bin"));

    let drive = open_raw_drive(&drive_dir).unwrap();
    assert_eq!(drive.len(), 3);
    assert_eq!(drive.frames[2].id, u64::MAX.to_string());
    assert_eq!(drive.numbering.gaps, vec![(2, u64::MAX - 1)]);
    assert_eq!(
        drive.numbering.odd_names,
        vec![data.join("18446744073709551616.bin"), data.join("5.bin")]
    );
    let report = inspect_sequence(&drive, 2).unwrap().to_string();
    assert!(
        report.contains("2 file(s) whose name is no frame number: ") && report.contains("5.bin"),
        "{report}"
    );
}

/// Issue 17: with timestamps, a stray number past them was sized into the
/// error as "20 timestamps for 10000000000 frames". The frames are the
/// count the timestamps give; a strict reading names the stray files, a
/// lenient one (a robot's stream) lists them and goes on.
#[test]
fn a_stray_scan_past_the_timestamps_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let drive_dir = linked_drive(dir.path(), 3);
    fs::write(
        drive_dir.join("velodyne_points/timestamps.txt"),
        "2011-09-26 13:02:25.964389445\n2011-09-26 13:02:26.074054742\n2011-09-26 13:02:26.174001000\n2011-09-26 13:02:26.274001000\n",
    )
    .unwrap();
    let stray = drive_dir.join("velodyne_points/data/9999999999.bin");
    link(&fixture_scan(), &stray);

    let err = open_raw_drive(&drive_dir).unwrap_err().to_string();
    assert!(
        err.ends_with(&format!(
            "timestamps.txt: 4 timestamps, but 1 file is numbered past them: {}",
            stray.display()
        )),
        "{err}"
    );
    let drive = open_raw_drive_with(&drive_dir, TimeCheck::Lenient).unwrap();
    assert_eq!(drive.len(), 4, "the timestamps' count");
    assert_eq!(drive.numbering.past_times, vec![stray]);
    assert_eq!(drive.numbering.gaps, vec![(3, 3)], "frame 3 has no file");
}

/// Frames without timestamps are the files that exist: a gap in an
/// odometry sequence with poses picks each frame's own pose by number.
#[test]
fn odometry_frames_with_a_gap_keep_their_own_poses() {
    let dir = tempfile::tempdir().unwrap();
    let root = common::odometry_copy(dir.path(), 5);
    let seq = root.join("sequences/00");
    fs::remove_file(seq.join("times.txt")).unwrap();
    fs::remove_file(seq.join("velodyne/000002.bin")).unwrap();
    fs::remove_file(seq.join("image_2/000002.png")).unwrap();
    let all = open_odometry_sequence_with(&seq, TimeCheck::Strict);
    let sequence = all.unwrap();
    let ids: Vec<&str> = sequence.frames.iter().map(|f| f.id.as_str()).collect();
    assert_eq!(ids, ["000000", "000001", "000003", "000004"]);
    assert_eq!(sequence.numbering.gaps, vec![(2, 2)]);
    let poses = fusenav_kitti::poses::read_poses(&root.join("poses/00.txt")).unwrap();
    let picked = sequence.cam0_poses.unwrap();
    assert_eq!(picked.len(), 4);
    assert_eq!(picked[2], poses[3]);
}

/// Makes `path` a sparse file of `len` bytes (no disk used).
fn sparse(path: &Path, len: u64) {
    let file = fs::File::create(path).unwrap();
    file.set_len(len).unwrap();
}

/// A terabyte: more than any machine's memory, so a buffer sized by the
/// file's length cannot be allocated.
const HUGE: u64 = 1 << 40;

/// Issue 17: `read_scan` allocated a buffer of the file's length with no
/// cap, so this sparse scan aborted the process ("memory allocation of
/// 1099511627776 bytes failed"; a 10 GB one took 10 GB of memory). Scans
/// over `MAX_SCAN_BYTES` are refused with an error naming the file and its
/// size.
#[test]
fn a_huge_sparse_scan_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let drive_dir = linked_drive(dir.path(), 2);
    let path = drive_dir.join("velodyne_points/data/0000000001.bin");
    fs::remove_file(&path).unwrap();
    sparse(&path, HUGE);
    let drive = open_raw_drive(&drive_dir).unwrap();
    let err = drive.read_scan(1).unwrap_err();
    assert!(
        matches!(err, KittiError::TooLarge { len: HUGE, .. }),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        format!(
            "{}: 1099511627776 bytes, more than the 67108864 bytes a Velodyne scan may have",
            path.display()
        )
    );
    let err = fusenav_kitti::velodyne::read_scan(&path).unwrap_err();
    assert!(matches!(err, KittiError::TooLarge { .. }), "{err:?}");
}

/// Issue 17: `read_image` and `read_bev` read the whole file into a buffer
/// of its length (`std::fs::read`) before looking at it: a 10 GB sparse PNG
/// took 10 GB of memory, and this terabyte one failed as "out of memory"
/// without saying why. Images over `MAX_IMAGE_BYTES` are refused, the error
/// naming the file and its size.
#[test]
fn a_huge_sparse_image_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let drive_dir = linked_drive(dir.path(), 2);
    let path = drive_dir.join("image_02/data/0000000001.png");
    fs::remove_file(&path).unwrap();
    sparse(&path, HUGE);
    let drive = open_raw_drive(&drive_dir).unwrap();
    let err = drive.read_image(1).unwrap_err().to_string();
    assert_eq!(
        err,
        format!(
            "{}: 1099511627776 bytes, more than the 67108864 bytes a PNG image may have",
            path.display()
        )
    );
    let bev = dir.path().join("bev.png");
    sparse(&bev, HUGE);
    let err = fusenav_kitti::sidecar::read_bev(&bev).unwrap_err();
    assert!(matches!(err, KittiError::TooLarge { .. }), "{err:?}");
}

/// Issue 17 (the same defect in the text readers): calibration, poses,
/// timestamps, oxts and the sidecar's JSON were read whole into a buffer of
/// the file's length; a huge sparse `times.txt` failed as "out of memory"
/// (a 10 GB one took 10 GB). Text files over `MAX_TEXT_BYTES` are refused.
#[test]
fn a_huge_sparse_text_file_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let root = common::odometry_copy(dir.path(), 2);
    let times = root.join("sequences/00/times.txt");
    sparse(&times, HUGE);
    let err = open_odometry_sequence_with(&root.join("sequences/00"), TimeCheck::Lenient)
        .unwrap_err()
        .to_string();
    assert!(
        err.ends_with(
            "times.txt: 1099511627776 bytes, more than the 67108864 bytes a text file may have"
        ),
        "{err}"
    );
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut out = (data.len() as u32).to_be_bytes().to_vec();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32(&out[4..]);
    out.extend_from_slice(&crc.to_be_bytes());
    out
}

/// An 8-bit indexed PNG of `width` x `height` (all pixels index 0) whose
/// PLTE chunk holds `palette` bytes, its data in one stored zlib block.
fn indexed_png(width: u32, height: u32, palette: usize) -> Vec<u8> {
    let mut ihdr = width.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 3, 0, 0, 0]);
    let raw = vec![0u8; (width as usize + 1) * height as usize];
    let (mut a, mut b) = (1u32, 0u32);
    for &x in &raw {
        a = (a + u32::from(x)) % 65_521;
        b = (b + a) % 65_521;
    }
    let mut zlib = vec![0x78, 0x01, 1];
    zlib.extend_from_slice(&(raw.len() as u16).to_le_bytes());
    zlib.extend_from_slice(&(!(raw.len() as u16)).to_le_bytes());
    zlib.extend_from_slice(&raw);
    zlib.extend_from_slice(&((b << 16) | a).to_be_bytes());
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(chunk(b"IHDR", &ihdr));
    png.extend(chunk(b"PLTE", &vec![7u8; palette]));
    png.extend(chunk(b"IDAT", &zlib));
    png.extend(chunk(b"IEND", &[]));
    png
}

/// Found by the fuzz driver (readers `png` and `bev`): a PLTE chunk of 4
/// bytes (not a whole number of RGB entries) made the `png` decoder panic
/// while expanding the indexed image ("range end index 3 out of range for
/// slice of length 1", png-0.18.1 transform/palette.rs), through
/// `decode_png` and `parse_bev` alike. Such a palette is an error naming
/// the file.
#[test]
fn a_palette_of_partial_entries_is_an_error_not_a_decoder_panic() {
    let path = Path::new("fuzz/0000000000.png");
    let good = fusenav_kitti::image::decode_png(path, &indexed_png(2, 1, 3)).unwrap();
    assert_eq!(good.get_pixel(1, 0).0, [7, 7, 7]);
    let err = fusenav_kitti::image::decode_png(path, &indexed_png(2, 1, 4))
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        "fuzz/0000000000.png: not a readable PNG image: its PLTE chunk of 4 bytes is not a whole number of RGB entries"
    );
    let err = fusenav_kitti::sidecar::parse_bev(Path::new("bev.png"), &indexed_png(64, 64, 7))
        .unwrap_err()
        .to_string();
    assert!(err.contains("PLTE chunk of 7 bytes"), "{err}");
}
