//! The XL430-W250 control table (model number 1060) as a typed table: each item's address,
//! size, memory area, access and default, following the ROBOTIS e-manual page
//! "XL430-W250" (firmware 46). Only the items the simulator gives meaning to are listed;
//! an address outside every item is undefined and answers with an access error.

/// Model number the simulated servo reports on ping.
pub const MODEL_NUMBER: u16 = 1060;
/// Firmware version the simulated servo reports on ping.
pub const FIRMWARE_VERSION: u8 = 46;
/// Bytes in the table (addresses 0..=146).
pub const TABLE_LEN: usize = 147;
/// Encoder ticks per revolution.
pub const TICKS_PER_REV: u32 = 4096;

/// Which memory an item lives in: EEPROM items survive reboots and need torque off to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Area {
    /// Non-volatile; writable only while torque is off.
    Eeprom,
    /// Volatile; reset to defaults by a reboot.
    Ram,
}

/// Read-only or read-write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// The servo writes it; a host write is an access error.
    ReadOnly,
    /// The host may write it.
    ReadWrite,
}

/// One control table item.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Item {
    /// Name as in the e-manual.
    pub name: &'static str,
    /// Start address.
    pub address: u16,
    /// Size in bytes (1, 2 or 4, little-endian).
    pub size: u16,
    /// EEPROM or RAM.
    pub area: Area,
    /// Read-only or read-write.
    pub access: Access,
    /// Value after a factory reset (RAM items: after every reboot).
    pub default: i64,
    /// Smallest value a write may carry (data range error below it).
    pub min: i64,
    /// Largest value a write may carry (data range error above it).
    pub max: i64,
}

#[allow(clippy::too_many_arguments)] // one row of the manual's table
const fn item(
    name: &'static str,
    address: u16,
    size: u16,
    area: Area,
    access: Access,
    default: i64,
    min: i64,
    max: i64,
) -> Item {
    Item {
        name,
        address,
        size,
        area,
        access,
        default,
        min,
        max,
    }
}

use Access::{ReadOnly as R, ReadWrite as RW};
use Area::{Eeprom as E, Ram as M};

/// Item addresses the simulator and the buses refer to by name (the X-series table).
pub use servo_protocol::xseries as addr;

/// Hardware Error Status bits (item 70).
pub mod hardware_error {
    /// Input voltage out of range.
    pub const INPUT_VOLTAGE: u8 = 0x01;
    /// Internal temperature too high.
    pub const OVERHEATING: u8 = 0x04;
    /// Encoder malfunction.
    pub const ENCODER: u8 = 0x08;
    /// Electrical shock or short.
    pub const ELECTRICAL_SHOCK: u8 = 0x10;
    /// Persistent load beyond the servo's maximum.
    pub const OVERLOAD: u8 = 0x20;
}

/// One velocity unit (Profile/Present Velocity) in ticks per second: 0.229 rpm.
pub const VELOCITY_UNIT_TICKS_S: f64 = 0.229 / 60.0 * TICKS_PER_REV as f64;
/// One acceleration unit (Profile Acceleration) in ticks per second²: 214.577 rev/min².
pub const ACCELERATION_UNIT_TICKS_S2: f64 = 214.577 / 3600.0 * TICKS_PER_REV as f64;

