//! Bus specs on the command line and opening the bus they name.
//!
//! | spec | bus |
//! |---|---|
//! | `dxl:/dev/ttyUSB0[@BAUD]` | Dynamixel Protocol 2.0 (default 57600, the XL430's factory rate) |
//! | `sim[@BAUD][+FAULTS]` | in-process simulated XL430s, one per rig servo (default 1000000) |
//! | `physics[@BAUD][+FAULTS]` | the same simulated bus with the rig in a rigid-body engine behind it (floor, gravity, falls; see [`crate::bus::physics`]) |
//! | `sim:PATH[@BAUD]` | a Dynamixel client to a standalone `mathdance sim-bus --link PATH` |
//! | `maestro:/dev/ttyACM0[@BAUD]` | Pololu Maestro, compact protocol (default 115200) |
//! | `ssc32:/dev/ttyUSB0[@BAUD]` | Lynxmotion SSC-32 (default 115200) |
//!
//! `FAULTS` is a fault spec (see [`crate::bus::sim::faults`]), e.g.
//! `sim@1000000+drop=0.01,dead=7`.

use crate::bus::dynamixel::{Dxl2Link, DxlBus};
use crate::bus::physics::{physics_bus, PhysicsOptions};
use crate::bus::pwm::PwmBus;
use crate::bus::sim::FaultSpec;
use crate::bus::sim_bus::{sim_rig, SimBus, SimBusOptions};
use crate::bus::{BusError, ServoBus};
use crate::clock::Clock;
use retarget::rig::{PwmKind, Rig};
use std::fmt;
use std::path::PathBuf;
use std::sync::Arc;

/// A parsed bus spec.
#[derive(Debug, Clone, PartialEq)]
pub enum BusSpec {
    /// Real Dynamixel servos on a serial port.
    Dynamixel {
        /// Serial port.
        port: PathBuf,
        /// Baud rate.
        baud: u32,
    },
    /// In-process simulated servos.
    Sim {
        /// Simulated baud rate (wire time).
        baud: u32,
        /// Faults to inject.
        faults: FaultSpec,
    },
    /// In-process simulated servos moved by the physics-simulated rig.
    Physics {
        /// Simulated baud rate (wire time).
        baud: u32,
        /// Faults to inject.
        faults: FaultSpec,
    },
    /// A standalone simulated bus on a PTY link.
    SimLink {
        /// The link path `sim-bus` created.
        port: PathBuf,
        /// Baud rate.
        baud: u32,
    },
    /// A Pololu Maestro.
    Maestro {
        /// Serial port.
        port: PathBuf,
        /// Baud rate.
        baud: u32,
    },
    /// A Lynxmotion SSC-32.
    Ssc32 {
        /// Serial port.
        port: PathBuf,
        /// Baud rate.
        baud: u32,
    },
}

const SCHEMES: &str =
    "dxl:PORT[@BAUD], sim[@BAUD][+FAULTS], physics[@BAUD][+FAULTS], sim:PATH[@BAUD], maestro:PORT[@BAUD], ssc32:PORT[@BAUD]";

fn parse_baud(spec: &str, text: &str) -> Result<u32, BusError> {
    let bad = |reason: String| BusError::BadSpec {
        spec: spec.into(),
        reason,
    };
    let b: u32 = text
        .parse()
        .map_err(|_| bad(format!("baud rate `{text}` is not a number")))?;
    if !(300..=10_500_000).contains(&b) {
        return Err(bad(format!("baud rate {b} is outside 300..=10500000")));
    }
    Ok(b)
}

/// Splits `PATH[@BAUD]`.
fn path_and_baud(
    spec: &str,
    rest: &str,
    default_baud: u32,
    example: &str,
) -> Result<(PathBuf, u32), BusError> {
    let (path, baud) = match rest.rsplit_once('@') {
        Some((p, b)) => (p, parse_baud(spec, b)?),
        None => (rest, default_baud),
    };
    if path.is_empty() {
        return Err(BusError::BadSpec {
            spec: spec.into(),
            reason: format!("missing serial port path (e.g. `{example}`)"),
        });
    }
    Ok((PathBuf::from(path), baud))
}

