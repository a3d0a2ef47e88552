//! `mathdance beats`: tempo and beat times of an audio file, as JSON on stdout.

use music::annotated::online_track;
use music::audio::decode_file;
use music::features::{beat_track_frames, extract_frames};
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
    let audio = decode_file(&args.audio)?;
    let track = if args.online {
        online_track(&audio)?
    } else {
        beat_track_frames(&extract_frames(&audio)?)
    };
    let (tempo_bpm, beats, duration_s) = (track.tempo_bpm, track.beats_s, audio.duration_s());
    let round = |x: f64| (x * 1000.0).round() / 1000.0;
    let doc = serde_json::json!({
        "tempo_bpm": (f64::from(tempo_bpm) * 100.0).round() / 100.0,
        "beats": beats.iter().map(|&b| round(b)).collect::<Vec<_>>(),
        "duration_s": round(duration_s),
    });
    println!("{doc}");
    Ok(())
}
