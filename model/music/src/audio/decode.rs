//! Decoding audio files with symphonia into one mono `f32` clip.

use super::{check_sample_rate, Audio, AudioError};
use std::path::{Path, PathBuf};
use symphonia::core::codecs::audio::{AudioDecoder, AudioDecoderOptions};
use symphonia::core::errors::Error as SymError;
use symphonia::core::formats::probe::Hint;
use symphonia::core::formats::{FormatOptions, FormatReader, TrackType};
use symphonia::core::io::{MediaSource, MediaSourceStream};
use symphonia::core::meta::MetadataOptions;

/// Longest file [`decode_file`] accepts, in seconds (three hours): a guard against
/// exhausting memory on a mislabelled or hostile file. A mono `f32` clip of this length
/// at 48 kHz is about 2 GB.
pub const MAX_DURATION_S: f64 = 3.0 * 3600.0;

/// Decodes an audio file (WAV, MP3, OGG Vorbis, FLAC, …) to mono by averaging channels.
///
/// A file whose last packet is cut short (a truncated download) yields the audio before
/// the cut, with a warning in the log; a file that decodes to nothing, is not audio, or
/// has an unsupported sample rate is an error naming the file.
pub fn decode_file(path: &Path) -> Result<Audio, AudioError> {
    decode_file_prefix(path, None)
}

/// Like [`decode_file`], but stops once `max_s` seconds are decoded (`None`: the whole
/// file), so a request for the first seconds of a long track reads only those.
pub fn decode_file_prefix(path: &Path, max_s: Option<f64>) -> Result<Audio, AudioError> {
    let file = std::fs::File::open(path).map_err(|source| AudioError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut hint = Hint::new();
    if let Some(ext) = path.extension().and_then(|e| e.to_str()) {
        hint.with_extension(ext);
    }
    decode_source(Box::new(file), hint, path, max_s)
}

/// Decodes audio from any symphonia media source (for example an in-memory
/// `std::io::Cursor<Vec<u8>>`); `origin` names it in errors.
pub fn decode_reader(source: Box<dyn MediaSource>, origin: &Path) -> Result<Audio, AudioError> {
    decode_source(source, Hint::new(), origin, None)
}

fn decode_source(
    source: Box<dyn MediaSource>,
    hint: Hint,
    path: &Path,
    max_s: Option<f64>,
) -> Result<Audio, AudioError> {
    let mut stream = StreamDecoder::from_source(source, hint, path)?;
    let rate = f64::from(stream.sample_rate());
    let mut mono: Vec<f32> = Vec::new();
    while stream.decode_next(&mut mono)? > 0 {
        let decoded_s = mono.len() as f64 / rate;
        if max_s.is_some_and(|m| decoded_s >= m) {
            break;
        }
        if decoded_s > MAX_DURATION_S {
            return Err(AudioError::TooLong {
                path: path.to_path_buf(),
                max_s: MAX_DURATION_S,
            });
        }
    }
    Ok(Audio {
        sample_rate: stream.sample_rate(),
        samples: mono,
    })
}

/// An audio file decoded packet by packet to mono `f32` (channels averaged), so a long
/// recording can be played through in bounded memory (live mode's file input). Opening
/// decodes up to the first samples, so a file that is not audio, holds none, or has an
/// unsupported sample rate fails at [`Self::open`], naming the file.
pub struct StreamDecoder {
    format: Box<dyn FormatReader>,
    decoder: Box<dyn AudioDecoder>,
    track_id: u32,
    rate: u32,
    path: PathBuf,
    interleaved: Vec<f32>,
    /// Samples decoded at open, not handed out yet.
    pending: Vec<f32>,
    /// Samples decoded so far (for error messages).
    decoded: usize,
    ended: bool,
}

impl std::fmt::Debug for StreamDecoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamDecoder")
            .field("path", &self.path)
            .field("rate", &self.rate)
            .field("decoded", &self.decoded)
            .field("ended", &self.ended)
            .finish_non_exhaustive()
    }
}