impl BusSpec {
    /// Parses a spec string (see the module docs for the forms).
    pub fn parse(spec: &str) -> Result<Self, BusError> {
        let s = spec.trim();
        let bad = |reason: String| BusError::BadSpec {
            spec: spec.into(),
            reason,
        };
        if s.is_empty() {
            return Err(bad(format!("empty; expected one of {SCHEMES}")));
        }
        let (scheme, rest) = match s.split_once(':') {
            Some((a, b)) => (a, Some(b)),
            None => {
                let end = s.find(['@', '+']).unwrap_or(s.len());
                (&s[..end], None)
            }
        };
        match (scheme, rest) {
            ("sim" | "physics", None) => {
                let tail = &s[scheme.len()..];
                let (baud_part, fault_part) = match tail.split_once('+') {
                    Some((b, f)) => (b, Some(f)),
                    None => (tail, None),
                };
                let baud = match baud_part.strip_prefix('@') {
                    Some(b) => parse_baud(spec, b)?,
                    None if baud_part.is_empty() => 1_000_000,
                    None => return Err(bad(format!("unexpected `{baud_part}` after `{scheme}`"))),
                };
                let faults = match fault_part {
                    Some(f) => FaultSpec::parse(f).map_err(|e| bad(e.to_string()))?,
                    None => FaultSpec::none(),
                };
                Ok(if scheme == "physics" {
                    BusSpec::Physics { baud, faults }
                } else {
                    BusSpec::Sim { baud, faults }
                })
            }
            ("sim", Some(rest)) => {
                let (port, baud) = path_and_baud(spec, rest, 1_000_000, "sim:/tmp/mathdance-bus")?;
                Ok(BusSpec::SimLink { port, baud })
            }
            ("dxl" | "dynamixel", Some(rest)) => {
                let (port, baud) = path_and_baud(spec, rest, 57_600, "dxl:/dev/ttyUSB0@1000000")?;
                Ok(BusSpec::Dynamixel { port, baud })
            }
            ("maestro", Some(rest)) => {
                let (port, baud) = path_and_baud(spec, rest, 115_200, "maestro:/dev/ttyACM0")?;
                Ok(BusSpec::Maestro { port, baud })
            }
            ("ssc32", Some(rest)) => {
                let (port, baud) = path_and_baud(spec, rest, 115_200, "ssc32:/dev/ttyUSB0@115200")?;
                Ok(BusSpec::Ssc32 { port, baud })
            }
            ("dxl" | "dynamixel" | "maestro" | "ssc32", None) => Err(bad(format!(
                "missing serial port path (e.g. `{scheme}:/dev/ttyUSB0`)"
            ))),
            (other, _) => Err(bad(format!(
                "unknown bus `{other}`; expected one of {SCHEMES}"
            ))),
        }
    }
}

impl fmt::Display for BusSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BusSpec::Dynamixel { port, baud } => write!(f, "dxl:{}@{baud}", port.display()),
            BusSpec::Sim { baud, faults } => {
                write!(f, "sim@{baud}")?;
                if !faults.is_empty() {
                    write!(f, "+{faults}")?;
                }
                Ok(())
            }
            BusSpec::Physics { baud, faults } => {
                write!(f, "physics@{baud}")?;
                if !faults.is_empty() {
                    write!(f, "+{faults}")?;
                }
                Ok(())
            }
            BusSpec::SimLink { port, baud } => write!(f, "sim:{}@{baud}", port.display()),
            BusSpec::Maestro { port, baud } => write!(f, "maestro:{}@{baud}", port.display()),
            BusSpec::Ssc32 { port, baud } => write!(f, "ssc32:{}@{baud}", port.display()),
        }
    }
}

