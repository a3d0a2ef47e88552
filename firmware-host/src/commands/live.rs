//! `mathdance live`: dance to music heard now, from a microphone or a file paced in real
//! time, locked to the beat (see `driver::live` and ARCHITECTURE.md, "Beat lock").

use super::control_arg::{summary_json, ControlArgs, PageParts};
use super::model_arg::{
    end_reason, file_name, out_dir_or_new, parse_genre, rig_or_default, show_result, DanceArgs,
};
use anyhow::{bail, Context as _};
use driver::audio::{AudioSource, CpalInput, FileSource};
use driver::bus::{open_bus, BusSpec};
use driver::clock::{Clock, SimClock};
use driver::live::{AudioClock, LiveCounters, LiveJob, LiveReport};
use driver::output::OutputConfig;
use driver::preview::{write_gif, PreviewInput, PREVIEW_STRIDE};
use driver::show::{self, MotionWorker, ShowParams, ShowProgress};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use model::live::LiveConfig;
use retarget::error::one_line;
use retarget::FRAME_DIMS;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Dance to live music: capture an input device (or pace a file in real time), track
/// the beat as it is heard, generate with the streaming model and drive the rig, the
/// motion's accents locked onto the predicted beats.
///
/// Writes telemetry.csv, state.csv (every 50 ms of audio: tempo, confidence, delay,
/// dancing/idle/resting), summary.json (latency, beat lock, faults) and preview.gif
/// into out/live-<UTC time>/ (or --out-dir).
///
/// Exit codes: 0 the input ended (or --duration was reached) and the rig is at rest;
/// 1 an error before starting (bad input, rig, bus, model); 2 bad usage; 3 the show
/// ended early (input lost, bus fault, generation failure) — the rig was eased to rest;
/// 130 interrupted (Ctrl-C, SIGTERM): the rig eased to rest, torque off.
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Audio input: a device id or name from `mathdance devices` (default: the default
    /// input), or file:PATH to feed a recorded file through the same real-time path.
    #[arg(long)]
    pub input: Option<String>,
    #[command(flatten)]
    pub dance: DanceArgs,
    #[command(flatten)]
    pub accent: super::model_arg::AccentArgs,
    /// Stop after this many seconds of audio.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Simulated time, as fast as the machine allows (needs --input file:PATH and --bus
    /// sim or physics): the same causal pipeline, for tests and long soak runs.
    #[arg(long)]
    pub fast: bool,
    /// Compute threads of the model (default 1: one thread gives the lowest latency —
    /// p99 4.3 ms against 46 ms with two on the 2-core box — and the edge model gains
    /// nothing from more).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Output loop rate, Hz (1..=200).
    #[arg(long, default_value_t = 50.0)]
    pub rate: f64,
    /// Telemetry CSV (default: <out-dir>/telemetry.csv).
    #[arg(long, value_name = "FILE.csv")]
    pub log: Option<PathBuf>,
    /// Do not balance a standing rig (self-collision stays on): for tests that show a
    /// dance falls without it.
    #[arg(long)]
    pub no_balance: bool,
    /// Do not read the rig's gyro: no ankle damping, the standing rig is balanced open
    /// loop (to compare, or for a rig built without the gyro board its file names).
    #[arg(long)]
    pub no_gyro: bool,
    /// Write no preview GIF.
    #[arg(long)]
    pub no_preview: bool,
    /// Folder for the outputs (default: out/live-<UTC time>/).
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    #[command(flatten)]
    pub control: ControlArgs,
}

/// Seconds of audio the input ring buffer holds.
const INPUT_BUFFER_S: f32 = 2.0;
/// Read size of a file input, seconds (a live callback delivers about this much).
const FILE_CHUNK_S: f64 = 0.01;
/// Chunks the live job may run ahead of the output (only reached with --fast).
const AHEAD_CHUNKS: usize = 64;

