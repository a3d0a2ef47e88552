//! Dance datasets: readers, training windows, splits and normalisation statistics.
//!
//! [`Dataset::open`] reads three kinds of folder:
//! - the **FineDance layout** (also what `mathdance data synth` writes): `motion/*.npy`
//!   (T×315 FineDance SMPL-X rotations or our T×147; `.npz`/`.bvh` accepted there too),
//!   `music/<clip>.wav` or `music_wav/<clip>.wav`, and genre labels from `genres.json` or
//!   `label.json` (a JSON object clip → genre name or id) or `label_json/<clip>.json`
//!   (an object whose `genre`, `style2`, `style` or `style1` string names a genre);
//! - any other folder: every `.npz` (AMASS), `.bvh` and `.npy` file below it, recursively,
//!   as motion-only clips named by their relative path without extension.
//!
//! Every motion goes through `retarget::motion_io::load_motion`, so it arrives as 30 fps
//! root + 24 × 6D. Clips are sorted by name and split by [`Split::of`]. A file that cannot
//! be read stops the whole open with an error naming it, or — with
//! [`DatasetOptions::skip_bad`] — is logged, listed in [`Dataset::skipped`] and left out.
//!
//! ```no_run
//! use corpus::dataset::{windows, Dataset, DatasetOptions, NormStats, Split};
//! let ds = Dataset::open("corpus".as_ref(), &DatasetOptions { skip_bad: true })?;
//! let train = ds.clips(Split::Train);
//! let stats = NormStats::from_clips(train)?;
//! for (clip, start) in windows(train, 360, 30) {
//!     let frames = train[clip].window(start, 360); // 360 × 147 f32
//!     # let _ = (frames, &stats);
//! }
//! # Ok::<(), corpus::dataset::DataError>(())
//! ```

pub mod error;
pub mod norm;
pub mod split;

pub use error::DataError;
pub use norm::{NormStats, STD_FLOOR};
pub use split::Split;

use music::genres::genre_id;

use retarget::motion::{Motion, FRAME_DIMS};
use retarget::motion_io::load_motion;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Frames per training window (12 s at 30 fps), as in the paper.
pub const WINDOW_FRAMES: usize = 360;
/// Hop between training windows, frames.
pub const WINDOW_STRIDE: usize = 30;

/// How to open a dataset.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DatasetOptions {
    /// Skip (and report) unreadable files instead of failing.
    pub skip_bad: bool,
}

/// One clip: a motion, perhaps its music, perhaps its genre.
#[derive(Clone, Debug)]
pub struct Clip {
    /// Name (file stem; relative path without extension for nested folders).
    pub name: String,
    /// The motion, 30 fps, 147 dims per frame.
    pub motion: Motion,
    /// The music file, when the layout has one for this clip.
    pub music: Option<PathBuf>,
    /// Genre id (index into [`GENRES`]), when labelled with a known genre.
    pub genre: Option<u8>,
}

impl Clip {
    /// Frames `start .. start + len` as a flat row-major slice (`len × 147`); shorter
    /// when the clip ends first.
    pub fn window(&self, start: usize, len: usize) -> &[f32] {
        let d = self.motion.data();
        let a = (start * FRAME_DIMS).min(d.len());
        let b = ((start + len) * FRAME_DIMS).min(d.len());
        &d[a..b]
    }
}

/// A file left out by `skip_bad`, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SkippedFile {
    /// The file.
    pub path: PathBuf,
    /// The error it gave.
    pub reason: String,
}

/// Which kind of folder was read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// `motion/`, `music/`, labels (FineDance and the procedural corpus).
    FineDance,
    /// A folder of motion files only (AMASS `.npz`, `.bvh`, `.npy`).
    MotionFolder,
}

/// An opened dataset, its clips sorted by name within each split.
#[derive(Clone, Debug)]
pub struct Dataset {
    root: PathBuf,
    layout: Layout,
    splits: [Vec<Clip>; 3],
    skipped: Vec<SkippedFile>,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> DataError + '_ {
    move |source| DataError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn is_motion_file(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("npy" | "npz" | "bvh")
    )
}

