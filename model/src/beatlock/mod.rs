//! Beat lock: making generated motion land on the beat, and behaving well when the music
//! stops.
//!
//! - [`BeatWarp`] time-warps a stream of generated SMPL frames so its accents (speed
//!   minima) fall on the beats of a [`BeatGrid`]: a known list for replay, the online
//!   tracker's predictions for live mode.
//! - [`IdleBlend`] eases the dance into an idle sway after a few seconds of silence, then
//!   into rest, and back when the music returns.
//!
//! See ARCHITECTURE.md ("Beat lock") for why this design and how its delays add up.

mod idle;
mod minima;
mod warp;

pub use idle::{IdleBlend, IdleConfig, IdleState};
pub use minima::MinimaDetector;
pub use warp::{BeatGrid, BeatWarp, KnownBeats, NeedMotion, WarpConfig, WarpStats};
