//! File-tree shapes: KITTI layouts (odometry root or sequence, raw date
//! folder or drive, object split, a root holding all three) with missing
//! folders and files, gaps and stray frame numbers, odd names, folders
//! where files belong and files where folders do, symlink loops, broken
//! links, huge sparse files and fusenav's sidecar; every discovery and
//! opening function runs on them, then what `inspect`, `run`, the dataset
//! and the converter read.

use std::path::{Component, Path, PathBuf};

use fusenav_kitti::dataset::{CustomSplit, DatasetConfig, Part, Split, WindowConfig};
use fusenav_kitti::sequence::{
    colour_projection, discover_with, open_object_split, open_odometry_sequence_with,
    open_raw_drive_with, Layout, Sequence,
};
use fusenav_kitti::sidecar;
use fusenav_kitti::times::TimeCheck;

use crate::container::{self, Parts};
use crate::mutate::{mutate, Kind};
use crate::rng::Rng;
use crate::seeds::{frame_record, Seeds};
use crate::targets::{Generate, Run, Target};

/// Kinds of tree entries, the prefix of a part's name: a folder, a file
/// (the part's bytes), a symlink (to the part's text) or a sparse file (of
/// the length the part's text gives).
const DIR: &str = "d:";
const FILE: &str = "f:";
const LINK: &str = "l:";
const SPARSE: &str = "s:";

/// Frame names that are not plain consecutive numbers.
const STRAY: &[&str] = &[
    "9999999999",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999",
    "1000000",
    "0000001000000",
    "5",
    "+5",
    "-1",
    "0x10",
    "\u{0663}",
    "00000 1",
    "",
    ".",
    "0000000000000000000001",
];

struct Tree<'a> {
    rng: &'a mut Rng,
    seeds: &'a Seeds,
    parts: Parts,
}

