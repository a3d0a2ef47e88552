//! The Protocol 2.0 transactions a Dynamixel bus needs, behind one small trait, so the
//! same [`crate::bus::dynamixel::DxlBus`] logic (unit conversion, limits, health) runs
//! over a real serial port (`dynamixel2`) and over the in-process simulator.

use crate::bus::FoundServo;

/// Why one transaction (or one servo's part of it) failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkError {
    /// No status packet within the timeout.
    Timeout,
    /// A status packet arrived with a bad CRC or broken framing.
    Crc,
    /// The servo answered with a non-zero error field (low 7 bits; see `status_error`).
    Status(u8),
    /// The port is gone (unplugged, closed).
    Disconnected(String),
    /// Anything else the transport reports.
    Other(String),
}

impl std::fmt::Display for LinkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkError::Timeout => write!(f, "no answer (timeout)"),
            LinkError::Crc => write!(f, "corrupted status packet (CRC)"),
            LinkError::Status(e) => write!(f, "servo error 0x{e:02X}"),
            LinkError::Disconnected(m) => write!(f, "disconnected: {m}"),
            LinkError::Other(m) => write!(f, "{m}"),
        }
    }
}

/// A status packet's useful part.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StatusReply {
    /// Who answered.
    pub id: u8,
    /// The alert bit: the servo has a hardware error latched (read item 70).
    pub alert: bool,
    /// Parameters after the error field.
    pub data: Vec<u8>,
}

/// The transactions [`crate::bus::dynamixel::DxlBus`] uses.
pub trait DxlLink: Send {
    /// Ping one id: model number and firmware version.
    fn ping(&mut self, id: u8) -> Result<(u16, u8), LinkError>;
    /// Broadcast ping: everything that answers.
    fn scan(&mut self) -> Result<Vec<FoundServo>, LinkError>;
    /// Read `len` bytes at `address` from one servo.
    fn read(&mut self, id: u8, address: u16, len: u16) -> Result<StatusReply, LinkError>;
    /// Write bytes at `address` on one servo and wait for its status.
    fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<StatusReply, LinkError>;
    /// Sync write: `entries` is `id, data[len]` repeated (no status comes back).
    fn sync_write(&mut self, address: u16, len: u16, entries: &[u8]) -> Result<(), LinkError>;
    /// Sync read of `len` bytes at `address` from `ids`; `on_reply(index into ids, result)`
    /// is called once per id. `Err` only when the instruction itself could not be sent.
    fn sync_read(
        &mut self,
        address: u16,
        len: u16,
        ids: &[u8],
        on_reply: &mut dyn FnMut(usize, Result<StatusReply, LinkError>),
    ) -> Result<(), LinkError>;
    /// Reboot one servo (waits for its status).
    fn reboot(&mut self, id: u8) -> Result<(), LinkError>;
    /// Re-opens the port after it went away.
    fn reopen(&mut self) -> Result<(), LinkError>;
    /// The port, for messages.
    fn port_name(&self) -> String;
}
