//! Real motion capture into the corpus layout: a folder of BVH files (any skeleton the
//! BVH importer recognises, any frame rate, any unit) becomes `motion/*.npy` (SMPL, 30 fps)
//! with a deterministic train / validation / test split by trial and the provenance of
//! every clip in `corpus.json`.
//!
//! - A clip's *subject* is the folder holding its file (relative to the import root; the
//!   root itself for files directly in it), its *trial* the file's stem.
//! - The split holds out trials of **every** subject: a subject's trials are ordered by
//!   the FNV-1a hash of their split key, the first tenth (at least one, when the subject
//!   has two or more) goes to test, the next twentieth (at least one, from three trials
//!   on) to validation, the rest to training. The key is the trial name without a leading
//!   `<number>_` (CMU's subject prefix), so the same trial number of two subjects — the
//!   lead and the follow of one salsa take — lands in the same split: no take is half in
//!   training and half held out. The same files give the same split on every
//!   machine; `splits.json` records it and [`crate::dataset::Dataset`] honours it.
//! - `--fps` overrides the frame rate of files whose header is wrong (CMU's salsa
//!   conversions say 120 fps and were captured at 60).
//! - The import never half-writes: everything goes to a temporary folder beside the
//!   output, renamed into place at the end.

use crate::dataset::split::fnv1a64;
use crate::dataset::Split;
use retarget::bvh::{import_bvh, BvhFile};
use retarget::error::MotionError;
use retarget::motion_io::write_npy;
use retarget::{Motion, Skeleton};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Clips shorter than this after import are refused (a zero-length or one-pose file).
pub const MIN_CLIP_FRAMES: usize = 8;
/// Frame rates an override or a header may give.
pub const FPS_RANGE: std::ops::RangeInclusive<f64> = 1.0..=1000.0;

/// What an import is told about its source.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// Where the files come from (a URL, a repository, a description).
    pub source: String,
    /// The licence the files are under (kept with every clip).
    pub licence: String,
    /// Frame rate to use instead of the files' headers.
    pub fps_override: Option<f64>,
}

/// Why an import failed. No output is left behind.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// A folder or file could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A BVH file could not be imported.
    #[error(transparent)]
    Motion(#[from] MotionError),
    /// A file imports to (almost) nothing.
    #[error("{}: {frames} frames after import; at least {MIN_CLIP_FRAMES} are needed", path.display())]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Frames it gave.
        frames: usize,
    },
    /// The frame rate (header or override) is not plausible.
    #[error("{}: frame rate {fps} fps is outside 1..=1000", path.display())]
    FrameRate {
        /// The file (or the import root for an override).
        path: PathBuf,
        /// The rate.
        fps: f64,
    },
    /// No BVH file under the source folders.
    #[error("{}: no .bvh files found", path.display())]
    Empty {
        /// The folder.
        path: PathBuf,
    },
    /// Two files would make the same clip name.
    #[error("{} and {}: both would be clip `{name}`", first.display(), second.display())]
    DuplicateName {
        /// The clip name.
        name: String,
        /// One file.
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },
    /// The output exists already.
    #[error("{}: already exists; choose a new folder (an import never overwrites)", path.display())]
    OutputExists {
        /// The output folder.
        path: PathBuf,
    },
    /// The manifest could not be encoded.
    #[error("encoding the corpus manifest")]
    Manifest(#[source] serde_json::Error),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ImportError + '_ {
    move |source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// One imported clip, as `corpus.json` lists it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ImportedClip {
    /// Clip name (`<subject>_<trial>`; the file is `motion/<name>.npy`).
    pub name: String,
    /// The subject (folder).
    pub subject: String,
    /// The trial (file stem).
    pub trial: String,
    /// The source file, relative to the folder it was imported from.
    pub source_file: String,
    /// The frame rate in the file's header (1 / `Frame Time`).
    pub header_fps: f64,
    /// The frame rate used (the override, or the header snapped to a whole rate).
    pub used_fps: f64,
    /// Frames at 30 fps.
    pub frames: usize,
    /// Its split.
    pub split: &'static str,
    /// The skeleton naming scheme the importer recognised.
    pub skeleton: &'static str,
}

/// What an import wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ImportReport {
    /// Where the files came from.
    pub source: String,
    /// Their licence.
    pub licence: String,
    /// The clips, sorted by name.
    pub clips: Vec<ImportedClip>,
}

impl ImportReport {
    /// Minutes of motion in `split`.
    pub fn minutes(&self, split: Split) -> f64 {
        self.clips
            .iter()
            .filter(|c| c.split == split.name())
            .map(|c| c.frames as f64 / 30.0 / 60.0)
            // Not `sum()`: an empty f64 sum is −0.0, which prints as "-0.00 min".
            .fold(0.0, |a, m| a + m)
    }
}

