//! Servo buses: one trait, several wire protocols, and a simulated rig.
//!
//! A [`ServoBus`] is bound to a rig: it is given the rig's servos in order, speaks in
//! degrees of the rig's joint space, and converts to each servo's wire units (Dynamixel
//! ticks, PWM microseconds) itself. Everything above it (the output loop, the CLI) is
//! protocol-agnostic.
//!
//! - [`protocol`]: Dynamixel Protocol 2.0 framing (CRC, stuffing, packets, streaming
//!   parser) and [`frames`]: Maestro/SSC-32 frames — `core` + `heapless` only.
//! - [`dynamixel`]: [`dynamixel::DxlBus`], the Dynamixel [`ServoBus`] over any
//!   [`link::DxlLink`]; [`dynamixel::Dxl2Link`] is the serial link (`dynamixel2`).
//! - [`sim`]: emulated XL430-W250s (control table, dynamics, device, faults, PTY server);
//!   [`sim_bus::SimBus`] drives them in-process through real packet bytes.
//! - [`physics`]: the rig in a rigid-body engine behind the simulated bus
//!   (`--bus physics`): floor, gravity, torque-limited servos, falls.
//! - [`pwm`]: Pololu Maestro and Lynxmotion SSC-32 over `serialport`.
//! - [`spec`]: `--bus` strings ([`BusSpec::parse`]) and [`open_bus`].

use std::fmt;

/// Why a bus operation failed as a whole (per-servo trouble goes into [`ServoHealth`]).
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The bus spec string could not be understood.
    #[error("bad bus spec `{spec}`: {reason}")]
    BadSpec {
        /// The spec as given.
        spec: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The serial port could not be opened or used.
    #[error("serial port {port}: {message}")]
    Port {
        /// Port path.
        port: String,
        /// What the OS or driver said.
        message: String,
    },
    /// The port went away (unplugged); the caller may try [`ServoBus::reconnect`].
    #[error("serial port {port} disconnected")]
    Disconnected {
        /// Port path.
        port: String,
    },
    /// A servo the rig needs is not on the bus.
    #[error("servo `{name}` (id {id}) does not answer on {bus}")]
    MissingServo {
        /// Servo name from the rig file.
        name: String,
        /// Bus id.
        id: u8,
        /// The bus, as a spec string.
        bus: String,
    },
    /// Any other protocol-level failure.
    #[error("{0}")]
    Protocol(String),
}

/// Per-servo counters and the last hardware error the servo reported.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ServoHealth {
    /// Status packets that never came.
    pub timeouts: u64,
    /// Status packets with a bad CRC or malformed framing.
    pub crc_errors: u64,
    /// Last non-zero hardware error status (Dynamixel item 70), 0 if none.
    pub hardware_error: u8,
    /// Status packets whose error field was non-zero (e.g. data-limit error).
    pub status_errors: u64,
    /// Whether the servo answered the last transaction it was part of.
    pub responding: bool,
}

/// A servo found by [`ServoBus::scan`].
#[derive(Debug, Clone, PartialEq)]
pub struct FoundServo {
    /// Bus id (Dynamixel id, or PWM channel).
    pub id: u8,
    /// Model number (Dynamixel) or 0 when the protocol cannot tell.
    pub model_number: u16,
    /// Firmware version, when the protocol reports one.
    pub firmware: Option<u8>,
}

impl fmt::Display for FoundServo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "id {:3}  model {:5}", self.id, self.model_number)?;
        if let Some(fw) = self.firmware {
            write!(f, "  firmware {fw}")?;
        }
        Ok(())
    }
}

/// A rig's servos on one bus, addressed by their index in the rig file.
///
/// Angles are degrees in the rig's joint space (0 = the rig's zero pose); the bus applies
/// each servo's offset, direction and unit conversion.
pub trait ServoBus: Send {
    /// Sends one goal position per rig servo, in one transaction where the protocol allows.
    fn write_positions_deg(&mut self, targets_deg: &[f32]) -> Result<(), BusError>;
    /// Reads present positions into `out` (one per rig servo); servos that did not answer
    /// get `f32::NAN` and have their health updated. Hobby PWM controllers cannot read back
    /// and report the last commanded positions.
    fn read_positions_deg(&mut self, out: &mut [f32]) -> Result<(), BusError>;
    /// Torque on or off for every rig servo.
    fn set_torque(&mut self, on: bool) -> Result<(), BusError>;
    /// Torque off for every rig servo in the fewest bytes the protocol allows, without
    /// waiting for answers: the e-stop's first write (the output loop confirms it with
    /// [`ServoBus::set_torque`] after). Default: `set_torque(false)`.
    fn torque_off_now(&mut self) -> Result<(), BusError> {
        self.set_torque(false)
    }
    /// Servos that answer a ping, across the whole id range.
    fn scan(&mut self) -> Result<Vec<FoundServo>, BusError>;
    /// Health per rig servo, in rig order.
    fn health(&self) -> &[ServoHealth];
    /// Re-opens a port that went away; `Ok` once the bus answers again.
    fn reconnect(&mut self) -> Result<(), BusError>;
    /// Reboots one faulted servo (by rig index) where the protocol supports it.
    fn reboot(&mut self, _servo_index: usize) -> Result<(), BusError> {
        Err(BusError::Protocol("this bus cannot reboot servos".into()))
    }
    /// Names of the extra telemetry columns this bus reports (the physics rig: trunk
    /// tilt, base height, …); none by default.
    fn extra_telemetry_columns(&self) -> &'static [&'static str] {
        &[]
    }
    /// The present values of those columns, in order (allocation-free).
    fn extra_telemetry(&self, _out: &mut [f32]) {}
    /// The physics rig's account of the run (whether and when it fell), for a bus with
    /// one behind it.
    fn physics_summary(&self) -> Option<sim::PhysicsSummary> {
        None
    }
    /// The rig's gyro, read now: the base link's angular velocity (rad/s, base frame);
    /// `Ok(None)` for a bus without one (the default).
    fn read_gyro_rad_s(&mut self) -> Result<Option<glam::Vec3>, BusError> {
        Ok(None)
    }
    /// A human-readable description (the spec string).
    fn describe(&self) -> String;
}

pub mod dynamixel;
pub mod link;
pub mod physics;
pub mod pwm;
pub mod sim;
pub mod sim_bus;
pub mod spec;

pub use sim_bus::{SimBus, SimBusOptions};
pub use spec::{open_bus, BusSpec};
