//! The show-control flags shared by `replay` and `live`: `--osc[=ADDR]`, `--osc-out ADDR`,
//! `--osc-allow ADDR`, `--ui[=ADDR]`, `--ui-token TOKEN`.

use driver::output::{ShowControl, ShowView};
use retarget::rig::Rig;
use show_control::osc::{OscConfig, OscCounts, OscServer};
use show_control::web::{InfoSource, WebConfig, WebCounts, WebServer};
use show_control::Cue;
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
    /// Serve the control page on ADDR (default 127.0.0.1:7380; give a value as
    /// --ui=ADDR): the dancer and the rig in 3D, the beat, the servos, and every control
    /// (E-STOP, start, pause, stop, accent, energy, genre, track), each with a key. A
    /// non-loopback ADDR needs --ui-token.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, require_equals = true,
          default_missing_value = DEFAULT_UI_TEXT)]
    pub ui: Option<SocketAddr>,
    /// The token the control page needs to drive the rig (open
    /// http://ADDR/?token=TOKEN); required for a non-loopback --ui.
    #[arg(long, value_name = "TOKEN", requires = "ui")]
    pub ui_token: Option<String>,
}

const DEFAULT_LISTEN_TEXT: &str = "127.0.0.1:9000";
const DEFAULT_UI_TEXT: &str = "127.0.0.1:7380";

/// The show's control channel and the surfaces feeding it.
pub struct Control {
    /// The handle given to the output loop and the motion job (always there: Ctrl-C
    /// aside, a show without surfaces simply never hears from it).
    pub handle: ShowControl,
    /// The control page's view of the show (with --ui): give it to the output loop.
    pub view: Option<ShowView>,
    osc: Option<OscServer>,
    web: Option<WebServer>,
}

/// What the control page needs besides the flags.
pub struct PageParts<'a> {
    /// The rig it draws.
    pub rig: &'a Rig,
    /// The set list.
    pub cue: Cue,
    /// Tempo, confidence, activity.
    pub info: InfoSource,
}

impl ControlArgs {
    /// Checks the access rules and starts the surfaces asked for.
    pub fn start(&self, page: PageParts<'_>) -> anyhow::Result<Control> {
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
        let (view, web) = match self.ui {
            None => (None, None),
            Some(listen) => {
                let view = ShowView::new();
                let cfg = WebConfig {
                    listen,
                    token: self.ui_token.clone(),
                };
                let server = WebServer::start(
                    cfg,
                    handle.clone(),
                    view.clone(),
                    page.rig,
                    page.cue,
                    page.info,
                )?;
                let token = if self.ui_token.is_some() {
                    "?token=TOKEN"
                } else {
                    ""
                };
                eprintln!("control page on http://{}/{token}", server.local_addr());
                (Some(view), Some(server))
            }
        };
        Ok(Control {
            handle,
            view,
            osc,
            web,
        })
    }

    /// Whether any surface is on (the show then keeps its queues short, so a change is
    /// felt soon).
    pub fn any(&self) -> bool {
        self.osc.is_some() || self.ui.is_some()
    }
}

/// What the surfaces counted, for the summary.
pub struct SurfaceCounts {
    osc: Option<OscCounts>,
    ui: Option<WebCounts>,
}

impl Control {
    /// Stops the surfaces (the page is shown the show's last state first); their counts.
    pub fn finish(self) -> SurfaceCounts {
        SurfaceCounts {
            osc: self.osc.map(OscServer::shutdown),
            ui: self.web.map(WebServer::shutdown),
        }
    }
}

/// The `control` object of `summary.json`.
pub fn summary_json(handle: &ShowControl, counts: SurfaceCounts) -> serde_json::Value {
    let SurfaceCounts { osc, ui } = counts;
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
        "ui": ui.map(|c| serde_json::json!({
            "connections": c.connections, "refused_token": c.refused_token,
            "refused_origin": c.refused_origin, "applied": c.applied, "rejected": c.rejected,
            "states": c.states, "estop_transit_ms": c.estop_transit_ms,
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
        assert_eq!(
            DEFAULT_UI_TEXT.parse::<SocketAddr>().ok(),
            Some(show_control::web::DEFAULT_LISTEN)
        );
    }
}
