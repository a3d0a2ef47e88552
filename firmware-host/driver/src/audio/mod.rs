//! Audio in and out for the driver: where samples come from and the clock the show
//! follows.
//!
//! Every source implements [`AudioSource`]: a stream of mono `f32` samples at a fixed
//! rate, read by the feature thread. Three sources exist:
//! - [`CpalInput`]: a live input device. Its callback only copies (and downmixes) into a
//!   lock-free SPSC ring buffer — no allocation, no lock; when the reader falls behind,
//!   the samples that do not fit are dropped and counted as overruns, never fatal.
//! - [`FileSource::paced`]: a file decoded as it plays, released in real time against a
//!   [`Clock`](crate::clock::Clock), for timed tests and rehearsals without a microphone.
//! - [`FileSource::fast`]: a file decoded as it is read, as fast as the reader can take it.
//!
//! [`Playback`] plays a clip on an output device; its [`PlaybackClock`] is the show's
//! master clock (the motion follows what the audience hears, not the decoder).

mod alsa_log;
mod devices;
mod file;
mod input;
mod latency;
mod playback;

pub use devices::{find_device, list_devices};
pub use file::FileSource;
pub use input::CpalInput;
pub use latency::{InputLatencyGuard, LatencyCell, MAX_INPUT_LATENCY_S};
pub use playback::{Playback, PlaybackClock};

/// Why audio could not be read or played.
#[derive(Debug, thiserror::Error)]
pub enum AudioSourceError {
    /// The file could not be decoded.
    #[error(transparent)]
    Decode(#[from] music::audio::AudioError),
    /// No device matches the requested name.
    #[error("no {direction} audio device matches {name:?} (see `mathdance devices`)")]
    NoDevice {
        /// "input" or "output".
        direction: &'static str,
        /// The requested name.
        name: String,
    },
    /// The audio backend failed (device busy, unsupported format, stream error, …).
    #[error("audio device {device:?}: {message}")]
    Backend {
        /// The device.
        device: String,
        /// The backend's message.
        message: String,
    },
}

/// A stream of mono samples at a fixed rate.
pub trait AudioSource: Send {
    /// Samples per second.
    fn sample_rate(&self) -> u32;
    /// Waits until samples are available, appends them to `out` and returns how many;
    /// `Ok(0)` means the source has ended.
    fn read(&mut self, out: &mut Vec<f32>) -> Result<usize, AudioSourceError>;
    /// Samples lost because the reader fell behind (0 for sources that cannot overrun).
    fn overruns(&self) -> u64 {
        0
    }
    /// Audio time of the newest sample the source has delivered, read or not, seconds:
    /// what is being heard now, so a reader that falls behind does not slow the show's
    /// clock. `None` (the default): unknown; what was read is all there is.
    fn captured_s(&self) -> Option<f64> {
        None
    }
    /// The device's own input latency, seconds: how long the newest delivered sample
    /// spent in the device and driver before the source saw it (capture instant →
    /// callback instant). The sound that sample holds was in the room that long before
    /// [`captured_s`](Self::captured_s) counted it, so the live clock adds it. `None`
    /// (the default): not measured — files and simulated sources, or a device before
    /// its first callback. The figure is as the device reported it; readers judge it
    /// with [`InputLatencyGuard`].
    fn input_latency_s(&self) -> Option<f64> {
        None
    }
    /// What this source is, for logs.
    fn describe(&self) -> String;
}
