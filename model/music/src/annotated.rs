//! Beat tracking measured on annotated recordings: a folder of audio files and a folder of
//! beat annotations with the same stems (`song.wav` ↔ `song.beats`), tracked offline or
//! with the causal online tracker, scored with [`crate::beats::scores`].
//!
//! Annotation files hold one beat a line, its time in seconds first (further columns,
//! such as a bar position, are ignored); `#` starts a comment. This reads the `.beats`
//! files of the common beat-tracking datasets and mirdata's beat files alike.

use crate::audio::{decode_file, Audio, AudioError};
use crate::beats::scores::{score, BeatScores};
use crate::beats::BeatTrack;
use crate::features::{
    beat_track_frames, extract_frames, FeatureError, FeatureExtractor, FeatureFrame,
};
use std::path::{Path, PathBuf};

/// Extensions of the audio files looked for.
pub const AUDIO_EXTENSIONS: [&str; 5] = ["wav", "flac", "mp3", "ogg", "oga"];
/// Extensions tried for a file's annotation, in order.
pub const ANNOTATION_EXTENSIONS: [&str; 3] = ["beats", "txt", "csv"];

/// Why annotated recordings could not be scored.
#[derive(Debug, thiserror::Error)]
pub enum AnnotatedError {
    /// A folder could not be listed.
    #[error("{}: cannot list the folder", path.display())]
    Folder {
        /// The folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// An annotation file could not be read.
    #[error("{}: cannot read", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// An annotation line is not a time.
    #[error("{}:{line}: `{text}` is not a beat time in seconds", path.display())]
    Annotation {
        /// The file.
        path: PathBuf,
        /// The line (1-based).
        line: usize,
        /// What it holds.
        text: String,
    },
    /// No audio file had an annotation.
    #[error("{}: no audio file ({}) has an annotation in {}", audio.display(), AUDIO_EXTENSIONS.join(", "), annotations.display())]
    NothingToScore {
        /// The audio folder.
        audio: PathBuf,
        /// The annotation folder.
        annotations: PathBuf,
    },
    /// An audio file could not be decoded.
    #[error(transparent)]
    Audio(#[from] AudioError),
    /// Its features could not be computed.
    #[error(transparent)]
    Features(#[from] FeatureError),
}

/// Which tracker to score.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tracker {
    /// The offline tracker (whole track known), as `replay` and `generate` use it.
    Offline,
    /// The causal online tracker, as `live` hears the music.
    Online,
}

/// One scored recording.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ScoredFile {
    /// The file's stem.
    pub name: String,
    /// The scores.
    #[serde(flatten)]
    pub scores: BeatScores,
    /// The tracked beats, seconds.
    #[serde(skip)]
    pub beats_s: Vec<f64>,
}

/// The beat times of an annotation file (first column of each line).
pub fn read_annotation(path: &Path) -> Result<Vec<f64>, AnnotatedError> {
    let text = std::fs::read_to_string(path).map_err(|source| AnnotatedError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut beats = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        let Some(first) = line.split([' ', '\t', ',']).find(|s| !s.is_empty()) else {
            continue;
        };
        match first.parse::<f64>() {
            Ok(t) if t.is_finite() && t >= 0.0 => beats.push(t),
            _ => {
                return Err(AnnotatedError::Annotation {
                    path: path.to_path_buf(),
                    line: i + 1,
                    text: first.to_string(),
                })
            }
        }
    }
    beats.sort_by(f64::total_cmp);
    Ok(beats)
}

/// The feature frames (with the online tracker's state in each) of `audio` fed in 10 ms
/// chunks, as a live input would be (the features, and so the beats, do not depend on
/// the chunking).
pub fn online_frames(audio: &Audio) -> Result<Vec<FeatureFrame>, FeatureError> {
    let mut ex = FeatureExtractor::new(audio.sample_rate)?;
    let mut frames = Vec::new();
    let chunk = (audio.sample_rate as usize / 100).max(1);
    for c in audio.samples.chunks(chunk) {
        ex.push_into(c, &mut frames)?;
    }
    ex.finish(&mut frames)?;
    Ok(frames)
}

/// The online tracker over `audio` ([`online_frames`]): the beats it flags and the tempo
/// it ends on.
pub fn online_track(audio: &Audio) -> Result<BeatTrack, FeatureError> {
    let frames = online_frames(audio)?;
    Ok(BeatTrack {
        tempo_bpm: frames.last().map_or(0.0, |f| f.beat.tempo_bpm),
        beats_s: frames
            .iter()
            .filter(|f| f.beat.is_beat)
            .map(|f| f.beat.last_beat_s)
            .collect(),
    })
}

/// Beats of `audio` by `tracker`.
pub fn track(audio: &Audio, tracker: Tracker) -> Result<Vec<f64>, AnnotatedError> {
    Ok(match tracker {
        Tracker::Offline => beat_track_frames(&extract_frames(audio)?).beats_s,
        Tracker::Online => online_track(audio)?.beats_s,
    })
}

/// The audio files of `audio_dir` that have an annotation in `annotation_dir`, paired,
/// sorted by name.
pub fn pairs(
    audio_dir: &Path,
    annotation_dir: &Path,
) -> Result<Vec<(PathBuf, PathBuf)>, AnnotatedError> {
    let list = |dir: &Path| -> Result<Vec<PathBuf>, AnnotatedError> {
        let rd = std::fs::read_dir(dir).map_err(|source| AnnotatedError::Folder {
            path: dir.to_path_buf(),
            source,
        })?;
        let mut v: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        v.sort();
        Ok(v)
    };
    list(annotation_dir)?; // a missing annotation folder is reported as such
    let mut out = Vec::new();
    for audio in list(audio_dir)? {
        let ext = audio
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !ext.is_some_and(|e| AUDIO_EXTENSIONS.contains(&e.as_str())) {
            continue;
        }
        let Some(stem) = audio.file_stem() else {
            continue;
        };
        let found = ANNOTATION_EXTENSIONS
            .iter()
            .map(|e| {
                let mut name = stem.to_os_string();
                name.push(format!(".{e}"));
                annotation_dir.join(name)
            })
            .find(|p| p.is_file());
        if let Some(ann) = found {
            out.push((audio, ann));
        }
    }
    if out.is_empty() {
        return Err(AnnotatedError::NothingToScore {
            audio: audio_dir.to_path_buf(),
            annotations: annotation_dir.to_path_buf(),
        });
    }
    Ok(out)
}

/// Tracks and scores one annotated recording.
pub fn score_file(
    audio: &Path,
    annotation: &Path,
    tracker: Tracker,
) -> Result<ScoredFile, AnnotatedError> {
    let reference = read_annotation(annotation)?;
    let beats = track(&decode_file(audio)?, tracker)?;
    let name = audio
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(ScoredFile {
        name,
        scores: score(&reference, &beats),
        beats_s: beats,
    })
}

/// The mean of each score over `files` (Acc1 and Acc2 as fractions of files).
pub fn mean(files: &[ScoredFile]) -> Option<Means> {
    if files.is_empty() {
        return None;
    }
    let n = files.len() as f64;
    let sum = |f: &dyn Fn(&BeatScores) -> f64| files.iter().map(|x| f(&x.scores)).sum::<f64>() / n;
    Some(Means {
        files: files.len(),
        f_measure: sum(&|s| s.f_measure),
        cmlt: sum(&|s| s.cmlt),
        amlt: sum(&|s| s.amlt),
        acc1: sum(&|s| f64::from(u8::from(s.acc1))),
        acc2: sum(&|s| f64::from(u8::from(s.acc2))),
        settle_beats_median: median(files.iter().filter_map(|f| f.scores.settle_beats)),
        settled_files: files
            .iter()
            .filter(|f| f.scores.settle_beats.is_some())
            .count(),
    })
}

/// The median of `values` (`None` when there are none).
fn median(values: impl Iterator<Item = f64>) -> Option<f64> {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Scores averaged over files.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Means {
    /// Files scored.
    pub files: usize,
    /// Mean F-measure.
    pub f_measure: f64,
    /// Mean CMLt.
    pub cmlt: f64,
    /// Mean AMLt.
    pub amlt: f64,
    /// Fraction of files with the tempo right (Acc1).
    pub acc1: f64,
    /// Fraction of files with the tempo right up to 2×, 3×, ½×, ⅓× (Acc2).
    pub acc2: f64,
    /// Median of the files' settle times, in annotated beats, over the files that settle.
    pub settle_beats_median: Option<f64>,
    /// Files whose tempo settled at all.
    pub settled_files: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::audio::synth::click_track;

    #[test]
    fn annotations_read_the_first_column_and_reject_garbage() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.beats");
        std::fs::write(&p, "# beats\n0.5\t1\n1.0 2\n\n1.5,3\n").unwrap();
        assert_eq!(read_annotation(&p).unwrap(), vec![0.5, 1.0, 1.5]);
        std::fs::write(&p, "0.5\nbeat\n").unwrap();
        let e = read_annotation(&p).unwrap_err().to_string();
        assert!(e.contains("a.beats:2") && e.contains("`beat`"), "{e}");
    }

    #[test]
    fn a_click_track_scores_near_perfect_offline() {
        let dir = tempfile::tempdir().unwrap();
        let (audio_dir, ann_dir) = (dir.path().join("audio"), dir.path().join("ann"));
        std::fs::create_dir_all(&audio_dir).unwrap();
        std::fs::create_dir_all(&ann_dir).unwrap();
        let (audio, truth) = click_track(120.0, 20.0, 22_050, 0.25);
        let wav = audio_dir.join("clicks.00001.wav");
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: audio.sample_rate,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut w = hound::WavWriter::create(&wav, spec).unwrap();
        for s in &audio.samples {
            w.write_sample((s.clamp(-1.0, 1.0) * 32767.0) as i16)
                .unwrap();
        }
        w.finalize().unwrap();
        let text: String = truth.iter().map(|t| format!("{t}\n")).collect();
        // A stem with a dot in it (GTZAN's `blues.00001`) keeps it.
        std::fs::write(ann_dir.join("clicks.00001.beats"), text).unwrap();
        let pairs = pairs(&audio_dir, &ann_dir).unwrap();
        assert_eq!(pairs.len(), 1);
        let s = score_file(&pairs[0].0, &pairs[0].1, Tracker::Offline).unwrap();
        assert!(s.scores.f_measure > 0.95, "{:?}", s.scores);
        assert!(s.scores.acc1, "{:?}", s.scores);
        // Nothing annotated: one error naming both folders.
        let e = super::pairs(&ann_dir, &ann_dir).unwrap_err().to_string();
        assert!(e.contains("no audio file"), "{e}");
    }
}
