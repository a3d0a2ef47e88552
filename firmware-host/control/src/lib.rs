//! Show control for mathdance: the surfaces an operator runs a show from, on top of the
//! driver's lock-free control channel ([`driver::output::ShowControl`]).
//!
//! - [`osc`]: OSC over UDP (`rosc`). In: `/mathdance/stop`, `/mathdance/estop`,
//!   `/mathdance/pause`, `/mathdance/resume`, `/mathdance/accent f`, `/mathdance/genre s`,
//!   `/mathdance/energy f`. Out: `/mathdance/beat i` on each beat, `/mathdance/state s` on
//!   each change, `/mathdance/fault is` on each servo fault. A packet that is not OSC, or
//!   an address or argument this crate does not know, is counted and ignored.
//! - [`access`]: who may drive the rig. A listener binds to loopback unless told
//!   otherwise; a non-loopback address needs the senders it accepts named (`--osc-allow`),
//!   and a packet from anyone else is refused (counted).
//!
//! - [`web`]: the control page (axum + WebSocket on a small tokio runtime): the dancer and
//!   the rig in 3D, the beat, the servos, and every control, with a token beyond
//!   loopback and the page's own origin only.
//! - [`cue`]: the set list (the tracks named at start, which one plays).
//!
//! The e-stop never waits on this crate: [`driver::output::ShowControl::estop`] reaches the
//! output loop's thread directly; the OSC listener only calls it, first thing after
//! decoding the packet.
//!
//! ```no_run
//! use driver::output::ShowControl;
//! use show_control::osc::{OscConfig, OscServer};
//!
//! let control = ShowControl::new();
//! let server = OscServer::start(OscConfig::loopback(), control.clone()).unwrap();
//! // … `driver::show::run` with `OutputConfig { control: Some(control), .. }` …
//! let counts = server.shutdown();
//! println!("{} packets, {} malformed", counts.received, counts.malformed);
//! ```
#![warn(missing_docs)]

pub mod access;
pub mod cue;
pub mod osc;
pub mod web;

pub use access::AccessError;
pub use cue::Cue;
pub use osc::{OscConfig, OscCounts, OscError, OscServer};
pub use web::{PipelineInfo, WebConfig, WebCounts, WebError, WebServer};

/// The name a [`driver::output::LoopPhase`] and the control's state go by on the surfaces
/// (OSC `/mathdance/state`): `starting`, `dancing`, `holding`, `resting`, `paused`,
/// `stopping`, `reconnecting`, then how it ended: `done`, `stopped`, `estop`.
pub fn state_name(status: &driver::output::Status) -> &'static str {
    use driver::output::{ControlEnd, LoopPhase};
    match status.end {
        ControlEnd::EStop => return "estop",
        ControlEnd::Stopped => return "stopped",
        ControlEnd::Other => return "done",
        ControlEnd::Running => {}
    }
    match status.phase {
        LoopPhase::SoftStart => "starting",
        LoopPhase::Running => "dancing",
        LoopPhase::Hold => "holding",
        LoopPhase::WatchdogRest => "resting",
        LoopPhase::Paused => "paused",
        LoopPhase::SoftStop => "stopping",
        LoopPhase::Reconnecting => "reconnecting",
        LoopPhase::Done => "done",
    }
}

/// A genre by name (case-insensitive) or id `0..=15`; `none` (or an empty string) for no
/// genre. `None` when it is none of these.
pub fn parse_genre(text: &str) -> Option<Option<u8>> {
    let t = text.trim();
    if t.is_empty() || t.eq_ignore_ascii_case("none") {
        return Some(None);
    }
    if let Ok(id) = t.parse::<u8>() {
        return music::genres::genre_name(id).map(|_| Some(id));
    }
    (0..=u8::MAX)
        .map_while(|id| music::genres::genre_name(id).map(|name| (id, name)))
        .find(|(_, name)| name.eq_ignore_ascii_case(t))
        .map(|(id, _)| Some(id))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn genres_parse_by_name_id_or_none() {
        let first = music::genres::genre_name(0).unwrap_or_default();
        assert_eq!(parse_genre(first), Some(Some(0)));
        assert_eq!(parse_genre(&first.to_ascii_uppercase()), Some(Some(0)));
        assert_eq!(parse_genre("15"), Some(Some(15)));
        assert_eq!(parse_genre("none"), Some(None));
        assert_eq!(parse_genre("16"), None);
        assert_eq!(parse_genre("polka-metal"), None);
    }
}
