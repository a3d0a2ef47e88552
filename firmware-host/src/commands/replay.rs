//! `mathdance replay [AUDIO]`: play a track and make the rig dance to it, in sync.
//!
//! The track is decoded, its features and beat grid computed; the dance is generated
//! on a worker thread ahead of the playhead (the model's streaming generator, fed the
//! whole track's features as fast as it can take them — replay knows the future), or
//! taken from `--motion`. Frames are retargeted, limited and sent to the output loop,
//! which runs on the playback clock (what the audience hears), or the system clock
//! (`--no-audio`, or no output device), or simulated time (`--fast`). Whatever ends the
//! show — the track's end, Ctrl-C, an error — the rig eases to rest and torque goes off.

use super::control_arg::{summary_json, ControlArgs, PageParts};
use super::model_arg::{
    end_reason, file_name, out_dir_or_new, parse_genre, physics_json, rig_or_default, show_result,
    simulated_bus, DanceArgs,
};
use anyhow::{bail, Context as _};
use driver::audio::Playback;
use driver::bus::{open_bus, BusSpec};
use driver::clock::{Clock, SimClock, SystemClock};
use driver::output::OutputConfig;
use driver::preview::{write_gif, PreviewInput, PREVIEW_STRIDE};
use driver::show::{self, clip_job, dance_job, MotionWorker, ShowParams};
use driver::status::StatusLine;
use model::track::Track;
use retarget::{FPS, FRAME_DIMS};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Play a track and make the rig dance to it, in sync with what is heard.
///
/// With no arguments it runs the embedded defaults: the bundled track (a 30 s Hip-hop
/// clip synthesised at run time by mathdance's own procedural music generator, seed 0 —
/// no audio file is needed), the embedded configs/rigs/humanoid20.toml, and the
/// in-process simulated bus. It writes telemetry.csv (the output loop's log: t_s, then
/// cmd:<servo> and pos:<servo> per servo), preview.gif, beats.json and summary.json
/// into a new folder out/replay-<UTC time>/ (or --out-dir) and prints its name.
///
/// Exit codes: 0 the track was danced to the end and the rig is at rest, torque off;
/// 1 an error before or while starting (bad audio, rig, bus spec, model; nothing
/// moved, or the rig was eased to rest); 2 bad command-line usage; 3 the show ended
/// early (a servo or bus fault, a generation failure) — the rig was eased to rest where
/// the bus allowed; 130 interrupted (Ctrl-C, SIGTERM): the rig eased to rest, torque off.
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Audio file (WAV, MP3, OGG Vorbis, FLAC). Default: the bundled track, synthesised
    /// at run time (procedural Hip-hop, seed 0, 30 s). Several files (with --ui): a set
    /// list; the show waits for the operator to choose one on the control page and
    /// start it.
    pub audio: Vec<PathBuf>,
    #[command(flatten)]
    pub dance: DanceArgs,
    /// Dance this motion instead of generating one: a motion file (.npy, .npz, .bvh,
    /// e.g. from `mathdance generate`), or `bundled` for the bundled track's own
    /// procedural reference choreography.
    #[arg(long)]
    pub motion: Option<String>,
    /// Play the model's motion as generated, without time-warping its accents onto the
    /// track's beats (see ARCHITECTURE.md, "Beat lock").
    #[arg(long)]
    pub no_beat_lock: bool,
    #[command(flatten)]
    pub accent: super::model_arg::AccentArgs,
    /// Play no sound; time comes from the system clock.
    #[arg(long)]
    pub no_audio: bool,
    /// Audio output device (id or name from `mathdance devices`; default output).
    #[arg(long)]
    pub device: Option<String>,
    /// Simulated time, as fast as the machine allows (only with --bus sim or physics; no
    /// sound).
    #[arg(long)]
    pub fast: bool,
    /// Play only the first S seconds of the track.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Output loop rate, Hz (1..=200).
    #[arg(long, default_value_t = 50.0)]
    pub rate: f64,
    /// Telemetry CSV (default: <out-dir>/telemetry.csv).
    #[arg(long, value_name = "FILE.csv")]
    pub log: Option<PathBuf>,
    /// Preview GIF (default: <out-dir>/preview.gif).
    #[arg(long, value_name = "FILE.gif")]
    pub preview: Option<PathBuf>,
    /// Do not balance a standing rig (self-collision stays on): for tests that show a
    /// dance falls without it.
    #[arg(long)]
    pub no_balance: bool,
    /// Do not read the rig's gyro: no ankle damping, the standing rig is balanced open
    /// loop (to compare, or for a rig built without the gyro board its file names).
    #[arg(long)]
    pub no_gyro: bool,
    /// Write no preview GIF.
    #[arg(long, conflicts_with = "preview")]
    pub no_preview: bool,
    /// Folder for the outputs (default: out/replay-<UTC time>/).
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    #[command(flatten)]
    pub control: ControlArgs,
}