impl Tree<'_> {
    fn dir(&mut self, path: &str) {
        self.parts.push((format!("{DIR}{path}"), Vec::new()));
    }

    fn file(&mut self, path: &str, bytes: Vec<u8>) {
        self.parts.push((format!("{FILE}{path}"), bytes));
    }

    /// A text file from seeds, mutated one time in four.
    fn text(&mut self, path: &str, seeds: &[Vec<u8>], dictionary: &[Vec<u8>]) {
        let mut bytes = self.rng.pick(seeds).clone();
        if self.rng.one_in(4) {
            mutate(self.rng, &mut bytes, Kind::Text, seeds, dictionary);
        }
        self.file(path, bytes);
    }

    /// Frame numbers: mostly 0..n, sometimes with a gap, an offset, a long
    /// sequence (for samples), stray or odd names.
    fn numbers(&mut self, width: usize) -> Vec<String> {
        let n = if self.rng.one_in(10) {
            self.rng.between(24, 27)
        } else {
            self.rng.below(6)
        };
        let start = if self.rng.one_in(8) {
            self.rng.between(1, 3)
        } else {
            0
        };
        let mut numbers: Vec<String> = (start..start + n).map(|i| format!("{i:0width$}")).collect();
        if !numbers.is_empty() && self.rng.one_in(6) {
            let i = self.rng.below(numbers.len());
            numbers.remove(i);
        }
        if self.rng.one_in(5) {
            numbers.push(self.rng.pick(STRAY).to_string());
        }
        numbers
    }

    fn scan(&mut self, path: &str) {
        match self.rng.below(24) {
            0 => {
                self.parts.push((
                    format!("{SPARSE}{path}"),
                    (1u64 << 40).to_string().into_bytes(),
                ));
            }
            1 => self.dir(path),
            2 => {
                let bytes = self.rng.bytes(17);
                self.file(path, bytes);
            }
            _ => {
                let seed = self.rng.pick(&self.seeds.scans);
                let points = self.rng.below(16).min(seed.len() / 16);
                let mut bytes = seed[..points * 16].to_vec();
                if self.rng.one_in(6) {
                    mutate(self.rng, &mut bytes, Kind::Binary, &self.seeds.scans, &[]);
                }
                self.file(path, bytes);
            }
        }
    }

    fn image(&mut self, path: &str) {
        match self.rng.below(24) {
            0 => {
                self.parts.push((
                    format!("{SPARSE}{path}"),
                    (64u64 << 20 | 1).to_string().into_bytes(),
                ));
            }
            1 => self.dir(path),
            2 => self.file(path, Vec::new()),
            3 => {
                let png = self.rng.pick(&self.seeds.pngs).clone();
                self.file(path, png);
            }
            _ => {
                let mut png = self.rng.pick(&self.seeds.tiny_pngs).clone();
                if self.rng.one_in(6) {
                    mutate(self.rng, &mut png, Kind::Png, &self.seeds.tiny_pngs, &[]);
                }
                self.file(path, png);
            }
        }
    }

    /// `count` lines from the start of a seed, repeated as needed.
    fn lines(&mut self, seeds: &[Vec<u8>], count: usize) -> Vec<u8> {
        let seed = String::from_utf8_lossy(self.rng.pick(seeds).as_slice()).into_owned();
        let lines: Vec<&str> = seed.lines().collect();
        let mut out = String::new();
        for i in 0..count {
            if let Some(line) = lines.get(i % lines.len().max(1)) {
                out.push_str(line);
                out.push('\n');
            }
        }
        if self.rng.one_in(6) {
            let mut bytes = out.into_bytes();
            mutate(self.rng, &mut bytes, Kind::Text, seeds, &[]);
            return bytes;
        }
        out.into_bytes()
    }

    /// A count near `n`: mostly `n`, sometimes off by one or two.
    fn about(&mut self, n: usize) -> usize {
        if self.rng.one_in(4) {
            (n + self.rng.below(5)).saturating_sub(2)
        } else {
            n
        }
    }

    fn odometry_sequence(&mut self, dir: &str, id: &str, poses_dir: Option<&str>) {
        let numbers = self.numbers(6);
        let seq = format!("{dir}{id}");
        self.dir(&seq);
        for number in &numbers {
            if !self.rng.one_in(6) {
                self.scan(&format!("{seq}/velodyne/{number}.bin"));
            }
            if !self.rng.one_in(6) {
                self.image(&format!("{seq}/image_2/{number}.png"));
            }
        }
        let n = numbers.len();
        if !self.rng.one_in(5) {
            let seeds = self.seeds.odometry_calibs.clone();
            self.text(&format!("{seq}/calib.txt"), &seeds, &[]);
        }
        if !self.rng.one_in(4) {
            let count = self.about(n);
            let times: String = (0..count)
                .map(|i| format!("{:e}\n", i as f64 * 0.1))
                .collect();
            let mut bytes = times.into_bytes();
            if self.rng.one_in(6) {
                mutate(
                    self.rng,
                    &mut bytes,
                    Kind::Text,
                    &self.seeds.times.clone(),
                    &[],
                );
            }
            self.file(&format!("{seq}/times.txt"), bytes);
        }
        if let Some(poses_dir) = poses_dir {
            if !self.rng.one_in(4) {
                let count = self.about(n);
                let bytes = self.lines(&self.seeds.poses.clone(), count);
                self.file(&format!("{poses_dir}{id}.txt"), bytes);
            }
        }
        if self.rng.one_in(3) {
            self.sidecar(&seq, n);
        }
    }

    fn sidecar(&mut self, seq: &str, n: usize) {
        let seeds = self.seeds.sequence_json.clone();
        self.text(&format!("{seq}/fusenav/sequence.json"), &seeds, &[]);
        let count = self.about(n);
        let mut frames: Vec<u8> = (0..count)
            .flat_map(|i| (frame_record(i) + "\n").into_bytes())
            .collect();
        if self.rng.one_in(5) {
            mutate(
                self.rng,
                &mut frames,
                Kind::Text,
                &self.seeds.frames_jsonl.clone(),
                &[],
            );
        }
        self.file(&format!("{seq}/fusenav/frames.jsonl"), frames);
        for i in 0..self.about(n) {
            let mut bev = self.rng.pick(&self.seeds.bevs).clone();
            if self.rng.one_in(8) {
                mutate(self.rng, &mut bev, Kind::Png, &self.seeds.bevs.clone(), &[]);
            }
            self.file(&format!("{seq}/fusenav/bev/{i:06}.png"), bev);
        }
    }

    fn odometry_root(&mut self, root: &str) {
        for id in ["00", "01", "07"].iter().take(self.rng.between(1, 3)) {
            self.odometry_sequence(
                &format!("{root}sequences/"),
                id,
                Some(&format!("{root}poses/")),
            );
        }
    }

    fn raw_calibration(&mut self, date: &str) {
        let files = [
            ("calib_cam_to_cam.txt", self.seeds.cam_to_cam.clone()),
            ("calib_velo_to_cam.txt", self.seeds.velo_to_cam.clone()),
            ("calib_imu_to_velo.txt", self.seeds.imu_to_velo.clone()),
        ];
        for (name, seed) in files {
            if !self.rng.one_in(10) {
                self.text(&format!("{date}{name}"), &[seed], &[]);
            }
        }
    }

    fn raw_drive(&mut self, drive: &str) {
        let numbers = self.numbers(10);
        self.dir(drive);
        let oxts = self.rng.one_in(2);
        for number in &numbers {
            if !self.rng.one_in(6) {
                self.scan(&format!("{drive}velodyne_points/data/{number}.bin"));
            }
            if !self.rng.one_in(6) {
                self.image(&format!("{drive}image_02/data/{number}.png"));
            }
            if oxts && !self.rng.one_in(10) {
                let seeds = self.seeds.oxts.clone();
                self.text(&format!("{drive}oxts/data/{number}.txt"), &seeds, &[]);
            }
        }
        if self.rng.one_in(2) {
            let count = self.about(numbers.len());
            let bytes = self.lines(&self.seeds.raw_timestamps.clone(), count);
            let which = *self.rng.pick(&["velodyne_points", "image_02"]);
            self.file(&format!("{drive}{which}/timestamps.txt"), bytes);
        }
    }

    fn raw_date(&mut self, root: &str) {
        let date = format!("{root}2011_09_26/");
        self.raw_calibration(&date);
        for name in ["2011_09_26_drive_0001_sync", "2011_09_26_drive_0002_sync"]
            .iter()
            .take(self.rng.between(1, 2))
        {
            self.raw_drive(&format!("{date}{name}/"));
        }
    }

    fn object_split(&mut self, split: &str) {
        let numbers = self.numbers(6);
        for number in &numbers {
            if !self.rng.one_in(8) {
                let seeds = self.seeds.object_calibs.clone();
                self.text(&format!("{split}calib/{number}.txt"), &seeds, &[]);
            }
            if !self.rng.one_in(6) {
                self.scan(&format!("{split}velodyne/{number}.bin"));
            }
            if !self.rng.one_in(6) {
                self.image(&format!("{split}image_2/{number}.png"));
            }
        }
        self.dir(&format!("{split}calib"));
    }

    /// Odd shapes added to whatever layout was made.
    fn oddities(&mut self) {
        let dirs: Vec<String> = self
            .parts
            .iter()
            .filter_map(|(name, _)| name.get(2..))
            .filter_map(|p| {
                Path::new(p)
                    .parent()
                    .map(|d| d.to_string_lossy().into_owned())
            })
            .filter(|d| !d.is_empty())
            .collect();
        let somewhere = |rng: &mut Rng| -> String {
            if dirs.is_empty() {
                String::new()
            } else {
                format!("{}/", rng.pick(&dirs))
            }
        };
        for _ in 0..self.rng.below(4) {
            let at = somewhere(self.rng);
            match self.rng.below(10) {
                0 => self.parts.insert(
                    0,
                    (
                        format!("{FILE}{}", at.trim_end_matches('/')),
                        b"a file where a folder was".to_vec(),
                    ),
                ),
                1 => self.parts.push((format!("{LINK}{at}loop"), b".".to_vec())),
                2 => self.parts.push((format!("{LINK}{at}up"), b"..".to_vec())),
                3 => self
                    .parts
                    .push((format!("{LINK}{at}broken.bin"), b"nowhere/0.bin".to_vec())),
                4 => {
                    let name = *self.rng.pick(&[
                        ".DS_Store",
                        "000001.bin~",
                        ".000001.bin.partial",
                        "notes.txt",
                        "000001.BIN",
                        "séquence",
                        "a b",
                        "x.png",
                    ]);
                    self.file(&format!("{at}{name}"), b"stray".to_vec());
                }
                5 => {
                    let name = *self.rng.pick(&[
                        "velodyne",
                        "image_2",
                        "calib",
                        "sequences",
                        "image_02",
                        "velodyne_points",
                        "oxts",
                        "data",
                        "poses",
                        "training",
                    ]);
                    self.dir(&format!("{at}{name}"));
                }
                6 => {
                    let name = self.rng.pick(STRAY).to_string();
                    let ext = *self.rng.pick(&["bin", "png", "txt"]);
                    let bytes = self.rng.bytes(16);
                    self.file(&format!("{at}{name}.{ext}"), bytes);
                }
                7 => self.parts.push((
                    format!("{SPARSE}{at}times.txt"),
                    (1u64 << 40).to_string().into_bytes(),
                )),
                8 => {
                    let seeds = self.seeds.configs.clone();
                    self.text(&format!("{at}calib.txt"), &seeds, &[]);
                }
                _ => {
                    // Everything one level deeper.
                    for (name, _) in &mut self.parts {
                        name.insert_str(2, "deeper/");
                    }
                }
            }
        }
    }
}