/// `.bvh` files under `dir`, recursively, sorted.
fn bvh_files(dir: &Path) -> Result<Vec<PathBuf>, ImportError> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).map_err(io(&d))? {
            let p = entry.map_err(io(&d))?.path();
            if p.is_dir() {
                stack.push(p);
            } else if p
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| e.eq_ignore_ascii_case("bvh"))
            {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// One BVH file on the SMPL skeleton at 30 fps, with its header rate and skeleton.
fn import_file(
    path: &Path,
    fps_override: Option<f64>,
) -> Result<(Motion, f64, f64, &'static str), ImportError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let mut file = BvhFile::parse(&String::from_utf8_lossy(&bytes), path)?;
    let header_fps = file.fps();
    let used = fps_override.unwrap_or(header_fps);
    if !used.is_finite() || !FPS_RANGE.contains(&used) {
        return Err(ImportError::FrameRate {
            path: path.to_path_buf(),
            fps: used,
        });
    }
    file.frame_time_s = 1.0 / used;
    let import = import_bvh(&file, &Skeleton::smpl_neutral(), path)?;
    if import.motion.num_frames() < MIN_CLIP_FRAMES {
        return Err(ImportError::TooShort {
            path: path.to_path_buf(),
            frames: import.motion.num_frames(),
        });
    }
    Ok((
        import.motion,
        header_fps,
        import.source_fps,
        import.scheme.label(),
    ))
}

/// A trial's split key: its name without a leading `<number>_`.
fn split_key(trial: &str) -> &str {
    match trial.split_once('_') {
        Some((head, rest)) if !head.is_empty() && head.bytes().all(|b| b.is_ascii_digit()) => rest,
        _ => trial,
    }
}

/// The split of each trial of one subject (see the module docs).
pub fn split_trials(trials: &[String]) -> BTreeMap<String, Split> {
    let mut order: Vec<&String> = trials.iter().collect();
    order.sort_by_key(|t| (fnv1a64(split_key(t).as_bytes()), (*t).clone()));
    let n = order.len();
    let test = if n >= 2 { n.div_ceil(10) } else { 0 };
    let val = if n >= 3 { n.div_ceil(20) } else { 0 };
    order
        .into_iter()
        .enumerate()
        .map(|(i, t)| {
            let s = if i < test {
                Split::Test
            } else if i < test + val {
                Split::Val
            } else {
                Split::Train
            };
            (t.clone(), s)
        })
        .collect()
}

/// Imports every BVH file under each of `sources` into a new corpus folder `out`.
pub fn import_bvh_folders(
    sources: &[PathBuf],
    out: &Path,
    opts: &ImportOptions,
) -> Result<ImportReport, ImportError> {
    if out.exists() {
        return Err(ImportError::OutputExists {
            path: out.to_path_buf(),
        });
    }
    if let Some(fps) = opts.fps_override {
        if !fps.is_finite() || !FPS_RANGE.contains(&fps) {
            return Err(ImportError::FrameRate {
                path: out.to_path_buf(),
                fps,
            });
        }
    }
    // Every file, its subject and trial, before anything is written.
    let mut planned: BTreeMap<String, (PathBuf, String, String, String)> = BTreeMap::new();
    for root in sources {
        let files = bvh_files(root)?;
        if files.is_empty() {
            return Err(ImportError::Empty { path: root.clone() });
        }
        let root_name = root
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "root".into());
        for f in files {
            let rel = f.strip_prefix(root).unwrap_or(&f);
            let subject = rel
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .map(|p| p.to_string_lossy().replace(['/', '\\'], "_"))
                .unwrap_or_else(|| root_name.clone());
            let trial = f
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let name = format!("{subject}_{trial}").replace([' ', '/', '\\'], "_");
            let source_file = format!("{root_name}/{}", rel.to_string_lossy());
            if let Some((first, ..)) = planned.get(&name) {
                return Err(ImportError::DuplicateName {
                    name,
                    first: first.clone(),
                    second: f,
                });
            }
            planned.insert(name, (f, subject, trial, source_file));
        }
    }
    // Splits per subject.
    let mut by_subject: BTreeMap<&str, Vec<String>> = BTreeMap::new();
    for (_, subject, trial, _) in planned.values() {
        by_subject.entry(subject).or_default().push(trial.clone());
    }
    let split_of: BTreeMap<(String, String), Split> = by_subject
        .iter()
        .flat_map(|(subject, trials)| {
            split_trials(trials)
                .into_iter()
                .map(move |(t, s)| ((subject.to_string(), t), s))
        })
        .collect();
    // Write into a temporary folder beside the output, then rename.
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let tmp = tempfile::Builder::new()
        .prefix(".mathdance-import-")
        .tempdir_in(parent)
        .map_err(io(parent))?;
    let motion_dir = tmp.path().join("motion");
    std::fs::create_dir_all(&motion_dir).map_err(io(&motion_dir))?;
    let mut clips = Vec::with_capacity(planned.len());
    for (name, (file, subject, trial, source_file)) in planned {
        let (motion, header_fps, used_fps, skeleton) = import_file(&file, opts.fps_override)?;
        write_npy(&motion_dir.join(format!("{name}.npy")), &motion)?;
        let split = split_of
            .get(&(subject.clone(), trial.clone()))
            .copied()
            .unwrap_or(Split::Train);
        tracing::info!(clip = %name, frames = motion.num_frames(), split = split.name(), "imported");
        clips.push(ImportedClip {
            name,
            subject,
            trial,
            source_file,
            header_fps,
            used_fps,
            frames: motion.num_frames(),
            split: split.name(),
            skeleton,
        });
    }
    let report = ImportReport {
        source: opts.source.clone(),
        licence: opts.licence.clone(),
        clips,
    };
    let splits: BTreeMap<&str, &str> = report
        .clips
        .iter()
        .map(|c| (c.name.as_str(), c.split))
        .collect();
    write_json(&tmp.path().join("splits.json"), &splits)?;
    write_json(&tmp.path().join("corpus.json"), &report)?;
    let readme = tmp.path().join("README.md");
    std::fs::write(
        &readme,
        format!(
            "# Imported motion capture\n\nSource: {}\n\nLicence: {}\n\n{} clips; \
             `corpus.json` lists each clip's source file, frame rates and split, \
             `splits.json` the split.\n",
            report.source,
            report.licence,
            report.clips.len()
        ),
    )
    .map_err(io(&readme))?;
    let kept = tmp.keep();
    std::fs::rename(&kept, out).map_err(io(out))?;
    Ok(report)
}