/// Opens the bus `spec` names and binds `rig` to it. Every rig servo must be reachable
/// (Dynamixel: answer a ping), or this fails with [`BusError::MissingServo`].
pub fn open_bus(
    spec: &BusSpec,
    rig: &Rig,
    clock: Arc<dyn Clock>,
) -> Result<Box<dyn ServoBus>, BusError> {
    let text = spec.to_string();
    Ok(match spec {
        BusSpec::Dynamixel { port, baud } => {
            Box::new(DxlBus::open(Dxl2Link::open(port, *baud)?, rig, &text)?)
        }
        // A standalone sim-bus stands in XL430 twins for PWM servos, as `sim` does.
        BusSpec::SimLink { port, baud } => Box::new(DxlBus::open(
            Dxl2Link::open(port, *baud)?,
            &sim_rig(rig),
            &text,
        )?),
        BusSpec::Sim { baud, faults } => Box::new(SimBus::new(
            rig,
            clock,
            SimBusOptions {
                baud: Some(*baud),
                faults: faults.clone(),
                timing: true,
                return_delay_us: 500,
            },
        )?),
        BusSpec::Physics { baud, faults } => Box::new(physics_bus(
            rig,
            clock,
            PhysicsOptions::default(),
            SimBusOptions {
                baud: Some(*baud),
                faults: faults.clone(),
                timing: true,
                return_delay_us: 500,
            },
        )?),
        BusSpec::Maestro { port, baud } => {
            Box::new(PwmBus::open(PwmKind::Maestro, port, *baud, rig, &text)?)
        }
        BusSpec::Ssc32 { port, baud } => {
            Box::new(PwmBus::open(PwmKind::Ssc32, port, *baud, rig, &text)?)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_parses() {
        assert_eq!(
            BusSpec::parse("dxl:/dev/ttyUSB0@1000000").unwrap(),
            BusSpec::Dynamixel {
                port: "/dev/ttyUSB0".into(),
                baud: 1_000_000
            }
        );
        assert_eq!(
            BusSpec::parse("dxl:/dev/ttyUSB0").unwrap(),
            BusSpec::Dynamixel {
                port: "/dev/ttyUSB0".into(),
                baud: 57_600
            }
        );
        assert_eq!(
            BusSpec::parse("sim").unwrap(),
            BusSpec::Sim {
                baud: 1_000_000,
                faults: FaultSpec::none()
            }
        );
        let BusSpec::Sim { baud, faults } = BusSpec::parse("sim@57600+drop=0.5,dead=3").unwrap()
        else {
            panic!("not sim")
        };
        assert_eq!(
            (baud, faults.drop, faults.dead.clone()),
            (57_600, 0.5, vec![(3, 0.0)])
        );
        assert_eq!(
            BusSpec::parse("sim:/tmp/bus").unwrap(),
            BusSpec::SimLink {
                port: "/tmp/bus".into(),
                baud: 1_000_000
            }
        );
        assert_eq!(
            BusSpec::parse("maestro:/dev/ttyACM0").unwrap(),
            BusSpec::Maestro {
                port: "/dev/ttyACM0".into(),
                baud: 115_200
            }
        );
        assert_eq!(
            BusSpec::parse("ssc32:/dev/ttyUSB0@9600").unwrap(),
            BusSpec::Ssc32 {
                port: "/dev/ttyUSB0".into(),
                baud: 9600
            }
        );
        assert_eq!(
            BusSpec::parse("physics").unwrap(),
            BusSpec::Physics {
                baud: 1_000_000,
                faults: FaultSpec::none()
            }
        );
        assert!(matches!(
            BusSpec::parse("physics@57600+drop=0.1").unwrap(),
            BusSpec::Physics { baud: 57_600, .. }
        ));
        for s in [
            "dxl:/dev/ttyUSB0@1000000",
            "sim@1000000",
            "physics@1000000",
            "maestro:/dev/ttyACM0@115200",
        ] {
            assert_eq!(BusSpec::parse(s).unwrap().to_string(), s);
        }
    }

    #[test]
    fn bad_specs_say_what_is_wrong() {
        let msg = |s: &str| BusSpec::parse(s).unwrap_err().to_string();
        assert!(
            msg("can:/dev/x").contains("unknown bus `can`"),
            "{}",
            msg("can:/dev/x")
        );
        assert!(msg("dxl:/dev/ttyUSB0@fast").contains("baud rate `fast` is not a number"));
        assert!(msg("dxl:/dev/ttyUSB0@0").contains("outside"));
        assert!(msg("dxl").contains("missing serial port path"));
        assert!(msg("dxl:@1000000").contains("missing serial port path"));
        assert!(msg("maestro:").contains("missing serial port path"));
        assert!(msg("sim+explode=1").contains("unknown fault `explode`"));
        assert!(msg("simx").contains("unknown bus `simx`"));
        assert!(msg("physicsx").contains("unknown bus `physicsx`"));
        assert!(msg("physics@x").contains("baud rate `x` is not a number"));
        assert!(msg("").contains("empty"));
        assert!(msg("dxl:/dev/x@1").starts_with("bad bus spec `dxl:/dev/x@1`"));
    }
}