/// Motion files under `dir` (recursively when `recurse`), sorted.
fn motion_files(dir: &Path, recurse: bool) -> Result<Vec<PathBuf>, DataError> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).map_err(io_err(&d))? {
            let entry = entry.map_err(io_err(&d))?;
            let p = entry.path();
            if p.is_dir() {
                if recurse {
                    stack.push(p);
                }
            } else if is_motion_file(&p) {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Clip name of a motion file: path relative to `base` without extension, `/`-separated.
fn clip_name(base: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(base).unwrap_or(file).with_extension("");
    rel.components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

/// Genre labels of the FineDance layout: clip → genre id (unknown genres left out).
fn read_labels(
    root: &Path,
    opts: &DatasetOptions,
    skipped: &mut Vec<SkippedFile>,
) -> Result<BTreeMap<String, u8>, DataError> {
    let mut labels = BTreeMap::new();
    let note_bad =
        |path: &Path, message: String, skipped: &mut Vec<SkippedFile>| -> Result<(), DataError> {
            if opts.skip_bad {
                tracing::warn!("skipping label file {}: {message}", path.display());
                skipped.push(SkippedFile {
                    path: path.to_path_buf(),
                    reason: message,
                });
                Ok(())
            } else {
                Err(DataError::Labels {
                    path: path.to_path_buf(),
                    message,
                })
            }
        };
    for name in ["genres.json", "label.json"] {
        let path = root.join(name);
        if !path.is_file() {
            continue;
        }
        let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        let map: BTreeMap<String, serde_json::Value> = match serde_json::from_str(&text) {
            Ok(m) => m,
            Err(e) => {
                note_bad(
                    &path,
                    format!("not a JSON object of clip → genre: {e}"),
                    skipped,
                )?;
                continue;
            }
        };
        for (clip, v) in map {
            let label = match &v {
                serde_json::Value::String(s) => Some(s.clone()),
                serde_json::Value::Number(n) => Some(n.to_string()),
                _ => None,
            };
            match label.as_deref().and_then(genre_id) {
                Some(id) => {
                    labels.insert(clip, id);
                }
                None => tracing::warn!(
                    "{}: clip {clip}: genre {v} is not one of the 16; left unlabelled",
                    path.display()
                ),
            }
        }
    }
    let dir = root.join("label_json");
    if dir.is_dir() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .map_err(io_err(&dir))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "json"))
            .collect();
        files.sort();
        for path in files {
            let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
            let v: serde_json::Value = match serde_json::from_str(&text) {
                Ok(v) => v,
                Err(e) => {
                    note_bad(&path, format!("invalid JSON: {e}"), skipped)?;
                    continue;
                }
            };
            let id = ["genre", "style2", "style", "style1"]
                .iter()
                .filter_map(|k| v.get(k).and_then(|x| x.as_str()))
                .find_map(genre_id);
            let clip = clip_name(&dir, &path);
            match id {
                Some(id) => {
                    labels.entry(clip).or_insert(id);
                }
                None => tracing::warn!(
                    "{}: no known genre in it; clip left unlabelled",
                    path.display()
                ),
            }
        }
    }
    Ok(labels)
}

/// The explicit split of an imported corpus (`splits.json`: clip → "train" | "val" |
/// "test"), empty when the folder has none.
fn read_splits(root: &Path) -> Result<BTreeMap<String, Split>, DataError> {
    let path = root.join("splits.json");
    if !path.is_file() {
        return Ok(BTreeMap::new());
    }
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    let raw: BTreeMap<String, String> =
        serde_json::from_str(&text).map_err(|e| DataError::Labels {
            path: path.clone(),
            message: format!("not a JSON object of clip → split: {e}"),
        })?;
    raw.into_iter()
        .map(|(clip, s)| {
            let split = Split::ALL
                .into_iter()
                .find(|x| x.name() == s)
                .ok_or_else(|| DataError::Labels {
                    path: path.clone(),
                    message: format!("clip {clip}: split `{s}` is not train, val or test"),
                })?;
            Ok((clip, split))
        })
        .collect()
}

