//! Servo wire protocols, for both ends of the wire: Dynamixel Protocol 2.0 framing
//! (packets, CRC-16, byte stuffing, a resyncing stream parser) and the Pololu Maestro and
//! Lynxmotion SSC-32 frame encoders ([`frames`]).
//!
//! The spec is the ROBOTIS e-manual, "DYNAMIXEL Protocol 2.0"
//! (<https://emanual.robotis.com/docs/en/dxl/protocol2/>). A packet is
//! `FF FF FD 00 | id | length (u16 LE) | instruction | parameters… | CRC-16 (u16 LE)`, where
//! `length` counts the (stuffed) instruction, parameters and CRC, and the CRC covers every
//! byte from the header to the last parameter. A status packet is the same frame with
//! instruction `0x55` whose first parameter is the error field.
//!
//! The `dynamixel2` crate covers the host side only; the simulated servos need the device
//! side too, so the framing lives here. The crate is `#![no_std]` and uses `core` and
//! `heapless` only (no heap): it compiles unchanged for a microcontroller acting as a
//! servo or a bus bridge, and CI builds it without `std` on every run.

#![no_std]
#![warn(missing_docs)]

#[cfg(test)]
extern crate std;

pub mod crc;
pub mod frames;
pub mod packet;
pub mod stuffing;
pub mod xseries;

/// The four bytes every Protocol 2.0 packet starts with (`FF FF FD` + reserved `00`).
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];

/// The broadcast id: every servo executes the instruction; only ping/sync/bulk reads answer.
pub const BROADCAST_ID: u8 = 0xFE;

/// Highest id a servo may have.
pub const MAX_SERVO_ID: u8 = 252;

/// Instruction codes (e-manual, "Instruction" table).
pub mod instruction {
    /// Ask a servo for its model number and firmware version.
    pub const PING: u8 = 0x01;
    /// Read `length` bytes from `address`.
    pub const READ: u8 = 0x02;
    /// Write bytes at `address`.
    pub const WRITE: u8 = 0x03;
    /// Register a write, executed later by [`ACTION`].
    pub const REG_WRITE: u8 = 0x04;
    /// Execute a registered write.
    pub const ACTION: u8 = 0x05;
    /// Reset the control table to factory defaults.
    pub const FACTORY_RESET: u8 = 0x06;
    /// Restart the servo.
    pub const REBOOT: u8 = 0x08;
    /// Clear the multi-turn position or errors.
    pub const CLEAR: u8 = 0x10;
    /// The status packet a servo answers with.
    pub const STATUS: u8 = 0x55;
    /// Read the same item from many servos.
    pub const SYNC_READ: u8 = 0x82;
    /// Write the same item on many servos.
    pub const SYNC_WRITE: u8 = 0x83;
    /// Read different items from many servos.
    pub const BULK_READ: u8 = 0x92;
    /// Write different items on many servos.
    pub const BULK_WRITE: u8 = 0x93;
}

/// Values of the status packet's error field (low 7 bits) and its alert bit.
pub mod status_error {
    /// Failed to process the instruction packet.
    pub const RESULT_FAIL: u8 = 0x01;
    /// Undefined instruction, or Action without a Reg Write.
    pub const INSTRUCTION: u8 = 0x02;
    /// The CRC of the instruction packet does not match.
    pub const CRC: u8 = 0x03;
    /// The value is outside the item's range.
    pub const DATA_RANGE: u8 = 0x04;
    /// The data is shorter than the item.
    pub const DATA_LENGTH: u8 = 0x05;
    /// The value is outside a limit set in the control table (e.g. min/max position limit).
    pub const DATA_LIMIT: u8 = 0x06;
    /// Write to a read-only item, to EEPROM while torque is on, or to an undefined address.
    pub const ACCESS: u8 = 0x07;
    /// Set when the servo has a hardware error (see Hardware Error Status, item 70).
    pub const ALERT: u8 = 0x80;
}

/// Serial wire time of `bytes` bytes at `baud` (1 start + 8 data + 1 stop bit per byte).
pub fn wire_time_s(bytes: usize, baud: u32) -> f64 {
    if baud == 0 {
        return 0.0;
    }
    (bytes as f64 * 10.0) / baud as f64
}