pub fn generate(rng: &mut Rng, seeds: &Seeds) -> Vec<u8> {
    let shape = rng.below(8);
    let mut tree = Tree {
        rng,
        seeds,
        parts: Vec::new(),
    };
    match shape {
        0 | 1 => tree.odometry_root(""),
        2 => tree.odometry_sequence("", "04", None),
        3 => tree.raw_date(""),
        4 => tree.raw_drive("2011_09_26_drive_0005_sync/"),
        5 => {
            let split = if tree.rng.one_in(2) { "" } else { "training/" };
            tree.object_split(split);
        }
        6 => {
            tree.odometry_root("odometry/");
            tree.raw_date("raw/");
            tree.object_split("object/training/");
        }
        _ => {
            for _ in 0..tree.rng.below(6) {
                let name = tree.rng.pick(STRAY).to_string();
                tree.file(&format!("junk/{name}.bin"), Vec::new());
            }
        }
    }
    if tree.rng.one_in(2) {
        tree.oddities();
    }
    container::encode(&tree.parts)
}

/// A relative path of plain names only (a saved input cannot write outside
/// the scratch folder).
fn inside(root: &Path, rel: &str) -> Option<PathBuf> {
    let rel = Path::new(rel);
    rel.components()
        .all(|c| matches!(c, Component::Normal(_)))
        .then(|| root.join(rel))
}