/// Runs `live`. `verbose` > 0 hides the status line.
pub fn run(args: Args, verbose: u8) -> anyhow::Result<()> {
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration {d}: must be a positive number of seconds");
        }
    }
    if args.threads == 0 {
        bail!("--threads must be at least 1");
    }
    // candle sizes its thread pools from this variable; set before any compute runs.
    std::env::set_var("RAYON_NUM_THREADS", args.threads.to_string());
    let spec = BusSpec::parse(&args.dance.bus)?;
    let file = args.input.as_deref().and_then(|i| i.strip_prefix("file:"));
    if args.fast && (file.is_none() || !super::model_arg::simulated_bus(&spec)) {
        bail!("--fast (simulated time) needs --input file:PATH and --bus sim or physics");
    }
    let mut rig = rig_or_default(args.dance.rig.as_deref())?;
    if args.no_gyro {
        rig.imu = None;
    }
    rig.check_retargetable()
        .with_context(|| format!("rig {} cannot be danced", rig.source.display()))?;
    let genre = args.dance.genre.as_deref().map(parse_genre).transpose()?;
    let options = args.dance.sampling.options(genre)?;
    let stop = driver::signals::stop_flag()?;
    let counters = Arc::new(LiveCounters::default());
    let info: show_control::web::InfoSource = {
        let c = counters.clone();
        Arc::new(move || {
            let tempo = c.tempo_centi_bpm.load(Ordering::Relaxed) as f64 / 100.0;
            let activity = match c.idle_state.load(Ordering::Relaxed) {
                _ if tempo <= 0.0 => "listening",
                0 => "dancing",
                1 => "idle",
                _ => "resting",
            };
            show_control::PipelineInfo {
                tempo_bpm: (tempo > 0.0).then_some(tempo),
                confidence: Some(f64::from(c.confidence_milli.load(Ordering::Relaxed)) / 1e3),
                activity,
                balance_margin_m: None,
            }
        })
    };
    // The surfaces start before anything moves (an e-stop is heard from here on).
    let control = args.control.start(PageParts {
        rig: &rig,
        cue: show_control::Cue::new(Vec::new()),
        info,
    })?;
    control.handle.set_accent(args.accent.accent()?);

    // The clock: simulated with --fast, else the audio clock the job drives.
    let sim_clock = args.fast.then(SimClock::new);
    let audio_clock = (!args.fast).then(AudioClock::new);
    let clock: Arc<dyn Clock> = match &sim_clock {
        Some(c) => Arc::new(c.clone()),
        None => Arc::new(audio_clock.clone().unwrap_or_default()),
    };
    let source: Box<dyn AudioSource> = match (file, args.input.as_deref()) {
        (Some(path), _) => {
            let path = Path::new(path);
            if args.fast {
                Box::new(FileSource::fast(path, FILE_CHUNK_S).context("--input")?)
            } else {
                // Paced on the wall clock: chunk k is released when a microphone would
                // have delivered it.
                let wall: Arc<dyn Clock> = Arc::new(driver::clock::SystemClock::new());
                Box::new(FileSource::paced(path, FILE_CHUNK_S, wall).context("--input")?)
            }
        }
        (None, device) => Box::new(CpalInput::open(device, INPUT_BUFFER_S).context("--input")?),
    };
    let input_name = source.describe();
    let mut cfg = LiveConfig::for_latency(f64::from(rig.actuator_latency_ms) / 1e3);
    cfg.max_s = args.duration;
    cfg.warp = args.accent.warp_config()?;
    let report = Arc::new(Mutex::new(LiveReport::default()));
    let model_dir = args.dance.model.clone();
    let out_dir = out_dir_or_new(args.out_dir.as_deref(), "live")?;
    let state_path = out_dir.join("state.csv");
    let state_log = std::fs::File::create(&state_path)
        .with_context(|| format!("{}: cannot create", state_path.display()))?;
    let job = LiveJob {
        source,
        load_model: Box::new(move || {
            model::pipeline::load_model(model_dir.as_deref()).map_err(|e| one_line(&e))
        }),
        options,
        config: cfg,
        clock: audio_clock.clone(),
        counters: counters.clone(),
        report: report.clone(),
        control: Some(control.handle.clone()),
        state_log: Some(Box::new(std::io::BufWriter::new(state_log))),
    };
    let mut worker = MotionWorker::spawn("mathdance-live", AHEAD_CHUNKS, move |em| job.run(em))?;
    // The model loads and the input starts before the bus is touched.
    worker
        .prefetch(1, Duration::from_secs(120))
        .map_err(|e| anyhow::anyhow!("live input: {e}"))?;

    let log_path = args
        .log
        .clone()
        .unwrap_or_else(|| out_dir.join("telemetry.csv"));
    let bus_clock: Arc<dyn Clock> = match &sim_clock {
        Some(c) => Arc::new(c.clone()),
        None => Arc::new(driver::clock::SystemClock::new()),
    };
    let bus = open_bus(&spec, &rig, bus_clock).with_context(|| format!("opening {spec}"))?;
    let output = OutputConfig {
        rate_hz: args.rate,
        stop_flag: Some(stop),
        control: Some(control.handle.clone()),
        view: control.view.clone(),
        log_path: Some(log_path.clone()),
        ..OutputConfig::default()
    };
    let bar = status_bar(verbose > 0);
    let outcome = show::run(
        ShowParams {
            rig: rig.clone(),
            bus,
            clock,
            output,
            worker,
            keep_every: if args.no_preview { 0 } else { PREVIEW_STRIDE },
            beats_s: Vec::new(),
            balance: !args.no_balance,
        },
        &mut |p| bar.set_message(status_message(p, &counters)),
    )
    .context("the show could not start")?;
    bar.finish_and_clear();
    let handle = control.handle.clone();
    let surface_counts = control.finish();
    eprint!("{}", outcome.report);
    let live = report.lock().map(|r| r.clone()).unwrap_or_default();

    let mut written = vec![file_name(&log_path)];
    if !args.no_preview && outcome.kept.motion.len() >= FRAME_DIMS {
        let path = out_dir.join("preview.gif");
        let input = PreviewInput {
            motion: &outcome.kept.motion,
            stride: PREVIEW_STRIDE,
            rig: Some((&rig, &outcome.kept.angles)),
            beats_s: &[],
        };
        write_gif(&path, &input)?;
        written.push(file_name(&path));
    }
    let r = &outcome.report;
    let ms = |q: f64| live.latency.quantile(q).map(|s| s * 1e3);
    let summary = serde_json::json!({
        "input": input_name,
        "rig": rig.source.display().to_string(),
        "bus": spec.to_string(),
        "fast": args.fast,
        "audio_s": live.audio_s,
        "frames": live.frames,
        "end": format!("{:?}", outcome.end),
        "end_reason": end_reason(&outcome),
        "estop_latency_ms": r.estop_latency_s.map(|s| s * 1e3),
        "control": summary_json(&handle, surface_counts),
        "loop_end": r.end.to_string(),
        "latency_ms": { "p50": ms(0.5), "p99": ms(0.99), "max": live.latency.max_s() * 1e3,
                        "tokens": live.latency.count() },
        // The device's own input latency (compensated on the live clock, not part of
        // latency_ms, which is processing only); null for files and simulated inputs.
        "input_latency_ms": (live.input_latency.count() > 0).then(|| serde_json::json!({
            "median": live.input_latency.quantile(0.5).map(|s| s * 1e3),
            "last": live.input_latency_last_s.map(|s| s * 1e3),
            "max": live.input_latency.max_s() * 1e3,
            "reads": live.input_latency.count(),
            "clamped": live.input_latency_clamped,
        })),
        "delay_s": live.delay_s,
        "beats_tracked": live.beats,
        "warp": { "snapped": live.warp.snapped, "unsnapped": live.warp.unsnapped,
                  "free": live.warp.free, "late_frames": live.warp.late_frames },
        "input_overruns": counters.overruns.load(Ordering::Relaxed),
        "frames_late": r.frames_late,
        "bus_errors": r.bus_errors,
        "gyro_reads": r.gyro_reads,
        "gyro_errors": r.gyro_errors,
        "faults": r.faults.len(),
        "torque_off": r.torque_off,
        "held_standing": r.held_standing,
        "physics": super::model_arg::physics_json(r),
        "safety": super::safety_report::summary_json(&outcome.safety, !args.no_balance),
    });
    let safety_path = out_dir.join("safety.csv");
    super::safety_report::write_csv(&safety_path, &outcome.safety_frames)?;
    written.push(file_name(&safety_path));
    eprintln!("{}", super::safety_report::one_line(&outcome.safety));
    let summary_path = out_dir.join("summary.json");
    std::fs::write(&summary_path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("{}: cannot write", summary_path.display()))?;
    written.push(file_name(&summary_path));
    println!(
        "live: wrote {} in {}",
        written.join(", "),
        out_dir.display()
    );

    show_result(&outcome, "live input stopped")
}
fn status_bar(hidden: bool) -> ProgressBar {
    let target = if hidden {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr_with_hz(10)
    };
    let bar = ProgressBar::with_draw_target(None, target);
    if let Ok(style) = ProgressStyle::with_template("{spinner} live {msg}") {
        bar.set_style(style);
    }
    bar.enable_steady_tick(Duration::from_millis(100));
    bar
}

fn status_message(p: &ShowProgress, c: &LiveCounters) -> String {
    let tempo = c.tempo_centi_bpm.load(Ordering::Relaxed) as f64 / 100.0;
    let state = match c.idle_state.load(Ordering::Relaxed) {
        0 => "dancing",
        1 => "idle",
        _ => "resting",
    };
    let err = driver::status::tracking_error_text(&p.stats);
    let input = match c.input_latency_us.load(Ordering::Relaxed) {
        driver::live::NO_INPUT_LATENCY => String::new(),
        us => format!("  in {:.1} ms", us as f64 / 1e3),
    };
    format!(
        "{:7.1} s  {}  {state}  tokens {}  late {}  {err}  faults {}{input}",
        p.clock_s,
        if tempo > 0.0 {
            format!("{tempo:5.1} BPM")
        } else {
            "  -- BPM".into()
        },
        c.tokens.load(Ordering::Relaxed),
        c.late_frames.load(Ordering::Relaxed),
        p.stats.faults(),
    )
}
