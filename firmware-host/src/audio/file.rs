//! Audio files as sources: paced in real time or read as fast as possible.

use super::{AudioSource, AudioSourceError};
use crate::clock::Clock;
use model::audio::{decode_file, Audio};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A decoded file served in chunks, either as fast as it is read or paced by a clock
/// so that chunk `k` (covering `[k·c, (k+1)·c)` seconds) is released at clock time
/// `start + (k+1)·c` — exactly when a live input would have delivered it.
pub struct FileSource {
    path: PathBuf,
    audio: Audio,
    pos: usize,
    chunk: usize,
    pacing: Option<(Arc<dyn Clock>, f64)>,
}

impl FileSource {
    /// Decodes `path` and serves it as fast as possible, `chunk_s` seconds per read.
    pub fn fast(path: &Path, chunk_s: f64) -> Result<Self, AudioSourceError> {
        Ok(Self::from_audio(path, decode_file(path)?, chunk_s, None))
    }

    /// Decodes `path` and serves it in real time against `clock`, starting now.
    pub fn paced(
        path: &Path,
        chunk_s: f64,
        clock: Arc<dyn Clock>,
    ) -> Result<Self, AudioSourceError> {
        let start = clock.now_s();
        Ok(Self::from_audio(
            path,
            decode_file(path)?,
            chunk_s,
            Some((clock, start)),
        ))
    }

    /// Serves already-decoded audio (`path` only names it in logs).
    pub fn from_audio(
        path: &Path,
        audio: Audio,
        chunk_s: f64,
        pacing: Option<(Arc<dyn Clock>, f64)>,
    ) -> Self {
        let chunk = ((chunk_s.max(1e-4) * f64::from(audio.sample_rate)).round() as usize).max(1);
        Self {
            path: path.to_path_buf(),
            audio,
            pos: 0,
            chunk,
            pacing,
        }
    }

    /// Duration of the whole file in seconds.
    pub fn duration_s(&self) -> f64 {
        self.audio.duration_s()
    }
}

impl AudioSource for FileSource {
    fn sample_rate(&self) -> u32 {
        self.audio.sample_rate
    }

    fn read(&mut self, out: &mut Vec<f32>) -> Result<usize, AudioSourceError> {
        let end = (self.pos + self.chunk).min(self.audio.samples.len());
        if end == self.pos {
            return Ok(0);
        }
        if let Some((clock, start)) = &self.pacing {
            clock.sleep_until(start + end as f64 / f64::from(self.audio.sample_rate));
        }
        out.extend_from_slice(&self.audio.samples[self.pos..end]);
        let n = end - self.pos;
        self.pos = end;
        Ok(n)
    }

    fn captured_s(&self) -> Option<f64> {
        let rate = f64::from(self.audio.sample_rate);
        Some(match &self.pacing {
            // Paced: what a microphone would have delivered by now.
            Some((clock, start)) => {
                (clock.now_s() - start).clamp(0.0, self.audio.samples.len() as f64 / rate)
            }
            None => self.pos as f64 / rate,
        })
    }

    fn describe(&self) -> String {
        let mode = if self.pacing.is_some() {
            "paced"
        } else {
            "fast"
        };
        format!("file {} ({mode})", self.path.display())
    }
}