/// Creates the tree's entries under `root`; entries that cannot be made
/// (a file where a folder already is) are left out, as on a real disk.
pub fn materialize(root: &Path, parts: &Parts) {
    for (name, bytes) in parts {
        let (kind, rel) = name.split_at(name.len().min(2));
        let Some(path) = inside(root, rel) else {
            continue;
        };
        if let Some(parent) = path.parent() {
            let _ = std::fs::create_dir_all(parent);
        }
        match kind {
            DIR => {
                let _ = std::fs::create_dir_all(&path);
            }
            FILE => {
                let _ = std::fs::write(&path, bytes);
            }
            LINK => {
                #[cfg(unix)]
                {
                    let target = String::from_utf8_lossy(bytes).into_owned();
                    if !Path::new(&target).is_absolute() {
                        let _ = std::os::unix::fs::symlink(target, &path);
                    }
                }
            }
            SPARSE => {
                let len: u64 = String::from_utf8_lossy(bytes).parse().unwrap_or(0);
                if let Ok(file) = std::fs::File::create(&path) {
                    let _ = file.set_len(len.min(1 << 40));
                }
            }
            _ => {}
        }
    }
}

/// What `inspect`, `run` and the sample loader read of a sequence.
fn exercise(sequence: &Sequence) {
    let _ = fusenav_kitti::inspect::inspect_sequence(sequence, 3).map(|r| r.to_string());
    let _ = sequence.check_image_sizes();
    let _ = sequence.velo_poses();
    let _ = sequence.numbering.to_string();
    for i in 0..sequence.len().min(3) {
        let _ = sequence.read_frame(i);
        let _ = colour_projection(sequence, i);
    }
    let root = &sequence.root;
    let _ = sidecar::read_frames(&sidecar::frames_path(root));
    let _ = sidecar::read_sequence_info(&sidecar::sequence_info_path(root));
    let _ = sidecar::read_bev(&sidecar::bev_path(root, 0));
}

