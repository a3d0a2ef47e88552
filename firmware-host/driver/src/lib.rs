//! The mathdance driver: everything between the dance and the hardware.
//!
//! - [`audio`]: sound in and out — a cpal input whose callback only fills a lock-free ring,
//!   files paced on a clock, and playback whose device clock is the show's master clock.
//! - [`bus`]: servo buses behind one [`bus::ServoBus`] trait — Dynamixel 2.0 (`dynamixel2`),
//!   Pololu Maestro and SSC-32 (`serialport`), and a byte-faithful simulated XL430 rig,
//!   in process or on a pseudo-terminal. Framing comes from the `servo-protocol` crate.
//! - [`clock`]: wall time, or simulated time that jumps when slept on (`--fast`, tests).
//! - [`output`]: the fixed-rate output loop — interpolation, the hard limiter, soft start
//!   and stop, the watchdog, telemetry.
//! - [`show`]: a dance played through the output loop — the motion worker thread that
//!   generates ahead, the feeder that retargets and timestamps, the monitored bus.
//! - [`live`]: the live job — audio in, the `model` crate's streaming pipeline, frames out
//!   just in time on the audio clock.
//! - [`preview`], [`status`], [`signals`]: the preview GIF, the status line, Ctrl-C.
//!
//! The dance itself (music analysis, the networks, the beat lock) lives in the `model`
//! crate and below; this crate owns threads, clocks and devices. It never prints and
//! never exits: the binary shows its errors.

pub mod audio;
pub mod bus;
pub mod clock;
pub mod live;
pub mod output;
pub mod preview;
pub mod show;
pub mod signals;
pub mod status;