/// Writes `value` as pretty JSON to `path`.
fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), ImportError> {
    let text = serde_json::to_string_pretty(value).map_err(ImportError::Manifest)?;
    std::fs::write(path, text).map_err(io(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_split_has_zero_minutes_not_minus_zero() {
        let r = ImportReport {
            source: String::new(),
            licence: String::new(),
            clips: Vec::new(),
        };
        let m = r.minutes(Split::Val);
        assert!(m == 0.0 && m.is_sign_positive(), "{m}");
        assert_eq!(format!("{m:.2}"), "0.00");
    }

    #[test]
    fn every_subject_with_two_trials_keeps_one_out_and_the_split_is_deterministic() {
        let trials: Vec<String> = (1..=14).map(|i| format!("60_{i:02}")).collect();
        let a = split_trials(&trials);
        let mut shuffled = trials.clone();
        shuffled.reverse();
        assert_eq!(a, split_trials(&shuffled));
        let count = |s| a.values().filter(|&&x| x == s).count();
        assert_eq!((count(Split::Test), count(Split::Val)), (2, 1));
        assert_eq!(count(Split::Train), 11);
        let two = split_trials(&["a".into(), "b".into()]);
        assert_eq!(two.values().filter(|&&x| x == Split::Test).count(), 1);
        let one = split_trials(&["a".into()]);
        assert_eq!(one.values().next(), Some(&Split::Train));
    }

    /// A BVH of `frames` frames of smooth random motion on the SMPL skeleton at `fps`.
    fn bvh(seed: u64, frames: usize, fps: f32) -> String {
        let m = crate::random_smooth_motion(seed, frames).unwrap();
        let text = retarget::bvh::bvh_string(&m, &Skeleton::smpl_neutral());
        text.replace(
            "Frame Time: 0.0333333",
            &format!("Frame Time: {:.7}", 1.0 / fps),
        )
    }

    fn opts() -> ImportOptions {
        ImportOptions {
            source: "test".into(),
            licence: "CC0".into(),
            fps_override: None,
        }
    }

    #[test]
    fn a_folder_of_subjects_imports_with_splits_the_dataset_honours() {
        let dir = tempfile::tempdir().unwrap();
        let src = dir.path().join("src");
        for subject in ["60", "61"] {
            std::fs::create_dir_all(src.join(subject)).unwrap();
            for t in 1..=4 {
                let text = bvh(t, 90, 60.0);
                std::fs::write(
                    src.join(subject).join(format!("{subject}_{t:02}.bvh")),
                    text,
                )
                .unwrap();
            }
        }
        let out = dir.path().join("corpus");
        let report = import_bvh_folders(std::slice::from_ref(&src), &out, &opts()).unwrap();
        assert_eq!(report.clips.len(), 8);
        // 90 frames at 60 fps are 45 frames at 30 fps.
        assert!(report
            .clips
            .iter()
            .all(|c| c.frames == 45 && c.used_fps == 60.0));
        for subject in ["60", "61"] {
            let test = report
                .clips
                .iter()
                .filter(|c| c.subject == subject && c.split == "test")
                .count();
            assert_eq!(test, 1, "subject {subject}");
        }
        // The same take of the two subjects is in the same split.
        for c in report.clips.iter().filter(|c| c.subject == "60") {
            let partner = report
                .clips
                .iter()
                .find(|p| p.subject == "61" && p.trial[2..] == c.trial[2..])
                .unwrap();
            assert_eq!(c.split, partner.split, "{}", c.trial);
        }
        let ds = crate::dataset::Dataset::open(&out, &Default::default()).unwrap();
        for c in &report.clips {
            let split = Split::ALL
                .into_iter()
                .find(|s| s.name() == c.split)
                .unwrap();
            assert!(
                ds.clips(split).iter().any(|x| x.name == c.name),
                "{}",
                c.name
            );
        }
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("corpus.json")).unwrap())
                .unwrap();
        assert_eq!(manifest["licence"], "CC0");
        assert_eq!(manifest["clips"][0]["source_file"], "src/60/60_01.bvh");
        // Same files, same split, into a second folder.
        let again = import_bvh_folders(&[src], &dir.path().join("corpus2"), &opts()).unwrap();
        assert_eq!(again.clips, report.clips);
    }

    #[test]
    fn the_fps_override_fixes_a_mislabelled_header() {
        let dir = tempfile::tempdir().unwrap();
        let src = dir.path().join("src");
        std::fs::create_dir_all(&src).unwrap();
        // Captured at 60 fps, labelled 120.
        std::fs::write(src.join("a.bvh"), bvh(1, 120, 120.0)).unwrap();
        let o = ImportOptions {
            fps_override: Some(60.0),
            ..opts()
        };
        let r = import_bvh_folders(&[src], &dir.path().join("c"), &o).unwrap();
        assert_eq!(
            (r.clips[0].header_fps.round(), r.clips[0].used_fps),
            (120.0, 60.0)
        );
        assert_eq!(r.clips[0].frames, 60);
    }

    #[test]
    fn bad_input_is_one_error_naming_the_file_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let src = dir.path().join("src");
        std::fs::create_dir_all(&src).unwrap();
        std::fs::write(src.join("good.bvh"), bvh(1, 60, 30.0)).unwrap();
        let out = dir.path().join("c");
        let fails = |name: &str, text: String, o: &ImportOptions, needle: &str| {
            let bad = src.join(name);
            std::fs::write(&bad, text).unwrap();
            let e = import_bvh_folders(std::slice::from_ref(&src), &out, o).unwrap_err();
            let msg = retarget::error::one_line(&e);
            assert!(msg.contains(needle), "{name}: {msg}");
            assert!(!out.exists(), "{name}: half-written output");
            let stray: Vec<_> = std::fs::read_dir(dir.path())
                .unwrap()
                .filter_map(|e| e.ok())
                .filter(|e| {
                    e.file_name()
                        .to_string_lossy()
                        .starts_with(".mathdance-import")
                })
                .collect();
            assert!(stray.is_empty(), "{name}: temporary folder left behind");
            std::fs::remove_file(&bad).unwrap();
        };
        // No joint the importer knows.
        let unknown = bvh(2, 60, 30.0)
            .replace("pelvis", "thing0")
            .replace("left_", "gauche_")
            .replace("right_", "droite_")
            .replace("spine", "dos")
            .replace("neck", "cou")
            .replace("head", "tete");
        fails("unknown.bvh", unknown, &opts(), "unknown.bvh");
        // One frame.
        fails("short.bvh", bvh(3, 1, 30.0), &opts(), "short.bvh");
        // An absurd frame rate in the header.
        let absurd = bvh(4, 60, 30.0).replace("Frame Time: 0.0333333", "Frame Time: 0.00001");
        fails("absurd.bvh", absurd, &opts(), "absurd.bvh");
        // Not BVH at all.
        fails(
            "garbage.bvh",
            "HIERARCHY\nnonsense".into(),
            &opts(),
            "garbage.bvh",
        );
        // An output that exists is never overwritten.
        std::fs::create_dir_all(&out).unwrap();
        let e = import_bvh_folders(std::slice::from_ref(&src), &out, &opts()).unwrap_err();
        assert!(e.to_string().contains("already exists"), "{e}");
    }
}