/// The items of the XL430-W250, in address order.
pub const ITEMS: &[Item] = &[
    item("Model Number", 0, 2, E, R, MODEL_NUMBER as i64, 0, 65535),
    item("Model Information", 2, 4, E, R, 0, 0, u32::MAX as i64),
    item(
        "Firmware Version",
        6,
        1,
        E,
        R,
        FIRMWARE_VERSION as i64,
        0,
        255,
    ),
    item("ID", 7, 1, E, RW, 1, 0, 252),
    item("Baud Rate", 8, 1, E, RW, 1, 0, 7),
    item("Return Delay Time", 9, 1, E, RW, 250, 0, 254),
    item("Drive Mode", 10, 1, E, RW, 0, 0, 13),
    item("Operating Mode", 11, 1, E, RW, 3, 1, 16),
    item("Secondary ID", 12, 1, E, RW, 255, 0, 255),
    item("Protocol Type", 13, 1, E, RW, 2, 1, 2),
    item("Homing Offset", 20, 4, E, RW, 0, -1_044_479, 1_044_479),
    item("Moving Threshold", 24, 4, E, RW, 10, 0, 1023),
    item("Temperature Limit", 31, 1, E, RW, 72, 0, 100),
    item("Max Voltage Limit", 32, 2, E, RW, 140, 60, 140),
    item("Min Voltage Limit", 34, 2, E, RW, 60, 60, 140),
    item("PWM Limit", 36, 2, E, RW, 885, 0, 885),
    item("Velocity Limit", 44, 4, E, RW, 265, 0, 1023),
    item("Max Position Limit", 48, 4, E, RW, 4095, 0, 4095),
    item("Min Position Limit", 52, 4, E, RW, 0, 0, 4095),
    item("Shutdown", 63, 1, E, RW, 52, 0, 255),
    item("Torque Enable", 64, 1, M, RW, 0, 0, 1),
    item("LED", 65, 1, M, RW, 0, 0, 1),
    item("Status Return Level", 68, 1, M, RW, 2, 0, 2),
    item("Registered Instruction", 69, 1, M, R, 0, 0, 1),
    item("Hardware Error Status", 70, 1, M, R, 0, 0, 255),
    item("Velocity I Gain", 76, 2, M, RW, 1000, 0, 16383),
    item("Velocity P Gain", 78, 2, M, RW, 100, 0, 16383),
    item("Position D Gain", 80, 2, M, RW, 4000, 0, 16383),
    item("Position I Gain", 82, 2, M, RW, 0, 0, 16383),
    item("Position P Gain", 84, 2, M, RW, 640, 0, 16383),
    item("Feedforward 2nd Gain", 88, 2, M, RW, 0, 0, 16383),
    item("Feedforward 1st Gain", 90, 2, M, RW, 0, 0, 16383),
    item("Bus Watchdog", 98, 1, M, RW, 0, 0, 127),
    item("Goal PWM", 100, 2, M, RW, 885, -885, 885),
    item("Goal Velocity", 104, 4, M, RW, 0, -1023, 1023),
    item("Profile Acceleration", 108, 4, M, RW, 0, 0, 32767),
    item("Profile Velocity", 112, 4, M, RW, 0, 0, 32767),
    item("Goal Position", 116, 4, M, RW, 2048, 0, 4095),
    item("Realtime Tick", 120, 2, M, R, 0, 0, 32767),
    item("Moving", 122, 1, M, R, 0, 0, 1),
    item("Moving Status", 123, 1, M, R, 0, 0, 255),
    item("Present PWM", 124, 2, M, R, 0, -885, 885),
    item("Present Load", 126, 2, M, R, 0, -1000, 1000),
    item(
        "Present Velocity",
        128,
        4,
        M,
        R,
        0,
        i32::MIN as i64,
        i32::MAX as i64,
    ),
    item(
        "Present Position",
        132,
        4,
        M,
        R,
        2048,
        i32::MIN as i64,
        i32::MAX as i64,
    ),
    item(
        "Velocity Trajectory",
        136,
        4,
        M,
        R,
        0,
        i32::MIN as i64,
        i32::MAX as i64,
    ),
    item(
        "Position Trajectory",
        140,
        4,
        M,
        R,
        0,
        i32::MIN as i64,
        i32::MAX as i64,
    ),
    item("Present Input Voltage", 144, 2, M, R, 120, 0, 200),
    item("Present Temperature", 146, 1, M, R, 28, 0, 100),
];

/// The item that starts exactly at `address`.
pub fn item_at(address: u16) -> Option<&'static Item> {
    ITEMS.iter().find(|i| i.address == address)
}

/// The item that contains byte `address`.
pub fn item_containing(address: u16) -> Option<&'static Item> {
    ITEMS
        .iter()
        .find(|i| address >= i.address && address < i.address + i.size)
}

/// The raw bytes of one servo's control table, with typed accessors.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControlTable {
    bytes: [u8; TABLE_LEN],
}

impl ControlTable {
    /// A table holding every item's default.
    pub fn factory() -> Self {
        let mut t = Self {
            bytes: [0; TABLE_LEN],
        };
        for it in ITEMS {
            t.set_raw(it, it.default);
        }
        t
    }

