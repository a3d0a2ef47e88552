//! The show-control flags shared by `replay` and `live`: `--osc[=ADDR]`, `--osc-out ADDR`,
//! `--osc-allow ADDR`.

use driver::output::ShowControl;
use show_control::osc::{OscConfig, OscCounts, OscServer};
use std::net::{IpAddr, SocketAddr};

/// How the show is controlled besides Ctrl-C.
#[derive(clap::Args, Debug, Clone)]
pub struct ControlArgs {
    /// Take show control over OSC (UDP) on ADDR (default 127.0.0.1:9000; give a value as
    /// --osc=ADDR): /mathdance/{estop,stop,pause,resume}, /mathdance/accent f (0..4),
    /// /mathdance/energy f (0..1), /mathdance/genre s. A non-loopback ADDR needs
    /// --osc-allow.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, require_equals = true,
          default_missing_value = DEFAULT_LISTEN_TEXT)]
    pub osc: Option<SocketAddr>,
    /// Send /mathdance/beat i, /mathdance/state s and /mathdance/fault is to ADDR.
    #[arg(long, value_name = "ADDR", requires = "osc")]
    pub osc_out: Option<SocketAddr>,
    /// Accept OSC control only from this sender IP (repeat for more); required for a
    /// non-loopback --osc, and then every other sender is refused, loopback included.
    #[arg(long, value_name = "ADDR", requires = "osc")]
    pub osc_allow: Vec<IpAddr>,
}

const DEFAULT_LISTEN_TEXT: &str = "127.0.0.1:9000";

/// The show's control channel and the surfaces feeding it.
pub struct Control {
    /// The handle given to the output loop and the motion job (always there: Ctrl-C
    /// aside, a show without surfaces simply never hears from it).
    pub handle: ShowControl,
    osc: Option<OscServer>,
}

impl ControlArgs {
    /// Checks the access rules and starts the surfaces asked for.
    pub fn start(&self) -> anyhow::Result<Control> {
        let handle = ShowControl::new();
        let osc = match self.osc {
            None => None,
            Some(listen) => {
                let cfg = OscConfig {
                    listen,
                    allow: self.osc_allow.clone(),
                    out: self.osc_out,
                };
                let server = OscServer::start(cfg, handle.clone())?;
                eprintln!("OSC control on udp://{}", server.local_addr());
                Some(server)
            }
        };
        Ok(Control { handle, osc })
    }

    /// Whether any surface is on (the show then keeps its queues short, so a change is
    /// felt soon).
    pub fn any(&self) -> bool {
        self.osc.is_some()
    }
}

impl Control {
    /// Stops the surfaces; the OSC counts for the summary.
    pub fn finish(self) -> Option<OscCounts> {
        self.osc.map(OscServer::shutdown)
    }
}

/// The `control` object of `summary.json`.
pub fn summary_json(handle: &ShowControl, osc: Option<OscCounts>) -> serde_json::Value {
    let st = handle.status();
    serde_json::json!({
        "accent": st.accent.level(),
        "energy": st.energy,
        "genre": st.genre.and_then(music::genres::genre_name),
        "osc": osc.map(|c| serde_json::json!({
            "received": c.received, "applied": c.applied, "malformed": c.malformed,
            "rejected": c.rejected, "refused": c.refused, "sent": c.sent,
            "send_errors": c.send_errors,
        })),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_listen_text_is_the_library_default() {
        assert_eq!(
            DEFAULT_LISTEN_TEXT.parse::<SocketAddr>().ok(),
            Some(show_control::osc::DEFAULT_LISTEN)
        );
    }
}