/// Folders of the tree down to `depth` levels (not following links).
fn folders(root: &Path, depth: usize, out: &mut Vec<PathBuf>) {
    out.push(root.to_path_buf());
    if depth == 0 {
        return;
    }
    let Ok(entries) = std::fs::read_dir(root) else {
        return;
    };
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
        .map(|e| e.path())
        .collect();
    dirs.sort();
    for dir in dirs {
        folders(&dir, depth - 1, out);
    }
}

/// Reads the tree every way fusenav does; true when discovery found a
/// sequence that every check let through.
pub fn read_tree(root: &Path, out: &Path) -> bool {
    let mut found = Vec::new();
    for check in [TimeCheck::Strict, TimeCheck::Lenient] {
        if let Ok(sequences) = discover_with(root, check) {
            for sequence in sequences.iter().take(4) {
                exercise(sequence);
            }
            found = sequences;
        }
    }
    let accepted = !found.is_empty();
    let mut dirs = Vec::new();
    folders(root, 3, &mut dirs);
    for dir in dirs.iter().take(24) {
        if let Ok(s) = open_odometry_sequence_with(dir, TimeCheck::Lenient) {
            exercise(&s);
        }
        if let Ok(s) = open_raw_drive_with(dir, TimeCheck::Lenient) {
            exercise(&s);
        }
        if let Ok(s) = open_object_split(dir) {
            exercise(&s);
        }
    }
    // The dataset and its samples, for every folder holding `sequences/`.
    for dir in dirs.iter().filter(|d| d.join("sequences").is_dir()).take(2) {
        let mut ids: Vec<String> = std::fs::read_dir(dir.join("sequences"))
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .filter_map(|e| e.file_name().to_str().map(String::from))
            .collect();
        ids.sort();
        let config = DatasetConfig {
            root: dir.clone(),
            split: Split::Custom(CustomSplit {
                train: ids,
                val: Vec::new(),
                test: Vec::new(),
            }),
            window: WindowConfig {
                history: 2,
                horizon: 20,
                stride: 2,
            },
        };
        if let Ok(set) = fusenav_data::SampleSet::open(&config, Part::Train) {
            for i in 0..set.len().min(2) {
                let _ = set.load(i);
                let _ = set.load_delayed(i, 1, 2);
            }
        }
    }
    // The converter, on the raw drives found.
    for sequence in found.iter().filter(|s| s.layout == Layout::Raw).take(1) {
        let _ = fusenav_kitti::convert::convert_raw_drive(
            &sequence.root,
            out,
            "00",
            true,
            &mut |_, _| {},
        );
    }
    accepted
}

pub fn target(seeds: &Seeds, scratch: PathBuf) -> Target {
    let seeds_for_trees = seeds.clone();
    let generate: Generate = Box::new(move |rng| generate(rng, &seeds_for_trees));
    let run: Run = Box::new(move |b| {
        let Some(parts) = container::decode(b) else {
            return false;
        };
        let _ = std::fs::remove_dir_all(&scratch);
        let root = scratch.join("root");
        std::fs::create_dir_all(&root).expect("the tree scratch folder");
        materialize(&root, &parts);
        read_tree(&root, &scratch.join("out"))
    });
    Target {
        name: "tree",
        about: "file trees (discover, the three openers, inspect, frames, sidecar, dataset samples, convert)",
        slow: false,
        generate,
        run,
    }
}
