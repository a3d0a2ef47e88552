//! Playing a clip on an output device; its playhead is the show's master clock.

use super::devices::device_name;
use super::{find_device, AudioSourceError};
use crate::clock::Clock;
use cpal::traits::{DeviceTrait, StreamTrait};
use music::audio::{resample, Audio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Shared between the output callback and readers of the playhead.
struct Playhead {
    rate: u32,
    /// Frames handed to the device so far.
    frames_written: AtomicU64,
    /// Frames written before the latest callback began.
    frames_at_callback: AtomicU64,
    /// Nanoseconds since `epoch` at which the latest callback began.
    callback_ns: AtomicU64,
    /// Device latency (callback → playback) reported by the latest callback, ns.
    latency_ns: AtomicU64,
    epoch: Instant,
}

/// The time of what the audience hears: seconds of the clip played so far, derived
/// from the frames the device has consumed minus its reported output latency, and
/// interpolated with wall time between callbacks (never running ahead of the frames
/// written). Negative before the first sound leaves the speaker.
#[derive(Clone)]
pub struct PlaybackClock {
    head: Arc<Playhead>,
}

impl PlaybackClock {
    /// The playhead in seconds.
    pub fn playhead_s(&self) -> f64 {
        let h = &self.head;
        let rate = f64::from(h.rate);
        let written = h.frames_written.load(Ordering::Acquire) as f64 / rate;
        let at_cb = h.frames_at_callback.load(Ordering::Acquire) as f64 / rate;
        let cb_s = h.callback_ns.load(Ordering::Acquire) as f64 * 1e-9;
        let lat_s = h.latency_ns.load(Ordering::Acquire) as f64 * 1e-9;
        if h.frames_written.load(Ordering::Acquire) == 0 {
            return -lat_s;
        }
        let since = h.epoch.elapsed().as_secs_f64() - cb_s;
        (at_cb + since).min(written) - lat_s
    }
}

impl Clock for PlaybackClock {
    fn now_s(&self) -> f64 {
        self.playhead_s()
    }

    fn sleep_until(&self, t_s: f64) {
        loop {
            let left = t_s - self.playhead_s();
            if left <= 0.0 {
                return;
            }
            std::thread::sleep(Duration::from_secs_f64(left.min(0.005)));
        }
    }
}

/// A clip playing on an output device. Dropping it stops the sound.
pub struct Playback {
    clock: PlaybackClock,
    duration_s: f64,
    _stream: cpal::Stream,
}

impl Playback {
    /// Starts playing `audio` on `device` (by id or name; the default output when
    /// `None`), resampled to the device's rate and copied to all its channels.
    pub fn start(audio: &Audio, device: Option<&str>) -> Result<Self, AudioSourceError> {
        let dev = find_device(device, false)?;
        let name = device_name(&dev).unwrap_or_else(|| device.unwrap_or("default").to_string());
        let backend = |message: String| AudioSourceError::Backend {
            device: name.clone(),
            message,
        };
        let supported = dev
            .default_output_config()
            .map_err(|e| backend(e.to_string()))?;
        if supported.sample_format() != cpal::SampleFormat::F32 {
            return Err(backend(format!(
                "default output format is {}, only f32 is supported",
                supported.sample_format()
            )));
        }
        let config = supported.config();
        let rate = config.sample_rate;
        let channels = usize::from(config.channels).max(1);
        let clip: Arc<Vec<f32>> = Arc::new(resample(audio, rate)?.samples);
        let head = Arc::new(Playhead {
            rate,
            frames_written: AtomicU64::new(0),
            frames_at_callback: AtomicU64::new(0),
            callback_ns: AtomicU64::new(0),
            latency_ns: AtomicU64::new(0),
            epoch: Instant::now(),
        });
        let cb_head = head.clone();
        let cb_clip = clip.clone();
        let stream = dev
            .build_output_stream(
                config,
                // Real-time path: no allocation, no lock — copy and publish atomics.
                move |out: &mut [f32], info: &cpal::OutputCallbackInfo| {
                    let ts = info.timestamp();
                    let lat = ts.playback.duration_since(ts.callback);
                    cb_head
                        .latency_ns
                        .store(lat.as_nanos() as u64, Ordering::Release);
                    let pos = cb_head.frames_written.load(Ordering::Acquire) as usize;
                    cb_head
                        .frames_at_callback
                        .store(pos as u64, Ordering::Release);
                    cb_head
                        .callback_ns
                        .store(cb_head.epoch.elapsed().as_nanos() as u64, Ordering::Release);
                    let frames = out.len() / channels;
                    for (i, frame) in out.chunks_exact_mut(channels).enumerate() {
                        let s = cb_clip.get(pos + i).copied().unwrap_or(0.0);
                        frame.fill(s);
                    }
                    cb_head
                        .frames_written
                        .store((pos + frames) as u64, Ordering::Release);
                },
                |err| tracing::error!(%err, "audio output stream error"),
                None,
            )
            .map_err(|e| backend(e.to_string()))?;
        stream.play().map_err(|e| backend(e.to_string()))?;
        Ok(Self {
            clock: PlaybackClock { head },
            duration_s: clip.len() as f64 / f64::from(rate),
            _stream: stream,
        })
    }

    /// The master clock of the show.
    pub fn clock(&self) -> PlaybackClock {
        self.clock.clone()
    }

    /// Whether the whole clip has been heard.
    pub fn finished(&self) -> bool {
        self.clock.playhead_s() >= self.duration_s
    }
}
