//! Control table addresses of ROBOTIS X-series servos (XL430-W250 and kin), protocol 2.0
//! (e-manual, "Control Table"): what the host writes and reads, and what a simulated servo
//! answers to.

/// Model Number (2 B, R).
pub const MODEL_NUMBER: u16 = 0;
/// Firmware Version (1 B, R).
pub const FIRMWARE_VERSION: u16 = 6;
/// ID (1 B, EEPROM).
pub const ID: u16 = 7;
/// Baud Rate (1 B, EEPROM).
pub const BAUD_RATE: u16 = 8;
/// Return Delay Time (1 B, EEPROM; units of 2 µs).
pub const RETURN_DELAY_TIME: u16 = 9;
/// Operating Mode (1 B, EEPROM).
pub const OPERATING_MODE: u16 = 11;
/// Velocity Limit (4 B, EEPROM; 0.229 rpm).
pub const VELOCITY_LIMIT: u16 = 44;
/// Max Position Limit (4 B, EEPROM).
pub const MAX_POSITION_LIMIT: u16 = 48;
/// Min Position Limit (4 B, EEPROM).
pub const MIN_POSITION_LIMIT: u16 = 52;
/// Torque Enable (1 B, RAM).
pub const TORQUE_ENABLE: u16 = 64;
/// LED (1 B, RAM).
pub const LED: u16 = 65;
/// Status Return Level (1 B, RAM).
pub const STATUS_RETURN_LEVEL: u16 = 68;
/// Registered Instruction (1 B, R).
pub const REGISTERED_INSTRUCTION: u16 = 69;
/// Hardware Error Status (1 B, R).
pub const HARDWARE_ERROR_STATUS: u16 = 70;
/// Profile Acceleration (4 B, RAM; 214.577 rev/min²).
pub const PROFILE_ACCELERATION: u16 = 108;
/// Profile Velocity (4 B, RAM; 0.229 rpm).
pub const PROFILE_VELOCITY: u16 = 112;
/// Goal Position (4 B, RAM).
pub const GOAL_POSITION: u16 = 116;
/// Realtime Tick (2 B, R; ms).
pub const REALTIME_TICK: u16 = 120;
/// Moving (1 B, R).
pub const MOVING: u16 = 122;
/// Moving Status (1 B, R).
pub const MOVING_STATUS: u16 = 123;
/// Present Load (2 B, R; 0.1 %).
pub const PRESENT_LOAD: u16 = 126;
/// Present Velocity (4 B, R; 0.229 rpm).
pub const PRESENT_VELOCITY: u16 = 128;
/// Present Position (4 B, R).
pub const PRESENT_POSITION: u16 = 132;
/// Present Input Voltage (2 B, R; 0.1 V).
pub const PRESENT_INPUT_VOLTAGE: u16 = 144;
/// Present Temperature (1 B, R; °C).
pub const PRESENT_TEMPERATURE: u16 = 146;