/// Frames buffered before the rig starts (the generator's head start).
const PREFETCH_FRAMES: usize = 60;
/// Chunks the generator may run ahead of the feeder (8-frame chunks: ≈ 34 s).
const AHEAD_CHUNKS: usize = 128;
/// With a control surface: a short head start, worker queue and output queue, so an
/// accent or energy change is danced ≈ 2 s later, not half a minute.
const CONTROLLED_PREFETCH_FRAMES: usize = 16;
const CONTROLLED_AHEAD_CHUNKS: usize = 2;
const CONTROLLED_QUEUE_FRAMES: usize = 30;

/// Runs `replay`. `verbose` > 0 hides the status line (tracing logs use the terminal).
pub fn run(args: Args, verbose: u8) -> anyhow::Result<()> {
    let t_start = Instant::now();
    // Everything that can be wrong with the input is checked before the bus is touched.
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: must be a positive number of seconds");
        }
    }
    let spec = BusSpec::parse(&args.dance.bus)?;
    if args.fast && !simulated_bus(&spec) {
        bail!("--fast (simulated time) only works with --bus sim or physics, not `{spec}`");
    }
    let mut rig = rig_or_default(args.dance.rig.as_deref())?;
    if args.no_gyro {
        rig.imu = None;
    }
    rig.check_retargetable()
        .with_context(|| format!("rig {} cannot be danced", rig.source.display()))?;
    let genre = args.dance.genre.as_deref().map(parse_genre).transpose()?;
    if args.audio.len() > 1 && args.control.ui.is_none() {
        bail!(
            "{} audio files given: choosing among them needs the control page (--ui), or give one",
            args.audio.len()
        );
    }
    for path in &args.audio {
        if !path.is_file() {
            bail!("{}: no such audio file", path.display());
        }
    }
    let names: Vec<String> = if args.audio.is_empty() {
        vec!["the bundled track".into()]
    } else {
        args.audio.iter().map(|p| file_name(p)).collect()
    };
    let cue = show_control::Cue::new(names);
    // The tempo is known once the chosen track is analysed.
    let tempo_bits = Arc::new(AtomicU64::new(f64::NAN.to_bits()));
    let info: show_control::web::InfoSource = {
        let tempo_bits = tempo_bits.clone();
        Arc::new(move || {
            let t = f64::from_bits(tempo_bits.load(Ordering::Relaxed));
            show_control::PipelineInfo {
                tempo_bpm: t.is_finite().then_some(t),
                confidence: None,
                activity: "dancing",
                balance_margin_m: None,
            }
        })
    };
    let stop = driver::signals::stop_flag()?;
    // The surfaces start before anything moves (an e-stop is heard from here on).
    let control = args.control.start(PageParts {
        rig: &rig,
        cue: cue.clone(),
        info,
    })?;
    control.handle.set_accent(args.accent.accent()?);
    if cue.waits() {
        eprintln!("waiting for the operator: choose a track and press Start on the control page");
        let h = control.handle.clone();
        let stop = stop.clone();
        cue.wait_start(&|| {
            stop.load(Ordering::Acquire) || h.estop_requested() || h.stop_requested()
        });
    }
    let track = match args.audio.get(cue.chosen()) {
        Some(path) => Track::load(path, args.duration)?,
        None => Track::bundled(args.duration)?,
    };
    tempo_bits.store(f64::from(track.tempo_bpm).to_bits(), Ordering::Relaxed);
    let controlled = args.control.any();
    let (job_name, worker) = motion_worker(&args, &track, genre, &control.handle)?;
    let out_dir = out_dir_or_new(args.out_dir.as_deref(), "replay")?;
    let log_path = args
        .log
        .clone()
        .unwrap_or_else(|| out_dir.join("telemetry.csv"));
    let preview_path = (!args.no_preview).then(|| {
        args.preview
            .clone()
            .unwrap_or_else(|| out_dir.join("preview.gif"))
    });
    let mut worker = worker;
    let prefetch = if controlled {
        CONTROLLED_PREFETCH_FRAMES
    } else {
        PREFETCH_FRAMES
    };
    worker
        .prefetch(prefetch, Duration::from_secs(300))
        .map_err(|e| anyhow::anyhow!("{job_name}: {e}"))?;

    // Clocks: simulated for --fast; otherwise the sim servos run on wall time and the
    // show follows the playback clock when there is sound.
    let sim_clock = args.fast.then(SimClock::new);
    let bus_clock: Arc<dyn Clock> = match &sim_clock {
        Some(c) => Arc::new(c.clone()),
        None => Arc::new(SystemClock::new()),
    };
    let bus =
        open_bus(&spec, &rig, bus_clock.clone()).with_context(|| format!("opening {spec}"))?;
    let mut playback = None;
    let clock: Arc<dyn Clock> = if args.fast {
        bus_clock
    } else if args.no_audio {
        Arc::new(SystemClock::new())
    } else {
        match Playback::start(&track.audio, args.device.as_deref()) {
            Ok(p) => {
                let c = Arc::new(p.clock());
                playback = Some(p);
                c
            }
            Err(e) => {
                tracing::warn!("no audio output ({e}); dancing silently on the system clock");
                Arc::new(SystemClock::new())
            }
        }
    };
    let defaults = OutputConfig::default();
    let output = OutputConfig {
        rate_hz: args.rate,
        stop_flag: Some(stop),
        control: Some(control.handle.clone()),
        view: control.view.clone(),
        queue_frames: if controlled {
            CONTROLLED_QUEUE_FRAMES
        } else {
            defaults.queue_frames
        },
        log_path: Some(log_path.clone()),
        ..defaults
    };
    let status = StatusLine::new(
        track.duration_s(),
        track.tempo_bpm,
        track.beats_s.clone(),
        verbose > 0,
    );
    let show_started_after = t_start.elapsed();
    let outcome = show::run(
        ShowParams {
            rig: rig.clone(),
            bus,
            clock,
            output,
            worker,
            keep_every: if preview_path.is_some() {
                PREVIEW_STRIDE
            } else {
                0
            },
            beats_s: track.beats_s.clone(),
            balance: !args.no_balance,
        },
        &mut |p| status.update(p),
    )
    .context("the show could not start")?;
    status.finish();
    let handle = control.handle.clone();
    let surface_counts = control.finish();
    drop(playback);
    eprint!("{}", outcome.report);

    // Outputs, whatever the ending (they help to see what happened).
    let beats_path = out_dir.join("beats.json");
    std::fs::write(&beats_path, track.beats_json().to_string())
        .with_context(|| format!("{}: cannot write", beats_path.display()))?;
    let mut written = vec![file_name(&log_path), file_name(&beats_path)];
    if let Some(path) = &preview_path {
        let input = PreviewInput {
            motion: &outcome.kept.motion,
            stride: PREVIEW_STRIDE,
            rig: Some((&rig, &outcome.kept.angles)),
            beats_s: &track.beats_s,
        };
        if outcome.kept.motion.len() >= FRAME_DIMS {
            let n = write_gif(path, &input)?;
            tracing::info!(frames = n, path = %path.display(), "preview written");
            written.push(file_name(path));
        }
    }
    let summary_path = out_dir.join("summary.json");
    let r = &outcome.report;
    let summary = serde_json::json!({
        "track": track.name,
        "duration_s": track.duration_s(),
        "tempo_bpm": track.tempo_bpm,
        "rig": rig.source.display().to_string(),
        "bus": spec.to_string(),
        "motion": job_name,
        "fast": args.fast,
        "end": format!("{:?}", outcome.end),
        "end_reason": end_reason(&outcome),
        "estop_latency_ms": r.estop_latency_s.map(|s| s * 1e3),
        "control": summary_json(&handle, surface_counts),
        "loop_end": r.end.to_string(),
        "frames_sent": outcome.frames_sent,
        "first_target_ms": outcome.first_target_after.map(|d| d.as_secs_f64() * 1e3),
        "start_to_first_target_ms": outcome
            .first_target_after
            .map(|d| (show_started_after + d).as_secs_f64() * 1e3),
        "ticks": r.ticks,
        "frames_late": r.frames_late,
        "frames_rejected": r.frames_rejected,
        "watchdog_trips": r.watchdog_trips,
        "bus_errors": r.bus_errors,
        "gyro_reads": r.gyro_reads,
        "gyro_errors": r.gyro_errors,
        "faults": r.faults.len(),
        "torque_off": r.torque_off,
        "held_standing": r.held_standing,
        "period_error_p99_ms": r.timing.period_error.quantile(0.99).map(|s| s * 1e3),
        "physics": physics_json(r),
        "safety": super::safety_report::summary_json(&outcome.safety, !args.no_balance),
    });
    let safety_path = out_dir.join("safety.csv");
    super::safety_report::write_csv(&safety_path, &outcome.safety_frames)?;
    written.push(file_name(&safety_path));
    eprintln!("{}", super::safety_report::one_line(&outcome.safety));
    std::fs::write(&summary_path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("{}: cannot write", summary_path.display()))?;
    written.push(file_name(&summary_path));
    println!(
        "replay: wrote {} in {}",
        written.join(", "),
        out_dir.display()
    );

    show_result(&outcome, &format!("{job_name} failed"))
}

