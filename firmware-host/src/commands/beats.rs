//! `mathdance beats`: tempo and beat times of an audio file, as JSON on stdout.

use driver::audio::{AudioSource, FileSource};
use music::audio::decode_file;
use music::features::{beat_track_frames, extract_frames, FeatureExtractor};
use std::path::PathBuf;

/// Print `{"tempo_bpm": f, "beats": [s…], "duration_s": f}` for an audio file.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Audio file (WAV, MP3, OGG Vorbis, FLAC).
    pub audio: PathBuf,
    /// Use the causal online tracker (what live mode sees) instead of the offline one.
    #[arg(long)]
    pub online: bool,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (tempo_bpm, beats, duration_s) = if args.online {
        let mut source = FileSource::fast(&args.audio, 0.01)?;
        let mut ex = FeatureExtractor::new(source.sample_rate())?;
        let mut frames = Vec::new();
        let mut chunk = Vec::new();
        loop {
            chunk.clear();
            if source.read(&mut chunk)? == 0 {
                break;
            }
            ex.push_into(&chunk, &mut frames)?;
        }
        ex.finish(&mut frames)?;
        let beats: Vec<f64> = frames
            .iter()
            .filter(|f| f.beat.is_beat)
            .map(|f| f.beat.last_beat_s)
            .collect();
        let tempo = frames.last().map_or(0.0, |f| f.beat.tempo_bpm);
        (tempo, beats, source.delivered_s())
    } else {
        let audio = decode_file(&args.audio)?;
        let track = beat_track_frames(&extract_frames(&audio)?);
        (track.tempo_bpm, track.beats_s, audio.duration_s())
    };
    let round = |x: f64| (x * 1000.0).round() / 1000.0;
    let doc = serde_json::json!({
        "tempo_bpm": (f64::from(tempo_bpm) * 100.0).round() / 100.0,
        "beats": beats.iter().map(|&b| round(b)).collect::<Vec<_>>(),
        "duration_s": round(duration_s),
    });
    println!("{doc}");
    Ok(())
}
