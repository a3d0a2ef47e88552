//! The controls a page sends over its WebSocket, one JSON object a message:
//! `{"cmd": "estop" | "stop" | "pause" | "resume" | "start" | "accent" | "energy" |
//! "genre" | "track", "value": …, "sent_at_ms": …}`.
//!
//! `estop` acts on any message naming it, whatever else the message holds; it is
//! applied before anything else is looked at. `start` starts a waiting show, or resumes
//! a paused one. `track` takes an index into the set list given at start (never a path).
//! `sent_at_ms` (optional) is the page's wall clock at the click, epoch milliseconds: the
//! transit to the server is recorded for the e-stop's click-to-torque-off figure.

use crate::cue::Cue;
use driver::output::{Accent, ShowControl};
use serde::Deserialize;

/// One message from the page.
#[derive(Debug, Deserialize)]
struct Message {
    cmd: String,
    #[serde(default)]
    value: serde_json::Value,
    #[serde(default)]
    sent_at_ms: Option<f64>,
}

/// What a message did.
#[derive(Debug, Clone, PartialEq)]
pub enum Applied {
    /// The e-stop, with the page's click time (epoch ms) if it gave one.
    EStop {
        /// `sent_at_ms` of the message.
        sent_at_ms: Option<f64>,
    },
    /// Any other control, applied.
    Other,
}

/// Applies one message to the show; the error says what was wrong with it (one line).
pub fn apply(text: &str, control: &ShowControl, cue: &Cue) -> Result<Applied, String> {
    let msg: Message = match serde_json::from_str(text) {
        Ok(m) => m,
        Err(e) => {
            // Even a message that does not parse stops the rig if it says so.
            if text.contains("\"estop\"") {
                control.estop();
                return Ok(Applied::EStop { sent_at_ms: None });
            }
            return Err(format!("not a control message: {e}"));
        }
    };
    let number = || {
        msg.value
            .as_f64()
            .ok_or_else(|| format!("{}: the value must be a number", msg.cmd))
    };
    match msg.cmd.as_str() {
        "estop" => {
            control.estop();
            return Ok(Applied::EStop {
                sent_at_ms: msg.sent_at_ms,
            });
        }
        "stop" => control.stop(),
        "pause" => control.pause(),
        "resume" => control.resume(),
        "start" => {
            if cue.started() {
                control.resume();
            } else {
                cue.start();
            }
        }
        "accent" => control.set_accent(Accent::new(number()?).map_err(|e| e.to_string())?),
        "energy" => control
            .set_energy(number()? as f32)
            .map_err(|e| e.to_string())?,
        "genre" => {
            let text = match &msg.value {
                serde_json::Value::String(s) => s.clone(),
                serde_json::Value::Null => String::new(),
                serde_json::Value::Number(n) => n.to_string(),
                _ => return Err("genre: give a name, an id 0..15 or none".into()),
            };
            let genre = crate::parse_genre(&text)
                .ok_or_else(|| format!("genre `{text}`: not one of the 16 genres, or none"))?;
            control.set_genre(genre).map_err(|e| e.to_string())?;
        }
        "track" => {
            let k = number()?;
            if !(k.is_finite() && k >= 0.0 && k.fract() == 0.0) {
                return Err(format!("track {k}: give the index of a track in the list"));
            }
            cue.choose(k as usize).map_err(|e| {
                if cue.started() {
                    "track: the show has started; the track is chosen before it starts".into()
                } else {
                    e.to_string()
                }
            })?;
        }
        other => return Err(format!("unknown control `{other}`")),
    }
    Ok(Applied::Other)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (ShowControl, Cue) {
        (
            ShowControl::new(),
            Cue::new(vec!["a".into(), "b".into(), "c".into()]),
        )
    }

    #[test]
    fn every_control_reaches_the_show() {
        let (c, q) = setup();
        assert_eq!(
            apply(r#"{"cmd":"accent","value":0}"#, &c, &q),
            Ok(Applied::Other)
        );
        assert_eq!(c.accent().level(), 0);
        apply(r#"{"cmd":"energy","value":0.5}"#, &c, &q).unwrap();
        assert_eq!(c.energy(), 0.5);
        apply(r#"{"cmd":"genre","value":"none"}"#, &c, &q).unwrap();
        assert_eq!(c.genre(), None);
        apply(r#"{"cmd":"genre","value":3}"#, &c, &q).unwrap();
        assert_eq!(c.genre(), Some(3));
        apply(r#"{"cmd":"track","value":2}"#, &c, &q).unwrap();
        assert_eq!(q.chosen(), 2);
        apply(r#"{"cmd":"start"}"#, &c, &q).unwrap();
        assert!(q.started());
        apply(r#"{"cmd":"pause"}"#, &c, &q).unwrap();
        assert!(c.paused());
        apply(r#"{"cmd":"start"}"#, &c, &q).unwrap();
        assert!(!c.paused());
        apply(r#"{"cmd":"stop"}"#, &c, &q).unwrap();
        assert!(c.stop_requested());
        assert_eq!(
            apply(r#"{"cmd":"estop","sent_at_ms":12.5}"#, &c, &q),
            Ok(Applied::EStop {
                sent_at_ms: Some(12.5)
            })
        );
        assert!(c.estop_requested());
    }

    #[test]
    fn bad_values_are_refused_and_change_nothing() {
        let (c, q) = setup();
        for bad in [
            r#"{"cmd":"accent","value":9}"#,
            r#"{"cmd":"accent","value":"loud"}"#,
            r#"{"cmd":"energy","value":2}"#,
            r#"{"cmd":"genre","value":"polka"}"#,
            r#"{"cmd":"track","value":3}"#,
            r#"{"cmd":"track","value":"/etc/passwd"}"#,
            r#"{"cmd":"track","value":1.5}"#,
            r#"{"cmd":"reboot"}"#,
            "garbage",
        ] {
            let e = apply(bad, &c, &q).unwrap_err();
            assert!(!e.contains('\n'), "{e}");
        }
        assert_eq!(c.accent(), Accent::DEFAULT);
        assert_eq!(c.energy(), 1.0);
        assert_eq!(q.chosen(), 0);
        assert!(!c.estop_requested());
        // A broken message that names the e-stop still stops the rig.
        assert!(apply(r#"{"cmd":"estop""#, &c, &q).is_ok());
        assert!(c.estop_requested());
    }
}
