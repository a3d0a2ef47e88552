//! `mathdance features`: the 30 fps music features of a file or a live input, as `.npy`.

use anyhow::Context;
use driver::audio::{AudioSource, CpalInput, FileSource, Playback, PlaybackClock};
use driver::clock::{Clock, SystemClock};
use music::features::{write_features_npy, write_sidecar_json, FeatureExtractor, FEATURE_DIM};
use std::path::PathBuf;
use std::sync::Arc;

/// Compute music features (T×35 f32 `.npy` + a JSON sidecar naming the columns).
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Audio file (WAV, MP3, OGG Vorbis, FLAC). Leave out and give --input-device to
    /// capture live instead.
    pub audio: Option<PathBuf>,
    /// Where to write the features (`.npy`); the sidecar goes next to it as `.json`.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Capture from this input device (id or name from `mathdance devices`, or
    /// "default") instead of reading a file.
    #[arg(long)]
    pub input_device: Option<String>,
    /// Seconds to capture from the input device.
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Deliver the file in real time, as a live input would (for rehearsals and timing).
    #[arg(long)]
    pub paced: bool,
    /// Also play the file on this output device ("default" for the default) and pace
    /// the features by its playhead, the show's master clock (implies --paced).
    #[arg(long)]
    pub play: Option<String>,
}

/// Runs the command.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut playback = None;
    if let (Some(path), Some(dev)) = (&args.audio, &args.play) {
        let audio = music::audio::decode_file(path)?;
        let name = (dev != "default").then_some(dev.as_str());
        playback = Some(Playback::start(&audio, name)?);
    }
    let mut source: Box<dyn AudioSource> = match (&args.audio, &args.input_device) {
        (Some(_), Some(_)) => {
            anyhow::bail!("give either an audio file or --input-device, not both")
        }
        (None, None) => anyhow::bail!("give an audio file, or --input-device to capture live"),
        (Some(path), None) if playback.is_some() => {
            let clock: PlaybackClock =
                playback.as_ref().map(Playback::clock).context("playback")?;
            let clock: Arc<dyn Clock> = Arc::new(clock);
            Box::new(FileSource::paced(path, 0.01, clock)?)
        }
        (Some(path), None) if args.paced => {
            Box::new(FileSource::paced(path, 0.01, Arc::new(SystemClock::new()))?)
        }
        (Some(path), None) => Box::new(FileSource::fast(path, 1.0)?),
        (None, Some(dev)) => {
            if !(args.duration.is_finite() && args.duration > 0.0) {
                anyhow::bail!("--duration must be a positive number of seconds");
            }
            let name = (dev != "default").then_some(dev.as_str());
            Box::new(CpalInput::open(name, 2.0)?)
        }
    };
    let max_samples = match args.input_device {
        Some(_) => (args.duration * f64::from(source.sample_rate())) as usize,
        None => usize::MAX,
    };
    tracing::info!(source = %source.describe(), "computing features");
    let mut ex = FeatureExtractor::new(source.sample_rate())?;
    let mut frames = Vec::new();
    let mut chunk = Vec::new();
    let mut total = 0usize;
    while total < max_samples {
        chunk.clear();
        let n = source.read(&mut chunk)?;
        if n == 0 {
            break;
        }
        let take = n.min(max_samples - total);
        total += take;
        ex.push_into(&chunk[..take], &mut frames)?;
    }
    ex.finish(&mut frames)?;
    // Let the tail of the clip be heard before closing the device.
    while let Some(p) = &playback {
        if p.finished() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    drop(playback);
    if source.overruns() > 0 {
        tracing::warn!(overruns = source.overruns(), "input samples were dropped");
    }
    let rows: Vec<[f32; FEATURE_DIM]> = frames.iter().map(|f| f.values).collect();
    write_features_npy(&args.output, &rows)?;
    let sidecar = args.output.with_extension("json");
    write_sidecar_json(&sidecar, rows.len(), &source.describe())
        .with_context(|| format!("writing {}", sidecar.display()))?;
    println!(
        "wrote {} frames ({:.2} s at 30 fps) to {} and {}",
        rows.len(),
        rows.len() as f64 / 30.0,
        args.output.display(),
        sidecar.display()
    );
    Ok(())
}
