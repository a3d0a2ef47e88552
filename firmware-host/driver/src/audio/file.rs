//! Audio files as sources: paced in real time or read as fast as possible.

use super::{AudioSource, AudioSourceError};
use crate::clock::Clock;
use music::audio::StreamDecoder;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A file decoded as it is read and served in chunks, either as fast as it is read or
/// paced by a clock so that chunk `k` (covering `[k·c, (k+1)·c)` seconds) is released at
/// clock time `start + (k+1)·c` — exactly when a live input would have delivered it.
/// Memory stays bounded whatever the file's length: about two chunks are decoded ahead.
pub struct FileSource {
    path: PathBuf,
    decoder: StreamDecoder,
    rate: u32,
    /// Decoded samples not delivered yet (at least one chunk ahead while the file lasts,
    /// so the end is known before the clock reaches it).
    ahead: Vec<f32>,
    /// Samples delivered so far.
    delivered: usize,
    ended: bool,
    chunk: usize,
    pacing: Option<(Arc<dyn Clock>, f64)>,
}

impl std::fmt::Debug for FileSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FileSource")
            .field("path", &self.path)
            .field("delivered", &self.delivered)
            .field("paced", &self.pacing.is_some())
            .finish_non_exhaustive()
    }
}

impl FileSource {
    /// Opens `path` and serves it as fast as possible, `chunk_s` seconds per read.
    pub fn fast(path: &Path, chunk_s: f64) -> Result<Self, AudioSourceError> {
        Self::open(path, chunk_s, None)
    }

    /// Opens `path` and serves it in real time against `clock`, starting now.
    pub fn paced(
        path: &Path,
        chunk_s: f64,
        clock: Arc<dyn Clock>,
    ) -> Result<Self, AudioSourceError> {
        let start = clock.now_s();
        Self::open(path, chunk_s, Some((clock, start)))
    }

    fn open(
        path: &Path,
        chunk_s: f64,
        pacing: Option<(Arc<dyn Clock>, f64)>,
    ) -> Result<Self, AudioSourceError> {
        let decoder = StreamDecoder::open(path)?;
        let rate = decoder.sample_rate();
        let chunk = ((chunk_s.max(1e-4) * f64::from(rate)).round() as usize).max(1);
        Ok(Self {
            path: path.to_path_buf(),
            decoder,
            rate,
            ahead: Vec::new(),
            delivered: 0,
            ended: false,
            chunk,
            pacing,
        })
    }

    /// Seconds of audio delivered so far.
    pub fn delivered_s(&self) -> f64 {
        self.delivered as f64 / f64::from(self.rate)
    }

    /// Decodes until two chunks are ahead or the file ends.
    fn fill(&mut self) -> Result<(), AudioSourceError> {
        while !self.ended && self.ahead.len() < 2 * self.chunk {
            if self.decoder.decode_next(&mut self.ahead)? == 0 {
                self.ended = true;
            }
        }
        Ok(())
    }
}

impl AudioSource for FileSource {
    fn sample_rate(&self) -> u32 {
        self.rate
    }

    fn read(&mut self, out: &mut Vec<f32>) -> Result<usize, AudioSourceError> {
        self.fill()?;
        let n = self.chunk.min(self.ahead.len());
        if n == 0 {
            return Ok(0);
        }
        if let Some((clock, start)) = &self.pacing {
            clock.sleep_until(start + (self.delivered + n) as f64 / f64::from(self.rate));
        }
        out.extend(self.ahead.drain(..n));
        self.delivered += n;
        Ok(n)
    }

    fn captured_s(&self) -> Option<f64> {
        let rate = f64::from(self.rate);
        Some(match &self.pacing {
            // Paced: what a microphone would have delivered by now (the file's end, once
            // it is known, bounds it).
            Some((clock, start)) => {
                let end = if self.ended {
                    (self.delivered + self.ahead.len()) as f64 / rate
                } else {
                    f64::INFINITY
                };
                (clock.now_s() - start).clamp(0.0, end)
            }
            None => self.delivered as f64 / rate,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::SimClock;

    fn wav(dir: &Path, seconds: f64, rate: u32) -> (PathBuf, Vec<f32>) {
        let n = (seconds * f64::from(rate)) as usize;
        let samples: Vec<f32> = (0..n).map(|i| ((i % 100) as f32 / 100.0) - 0.5).collect();
        let path = dir.join("t.wav");
        corpus::synth::music::wav::write_wav(&path, &samples, rate).unwrap();
        (path, samples)
    }

    #[test]
    fn a_file_streams_whole_in_chunks_with_bounded_lookahead() {
        let dir = tempfile::tempdir().unwrap();
        let (path, samples) = wav(dir.path(), 3.0, 16_000);
        let mut src = FileSource::fast(&path, 0.01).unwrap();
        assert_eq!(src.sample_rate(), 16_000);
        let mut got = Vec::new();
        let mut reads = 0;
        loop {
            let before = got.len();
            let n = src.read(&mut got).unwrap();
            assert_eq!(n, got.len() - before);
            if n == 0 {
                break;
            }
            assert!(n <= 160);
            // Decoded ahead: at most two chunks plus one packet.
            assert!(src.ahead.len() <= 2 * 160 + 16_000, "{}", src.ahead.len());
            reads += 1;
        }
        // 16-bit PCM: equal within its step.
        assert_eq!(got.len(), samples.len());
        assert!(got.iter().zip(&samples).all(|(a, b)| (a - b).abs() < 1e-4));
        assert_eq!(reads, 300);
        assert!((src.delivered_s() - 3.0).abs() < 1e-9);
        assert_eq!(src.read(&mut got).unwrap(), 0);
    }

    #[test]
    fn paced_chunks_are_released_on_time_and_the_clock_stops_at_the_end() {
        let dir = tempfile::tempdir().unwrap();
        let (path, _) = wav(dir.path(), 1.0, 16_000);
        let clock = SimClock::new();
        let mut src = FileSource::paced(&path, 0.1, Arc::new(clock.clone())).unwrap();
        let mut buf = Vec::new();
        for k in 1..=10 {
            assert_eq!(src.read(&mut buf).unwrap(), 1600);
            assert!(
                (clock.now_s() - 0.1 * k as f64).abs() < 1e-9,
                "{}",
                clock.now_s()
            );
        }
        assert_eq!(src.read(&mut buf).unwrap(), 0);
        clock.advance(5.0);
        assert_eq!(src.captured_s(), Some(1.0));
    }

    #[test]
    fn a_missing_or_non_audio_file_fails_at_open_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("none.wav");
        let e = FileSource::fast(&missing, 0.01).unwrap_err().to_string();
        assert!(e.contains("none.wav"), "{e}");
        let junk = dir.path().join("junk.wav");
        std::fs::write(&junk, b"not audio at all").unwrap();
        let e = FileSource::fast(&junk, 0.01).unwrap_err().to_string();
        assert!(e.contains("junk.wav"), "{e}");
    }
}