/// The motion for the show, on its worker thread, and what it is called.
fn motion_worker(
    args: &Args,
    track: &Track,
    genre: Option<u8>,
    control: &driver::output::ShowControl,
) -> anyhow::Result<(String, MotionWorker)> {
    let frames = track.frames();
    let ahead = if args.control.any() {
        CONTROLLED_AHEAD_CHUNKS
    } else {
        AHEAD_CHUNKS
    };
    let warp = args.accent.warp_config()?;
    match args.motion.as_deref() {
        Some("bundled") => {
            let Some(m) = &track.reference_motion else {
                bail!("--motion bundled: only the bundled track has a reference dance (give no AUDIO)");
            };
            let data = m.data()[..m.num_frames().min(frames) * FRAME_DIMS].to_vec();
            let w = MotionWorker::spawn("mathdance-motion", ahead, clip_job(data, 8))?;
            Ok(("the bundled reference dance".into(), w))
        }
        Some(path) => {
            let path = Path::new(path);
            let mut m = retarget::load_motion(path).context("--motion")?;
            if (m.fps() - FPS).abs() > 1e-3 {
                m = m.resample(FPS);
            }
            if m.num_frames() == 0 {
                bail!("{}: the motion has no frames", path.display());
            }
            let data = m.data()[..m.num_frames().min(frames) * FRAME_DIMS].to_vec();
            let w = MotionWorker::spawn("mathdance-motion", ahead, clip_job(data, 8))?;
            Ok((path.display().to_string(), w))
        }
        None => {
            let name = match &args.dance.model {
                Some(d) => format!("model {}", d.display()),
                None => "the default model".to_string(),
            };
            let job = dance_job(
                args.dance.model.clone(),
                track.features_flat(),
                track.frames(),
                args.dance.sampling.options(genre)?,
                (!args.no_beat_lock).then(|| (warp, track.danced_beats(&warp))),
                Some(control.clone()),
            );
            let w = MotionWorker::spawn("mathdance-generator", ahead, job)?;
            Ok((name, w))
        }
    }
}
