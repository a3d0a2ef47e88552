//! Decoding audio files with symphonia into one mono `f32` clip.

use super::{check_sample_rate, Audio, AudioError};
use std::path::Path;
use symphonia::core::codecs::audio::AudioDecoderOptions;
use symphonia::core::errors::Error as SymError;
use symphonia::core::formats::probe::Hint;
use symphonia::core::formats::{FormatOptions, TrackType};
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
    let mss = MediaSourceStream::new(source, Default::default());
    let mut format = symphonia::default::get_probe()
        .probe(
            &hint,
            mss,
            FormatOptions::default(),
            MetadataOptions::default(),
        )
        .map_err(|e| AudioError::NotAudio {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    let no_track = |message: &str| AudioError::NoAudioTrack {
        path: path.to_path_buf(),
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
    let mut rate = params.sample_rate;
    if let Some(r) = rate {
        check_sample_rate(r).map_err(|_| AudioError::SampleRate {
            path: Some(path.to_path_buf()),
            rate: r,
        })?;
    }
    let mut decoder = symphonia::default::get_codecs()
        .make_audio_decoder(params, &AudioDecoderOptions::default())
        .map_err(|e| no_track(&format!("unsupported codec: {e}")))?;

    let mut mono: Vec<f32> = Vec::new();
    let mut interleaved: Vec<f32> = Vec::new();
    let decoded_s =
        |mono: &Vec<f32>, rate: Option<u32>| rate.map_or(0.0, |r| mono.len() as f64 / f64::from(r));
    loop {
        let packet = match format.next_packet() {
            Ok(Some(p)) => p,
            Ok(None) => break,
            Err(SymError::IoError(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                tracing::warn!(file = %path.display(), "audio stream ends early (truncated file?)");
                break;
            }
            Err(SymError::ResetRequired) => break,
            Err(e) => {
                if mono.is_empty() {
                    return Err(AudioError::Decode {
                        path: path.to_path_buf(),
                        decoded_s: 0.0,
                        message: e.to_string(),
                    });
                }
                tracing::warn!(file = %path.display(), error = %e, "audio stream broken; keeping what decoded");
                break;
            }
        };
        if packet.track_id != track_id {
            continue;
        }
        let buf = match decoder.decode(&packet) {
            Ok(buf) => buf,
            // A corrupt packet: skip it, as players do.
            Err(SymError::DecodeError(msg)) => {
                tracing::warn!(file = %path.display(), msg, "skipping a corrupt audio packet");
                continue;
            }
            Err(SymError::IoError(_)) => break,
            Err(e) => {
                return Err(AudioError::Decode {
                    path: path.to_path_buf(),
                    decoded_s: decoded_s(&mono, rate),
                    message: e.to_string(),
                })
            }
        };
        let spec_rate = buf.spec().rate();
        match rate {
            None => {
                check_sample_rate(spec_rate).map_err(|_| AudioError::SampleRate {
                    path: Some(path.to_path_buf()),
                    rate: spec_rate,
                })?;
                rate = Some(spec_rate);
            }
            Some(r) if r != spec_rate => {
                return Err(AudioError::Decode {
                    path: path.to_path_buf(),
                    decoded_s: decoded_s(&mono, rate),
                    message: format!("sample rate changes mid-stream ({r} → {spec_rate} Hz)"),
                })
            }
            Some(_) => {}
        }
        let channels = buf.spec().channels().count().max(1);
        interleaved.resize(buf.samples_interleaved(), 0.0);
        buf.copy_to_slice_interleaved(&mut interleaved);
        let scale = 1.0 / channels as f32;
        mono.extend(
            interleaved
                .chunks_exact(channels)
                .map(|frame| frame.iter().sum::<f32>() * scale),
        );
        if max_s.is_some_and(|m| decoded_s(&mono, rate) >= m) {
            break;
        }
        if let Some(r) = rate {
            if mono.len() as f64 > MAX_DURATION_S * f64::from(r) {
                return Err(AudioError::TooLong {
                    path: path.to_path_buf(),
                    max_s: MAX_DURATION_S,
                });
            }
        }
    }
    let sample_rate = match rate {
        Some(r) if !mono.is_empty() => r,
        _ => {
            return Err(AudioError::Empty {
                path: path.to_path_buf(),
            })
        }
    };
    if mono.iter().any(|s| !s.is_finite()) {
        return Err(AudioError::Decode {
            path: path.to_path_buf(),
            decoded_s: decoded_s(&mono, rate),
            message: "non-finite sample values".into(),
        });
    }
    Ok(Audio {
        sample_rate,
        samples: mono,
    })
}