impl Dataset {
    /// Open a dataset folder (see the module docs for the layouts understood).
    pub fn open(dir: &Path, opts: &DatasetOptions) -> Result<Dataset, DataError> {
        if !dir.is_dir() {
            return Err(DataError::Io {
                path: dir.to_path_buf(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "not a folder"),
            });
        }
        let mut skipped = Vec::new();
        let motion_dir = dir.join("motion");
        let (layout, base, files) = if motion_dir.is_dir() {
            (
                Layout::FineDance,
                motion_dir.clone(),
                motion_files(&motion_dir, false)?,
            )
        } else {
            (
                Layout::MotionFolder,
                dir.to_path_buf(),
                motion_files(dir, true)?,
            )
        };
        let labels = read_labels(dir, opts, &mut skipped)?;
        let mut clips = Vec::with_capacity(files.len());
        for file in files {
            let motion = match load_motion(&file) {
                Ok(m) => m,
                Err(e) if opts.skip_bad => {
                    let reason = retarget::error::one_line(&e);
                    tracing::warn!("skipping {}: {reason}", file.display());
                    skipped.push(SkippedFile {
                        path: file.clone(),
                        reason,
                    });
                    continue;
                }
                Err(e) => return Err(DataError::Motion(e)),
            };
            let name = clip_name(&base, &file);
            let music = match layout {
                Layout::FineDance => ["music", "music_wav"]
                    .iter()
                    .map(|d| dir.join(d).join(format!("{name}.wav")))
                    .find(|p| p.is_file()),
                Layout::MotionFolder => None,
            };
            let genre = labels.get(&name).copied();
            clips.push(Clip {
                name,
                motion,
                music,
                genre,
            });
        }
        if clips.is_empty() {
            return Err(DataError::Empty {
                dir: dir.to_path_buf(),
            });
        }
        let explicit = read_splits(dir)?;
        Ok(Self::split_clips(dir, layout, clips, skipped, &explicit))
    }

    /// A dataset from clips already in memory (split by name, sorted).
    pub fn from_clips(
        root: &Path,
        layout: Layout,
        clips: Vec<Clip>,
        skipped: Vec<SkippedFile>,
    ) -> Dataset {
        Self::split_clips(root, layout, clips, skipped, &BTreeMap::new())
    }

    /// Clips sorted into splits: `explicit`'s where it names the clip, else by name.
    fn split_clips(
        root: &Path,
        layout: Layout,
        mut clips: Vec<Clip>,
        skipped: Vec<SkippedFile>,
        explicit: &BTreeMap<String, Split>,
    ) -> Dataset {
        clips.sort_by(|a, b| a.name.cmp(&b.name));
        let mut splits: [Vec<Clip>; 3] = [Vec::new(), Vec::new(), Vec::new()];
        for c in clips {
            let split = explicit
                .get(&c.name)
                .copied()
                .unwrap_or_else(|| Split::of(&c.name));
            let i = match split {
                Split::Train => 0,
                Split::Val => 1,
                Split::Test => 2,
            };
            splits[i].push(c);
        }
        Dataset {
            root: root.to_path_buf(),
            layout,
            splits,
            skipped,
        }
    }

    /// The clips of one split, sorted by name.
    pub fn clips(&self, split: Split) -> &[Clip] {
        match split {
            Split::Train => &self.splits[0],
            Split::Val => &self.splits[1],
            Split::Test => &self.splits[2],
        }
    }

    /// Every clip, train then val then test.
    pub fn all_clips(&self) -> impl Iterator<Item = &Clip> {
        self.splits.iter().flatten()
    }

    /// Number of clips over all splits.
    pub fn len(&self) -> usize {
        self.splits.iter().map(Vec::len).sum()
    }

    /// True when there are no clips (never after a successful [`Self::open`]).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Files left out by `skip_bad`.
    pub fn skipped(&self) -> &[SkippedFile] {
        &self.skipped
    }

    /// The folder it was read from.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Which layout it was read as.
    pub fn layout(&self) -> Layout {
        self.layout
    }
}

/// Training windows: `(clip index, start frame)` for every window of `len` frames whose
/// start is a multiple of `stride` and which lies wholly inside its clip. Clips shorter
/// than `len` give none (pad them yourself if you need them). `stride` 0 is taken as 1.
pub fn windows(clips: &[Clip], len: usize, stride: usize) -> Vec<(usize, usize)> {
    let stride = stride.max(1);
    let mut out = Vec::new();
    for (i, c) in clips.iter().enumerate() {
        let t = c.motion.num_frames();
        if len == 0 || t < len {
            continue;
        }
        out.extend((0..=t - len).step_by(stride).map(|s| (i, s)));
    }
    out
}
