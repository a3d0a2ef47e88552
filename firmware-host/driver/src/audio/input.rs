//! A live input device through cpal, decoupled from the reader by an SPSC ring buffer.

use super::devices::device_name;
use super::latency::LatencyCell;
use super::{find_device, AudioSource, AudioSourceError};
use cpal::traits::{DeviceTrait, StreamTrait};
use ringbuf::traits::{Consumer, Producer, Split};
use ringbuf::{HeapCons, HeapProd, HeapRb};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long `read` waits for the first sample before reporting a stalled device.
const STALL_TIMEOUT: Duration = Duration::from_secs(3);

/// A cpal input stream, downmixed to mono into a lock-free ring buffer.
pub struct CpalInput {
    name: String,
    sample_rate: u32,
    consumer: HeapCons<f32>,
    scratch: Vec<f32>,
    overruns: Arc<AtomicU64>,
    captured: Arc<AtomicU64>,
    latency: Arc<LatencyCell>,
    failed: Arc<AtomicBool>,
    // Kept alive: dropping the stream stops capture.
    _stream: cpal::Stream,
}

struct Capture {
    producer: HeapProd<f32>,
    channels: usize,
    overruns: Arc<AtomicU64>,
    /// Frames delivered by the device so far (kept or dropped): the audio clock.
    captured: Arc<AtomicU64>,
    /// The device's input latency as of the latest callback.
    latency: Arc<LatencyCell>,
    sample_rate: u32,
}

impl Capture {
    /// The audio callback's whole job (real-time path: no allocation, no lock, no
    /// syscall): average each frame's channels and push the result; count what does not
    /// fit; store the device's input latency from the callback's timestamps.
    fn push<T: Copy>(
        &mut self,
        data: &[T],
        info: &cpal::InputCallbackInfo,
        to_f32: impl Fn(T) -> f32,
    ) {
        let ts = info.timestamp();
        self.latency.record(
            ts.callback.as_nanos(),
            ts.capture.as_nanos(),
            data.len() / self.channels,
            self.sample_rate,
        );
        let scale = 1.0 / self.channels as f32;
        let mut dropped = 0u64;
        for frame in data.chunks_exact(self.channels) {
            let s = frame.iter().map(|&x| to_f32(x)).sum::<f32>() * scale;
            if self.producer.try_push(s).is_err() {
                dropped += 1;
            }
        }
        if dropped > 0 {
            self.overruns.fetch_add(dropped, Ordering::Relaxed);
        }
        self.captured
            .fetch_add((data.len() / self.channels) as u64, Ordering::Release);
    }
}

impl CpalInput {
    /// Opens `device` (by id or name; the default input when `None`) at its default
    /// configuration, with a ring buffer holding `buffer_s` seconds.
    pub fn open(device: Option<&str>, buffer_s: f32) -> Result<Self, AudioSourceError> {
        let dev = find_device(device, true)?;
        let name = device_name(&dev).unwrap_or_else(|| device.unwrap_or("default").to_string());
        let backend = |message: String| AudioSourceError::Backend {
            device: name.clone(),
            message,
        };
        let supported = dev
            .default_input_config()
            .map_err(|e| backend(e.to_string()))?;
        let config = supported.config();
        let sample_rate = config.sample_rate;
        music::audio::check_sample_rate(sample_rate).map_err(|e| backend(e.to_string()))?;
        let channels = usize::from(config.channels).max(1);
        let capacity = ((buffer_s.max(0.05) * sample_rate as f32) as usize).max(1024);
        let (producer, consumer) = HeapRb::<f32>::new(capacity).split();
        let overruns = Arc::new(AtomicU64::new(0));
        let failed = Arc::new(AtomicBool::new(false));
        let captured = Arc::new(AtomicU64::new(0));
        let latency = Arc::new(LatencyCell::new());
        let mut capture = Capture {
            producer,
            channels,
            overruns: overruns.clone(),
            captured: captured.clone(),
            latency: latency.clone(),
            sample_rate,
        };
        let failed_cb = failed.clone();
        let on_error = move |err: cpal::Error| {
            tracing::error!(%err, "audio input stream error");
            failed_cb.store(true, Ordering::Relaxed);
        };
        let stream = match supported.sample_format() {
            cpal::SampleFormat::F32 => dev.build_input_stream(
                config,
                move |d: &[f32], i: &cpal::InputCallbackInfo| capture.push(d, i, |x| x),
                on_error,
                None,
            ),
            cpal::SampleFormat::I16 => dev.build_input_stream(
                config,
                move |d: &[i16], i: &cpal::InputCallbackInfo| {
                    capture.push(d, i, |x| f32::from(x) / 32768.0)
                },
                on_error,
                None,
            ),
            cpal::SampleFormat::I32 => dev.build_input_stream(
                config,
                move |d: &[i32], i: &cpal::InputCallbackInfo| {
                    capture.push(d, i, |x| x as f32 / 2_147_483_648.0)
                },
                on_error,
                None,
            ),
            cpal::SampleFormat::U8 => dev.build_input_stream(
                config,
                move |d: &[u8], i: &cpal::InputCallbackInfo| {
                    capture.push(d, i, |x| (f32::from(x) - 128.0) / 128.0)
                },
                on_error,
                None,
            ),
            other => return Err(backend(format!("unsupported sample format {other}"))),
        }
        .map_err(|e| backend(e.to_string()))?;
        stream.play().map_err(|e| backend(e.to_string()))?;
        tracing::info!(device = %name, sample_rate, channels, "audio input open");
        Ok(Self {
            name,
            sample_rate,
            consumer,
            scratch: vec![0.0; 4096],
            overruns,
            captured,
            latency,
            failed,
            _stream: stream,
        })
    }
}

impl AudioSource for CpalInput {
    fn sample_rate(&self) -> u32 {
        self.sample_rate
    }

    fn read(&mut self, out: &mut Vec<f32>) -> Result<usize, AudioSourceError> {
        let start = Instant::now();
        loop {
            let n = self.consumer.pop_slice(&mut self.scratch);
            if n > 0 {
                out.extend_from_slice(&self.scratch[..n]);
                return Ok(n);
            }
            if self.failed.load(Ordering::Relaxed) {
                return Err(AudioSourceError::Backend {
                    device: self.name.clone(),
                    message: "the input stream failed (see the log)".into(),
                });
            }
            if start.elapsed() > STALL_TIMEOUT {
                return Err(AudioSourceError::Backend {
                    device: self.name.clone(),
                    message: format!("no samples for {} s", STALL_TIMEOUT.as_secs()),
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn overruns(&self) -> u64 {
        self.overruns.load(Ordering::Relaxed)
    }

    fn captured_s(&self) -> Option<f64> {
        Some(self.captured.load(Ordering::Acquire) as f64 / f64::from(self.sample_rate))
    }

    fn input_latency_s(&self) -> Option<f64> {
        self.latency.get_s()
    }

    fn describe(&self) -> String {
        format!("input device {} ({} Hz)", self.name, self.sample_rate)
    }
}