    /// Resets every RAM item to its default (what a reboot does).
    pub fn reset_ram(&mut self) {
        for it in ITEMS.iter().filter(|i| i.area == Area::Ram) {
            self.set_raw(it, it.default);
        }
    }

    /// The whole table.
    pub fn bytes(&self) -> &[u8; TABLE_LEN] {
        &self.bytes
    }

    /// Bytes `address .. address + len`, or `None` past the end of the table.
    pub fn read(&self, address: u16, len: u16) -> Option<&[u8]> {
        let start = address as usize;
        let end = start.checked_add(len as usize)?;
        self.bytes.get(start..end)
    }

    /// The value of an item (sign-extended for 2- and 4-byte items with negative range).
    pub fn get(&self, it: &Item) -> i64 {
        let a = it.address as usize;
        match it.size {
            1 => i64::from(self.bytes[a]),
            2 => {
                let v = u16::from_le_bytes([self.bytes[a], self.bytes[a + 1]]);
                if it.min < 0 {
                    i64::from(v as i16)
                } else {
                    i64::from(v)
                }
            }
            _ => {
                let v = u32::from_le_bytes([
                    self.bytes[a],
                    self.bytes[a + 1],
                    self.bytes[a + 2],
                    self.bytes[a + 3],
                ]);
                if it.min < 0 {
                    i64::from(v as i32)
                } else {
                    i64::from(v)
                }
            }
        }
    }

    /// The value of the item at `address` (0 if there is none).
    pub fn get_at(&self, address: u16) -> i64 {
        item_at(address).map(|it| self.get(it)).unwrap_or(0)
    }

    /// Stores a value into an item without any checks (the servo's own updates).
    pub fn set_raw(&mut self, it: &Item, value: i64) {
        let a = it.address as usize;
        let le = (value as u32).to_le_bytes();
        self.bytes[a..a + it.size as usize].copy_from_slice(&le[..it.size as usize]);
    }

    /// Stores a value into the item at `address` without checks.
    pub fn set_at(&mut self, address: u16, value: i64) {
        if let Some(it) = item_at(address) {
            self.set_raw(it, value);
        }
    }

    /// Decodes the value `data` holds for item `it` (little-endian, sign-extended).
    pub fn decode(it: &Item, data: &[u8]) -> i64 {
        let mut le = [0u8; 4];
        le[..data.len().min(4)].copy_from_slice(&data[..data.len().min(4)]);
        match (it.size, it.min < 0) {
            (1, _) => i64::from(le[0]),
            (2, false) => i64::from(u16::from_le_bytes([le[0], le[1]])),
            (2, true) => i64::from(i16::from_le_bytes([le[0], le[1]])),
            (_, false) => i64::from(u32::from_le_bytes(le)),
            (_, true) => i64::from(i32::from_le_bytes(le)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_are_sorted_disjoint_and_inside_the_table() {
        for w in ITEMS.windows(2) {
            assert!(
                w[0].address + w[0].size <= w[1].address,
                "{} overlaps",
                w[0].name
            );
        }
        let last = ITEMS.last().unwrap();
        assert_eq!((last.address + last.size) as usize, TABLE_LEN);
    }

    #[test]
    fn factory_table_holds_the_documented_defaults() {
        let t = ControlTable::factory();
        assert_eq!(
            t.read(addr::MODEL_NUMBER, 2).unwrap(),
            &1060u16.to_le_bytes()
        );
        assert_eq!(t.get_at(addr::RETURN_DELAY_TIME), 250);
        assert_eq!(t.get_at(addr::OPERATING_MODE), 3);
        assert_eq!(t.get_at(addr::MAX_POSITION_LIMIT), 4095);
        assert_eq!(t.get_at(addr::TORQUE_ENABLE), 0);
        assert_eq!(item_at(116).unwrap().name, "Goal Position");
        assert_eq!(item_containing(134).unwrap().name, "Present Position");
        assert!(item_containing(14).is_none());
    }

    #[test]
    fn signed_items_sign_extend() {
        let mut t = ControlTable::factory();
        let pv = item_at(addr::PRESENT_VELOCITY).unwrap();
        t.set_raw(pv, -5);
        assert_eq!(t.get(pv), -5);
        assert_eq!(ControlTable::decode(pv, &(-5i32).to_le_bytes()), -5);
    }
}