impl StreamDecoder {
    /// Opens an audio file (WAV, MP3, OGG Vorbis, FLAC, …) for decoding.
    pub fn open(path: &Path) -> Result<Self, AudioError> {
        let file = std::fs::File::open(path).map_err(|source| AudioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut hint = Hint::new();
        if let Some(ext) = path.extension().and_then(|e| e.to_str()) {
            hint.with_extension(ext);
        }
        Self::from_source(Box::new(file), hint, path)
    }

    /// Opens any symphonia media source; `origin` names it in errors.
    pub fn from_source(
        source: Box<dyn MediaSource>,
        hint: Hint,
        origin: &Path,
    ) -> Result<Self, AudioError> {
        let path = origin.to_path_buf();
        let mss = MediaSourceStream::new(source, Default::default());
        let format = symphonia::default::get_probe()
            .probe(
                &hint,
                mss,
                FormatOptions::default(),
                MetadataOptions::default(),
            )
            .map_err(|e| AudioError::NotAudio {
                path: path.clone(),
                message: e.to_string(),
            })?;
        let no_track = |message: &str| AudioError::NoAudioTrack {
            path: path.clone(),
            message: message.to_string(),
        };
        let track = format
            .default_track(TrackType::Audio)
            .or_else(|| format.first_track_known_codec(TrackType::Audio))
            .ok_or_else(|| no_track("no audio track"))?;
        let track_id = track.id;
        let params = track
            .codec_params
            .as_ref()
            .and_then(|p| p.audio())
            .ok_or_else(|| no_track("no audio codec parameters"))?;
        let declared = params.sample_rate;
        if let Some(r) = declared {
            check_sample_rate(r).map_err(|_| AudioError::SampleRate {
                path: Some(path.clone()),
                rate: r,
            })?;
        }
        let decoder = symphonia::default::get_codecs()
            .make_audio_decoder(params, &AudioDecoderOptions::default())
            .map_err(|e| no_track(&format!("unsupported codec: {e}")))?;
        let mut stream = Self {
            format,
            decoder,
            track_id,
            rate: declared.unwrap_or(0),
            path,
            interleaved: Vec::new(),
            pending: Vec::new(),
            decoded: 0,
            ended: false,
        };
        // Decode up to the first samples: the rate of a stream that does not declare one,
        // and an empty file reported now rather than as an early end.
        let mut first = Vec::new();
        while first.is_empty() && stream.decode_packet(&mut first)? {}
        if first.is_empty() {
            return Err(AudioError::Empty { path: stream.path });
        }
        stream.pending = first;
        Ok(stream)
    }

    /// Samples per second.
    pub fn sample_rate(&self) -> u32 {
        self.rate
    }

    /// Appends the next decoded samples (a packet's worth) to `out` and returns how many;
    /// `Ok(0)` at the end of the stream. A stream cut short or broken after some audio
    /// ends there (with a warning in the log), as players do.
    pub fn decode_next(&mut self, out: &mut Vec<f32>) -> Result<usize, AudioError> {
        if !self.pending.is_empty() {
            let n = self.pending.len();
            out.append(&mut self.pending);
            return Ok(n);
        }
        let before = out.len();
        while out.len() == before && self.decode_packet(out)? {}
        Ok(out.len() - before)
    }

    fn decoded_s(&self) -> f64 {
        if self.rate == 0 {
            0.0
        } else {
            self.decoded as f64 / f64::from(self.rate)
        }
    }

    fn decode_error(&self, message: String) -> AudioError {
        AudioError::Decode {
            path: self.path.clone(),
            decoded_s: self.decoded_s(),
            message,
        }
    }

    /// Decodes one packet of the track into `out`; `Ok(false)` once the stream has ended.
    fn decode_packet(&mut self, out: &mut Vec<f32>) -> Result<bool, AudioError> {
        if self.ended {
            return Ok(false);
        }
        let packet = match self.format.next_packet() {
            Ok(Some(p)) => p,
            Ok(None) | Err(SymError::ResetRequired) => {
                self.ended = true;
                return Ok(false);
            }
            Err(SymError::IoError(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                tracing::warn!(file = %self.path.display(), "audio stream ends early (truncated file?)");
                self.ended = true;
                return Ok(false);
            }
            Err(e) => {
                if self.decoded == 0 {
                    return Err(self.decode_error(e.to_string()));
                }
                tracing::warn!(file = %self.path.display(), error = %e, "audio stream broken; keeping what decoded");
                self.ended = true;
                return Ok(false);
            }
        };
        if packet.track_id != self.track_id {
            return Ok(true);
        }
        let buf = match self.decoder.decode(&packet) {
            Ok(buf) => buf,
            // A corrupt packet: skip it, as players do.
            Err(SymError::DecodeError(msg)) => {
                tracing::warn!(file = %self.path.display(), msg, "skipping a corrupt audio packet");
                return Ok(true);
            }
            Err(SymError::IoError(_)) => {
                self.ended = true;
                return Ok(false);
            }
            Err(e) => return Err(self.decode_error(e.to_string())),
        };
        let spec_rate = buf.spec().rate();
        if self.rate == 0 {
            check_sample_rate(spec_rate).map_err(|_| AudioError::SampleRate {
                path: Some(self.path.clone()),
                rate: spec_rate,
            })?;
            self.rate = spec_rate;
        } else if self.rate != spec_rate {
            let r = self.rate;
            return Err(self.decode_error(format!(
                "sample rate changes mid-stream ({r} → {spec_rate} Hz)"
            )));
        }
        let channels = buf.spec().channels().count().max(1);
        self.interleaved.resize(buf.samples_interleaved(), 0.0);
        buf.copy_to_slice_interleaved(&mut self.interleaved);
        let scale = 1.0 / channels as f32;
        let start = out.len();
        out.extend(
            self.interleaved
                .chunks_exact(channels)
                .map(|frame| frame.iter().sum::<f32>() * scale),
        );
        if out[start..].iter().any(|s| !s.is_finite()) {
            out.truncate(start);
            return Err(self.decode_error("non-finite sample values".into()));
        }
        self.decoded += out.len() - start;
        Ok(true)
    }
}
