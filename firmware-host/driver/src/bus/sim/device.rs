//! The simulated bus device: a chain of XL430-W250 servos that reads Protocol 2.0
//! instruction bytes and answers with status packet bytes, exactly as the servos on a real
//! RS-485/TTL bus would, including return delays, wire time and injected faults.
//!
//! The device is transport-agnostic: [`SimDevice::receive`] takes the bytes a host wrote
//! and returns [`Reply`]s with the time each one is complete on the wire. The PTY server
//! and the in-process [`crate::bus::sim_bus::SimBus`] both drive it.

use super::control_table::{self, addr, Access, Area, ControlTable, Item, TABLE_LEN};
use super::faults::{FaultRng, FaultSpec};
use super::plant::Plant;
use super::servo::{SimServo, SimServoConfig};
use crate::clock::Clock;
use retarget::rig::Imu;
use servo_protocol::packet::{encode_status, FrameError, Packet, PacketParser};
use servo_protocol::{instruction as ins, status_error as se, wire_time_s, BROADCAST_ID};
use std::sync::Arc;

/// Capacity of the device's receive buffer and of one packet (enough for a sync write to
/// all 253 ids).
pub const PACKET_CAP: usize = 2048;

/// Model number the simulated gyro board answers a ping with (that of the ROBOTIS OP3's
/// OpenCR sub-controller, a Protocol 2.0 board with a gyro on the trunk).
pub const IMU_MODEL_NUMBER: u16 = 0x7400;

/// A status packet the device sends.
#[derive(Debug, Clone, PartialEq)]
pub struct Reply {
    /// Seconds after the end of the instruction at which the last byte is on the wire.
    pub done_after_s: f64,
    /// The id that answers.
    pub id: u8,
    /// The status packet bytes (possibly corrupted by a fault).
    pub bytes: Vec<u8>,
}

/// Counters of what the device saw and did, faults included.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DeviceStats {
    /// Instruction packets received intact.
    pub instructions: u64,
    /// Instruction packets with a bad CRC or length.
    pub bad_instructions: u64,
    /// Status packets sent.
    pub statuses: u64,
    /// Status packets dropped by the `drop` fault.
    pub dropped: u64,
    /// Status packets corrupted by the `corrupt` fault.
    pub corrupted: u64,
    /// Transactions delayed by the `spike` fault.
    pub spikes: u64,
    /// Instructions a dead servo ignored.
    pub dead_ignored: u64,
    /// Bytes that arrived while the port was unplugged (lost).
    pub lost_while_unplugged: u64,
}

/// The device could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// Two servos share an id.
    #[error("two simulated servos share id {0}")]
    DuplicateId(u8),
    /// An id outside 0..=252.
    #[error("simulated servo id {0} is outside 0..=252")]
    BadId(u8),
    /// Position limits the XL430 cannot hold.
    #[error("simulated servo {id}: position limits {min}..{max} are outside 0..4095 or reversed")]
    BadLimits {
        /// Servo id.
        id: u8,
        /// Min Position Limit.
        min: i32,
        /// Max Position Limit.
        max: i32,
    },
}

/// The servos on one simulated bus.
pub struct SimDevice {
    servos: Vec<SimServo>,
    clock: Arc<dyn Clock>,
    start_s: f64,
    faults: FaultSpec,
    rng: FaultRng,
    parser: PacketParser<PACKET_CAP>,
    baud: Option<u32>,
    stats: DeviceStats,
    plant: Option<Box<dyn Plant>>,
    /// A gyro board on the bus (answers reads of its rates: the plant's, or a board at
    /// rest without one).
    imu: Option<Imu>,
}

impl std::fmt::Debug for SimDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimDevice")
            .field("servos", &self.servos.len())
            .field("faults", &self.faults.to_string())
            .field("baud", &self.baud)
            .field("stats", &self.stats)
            .finish()
    }
}

impl SimDevice {
    /// A bus with the given servos; fault times count from now on `clock`. `baud` adds the
    /// serial wire time of every byte (`None`: bytes are instantaneous).
    pub fn new(
        configs: &[SimServoConfig],
        faults: FaultSpec,
        clock: Arc<dyn Clock>,
        baud: Option<u32>,
    ) -> Result<Self, SimError> {
        let now = clock.now_s();
        let mut servos: Vec<SimServo> = Vec::with_capacity(configs.len());
        for c in configs {
            if c.id > servo_protocol::MAX_SERVO_ID {
                return Err(SimError::BadId(c.id));
            }
            if servos.iter().any(|s| s.id() == c.id) {
                return Err(SimError::DuplicateId(c.id));
            }
            if c.min_ticks < 0 || c.max_ticks > 4095 || c.min_ticks > c.max_ticks {
                return Err(SimError::BadLimits {
                    id: c.id,
                    min: c.min_ticks,
                    max: c.max_ticks,
                });
            }
            let mut s = SimServo::new(c, now);
            if let Some(&(_, at)) = faults.stall.iter().find(|(id, _)| *id == c.id) {
                s.set_stall(Some(at));
            }
            servos.push(s);
        }
        servos.sort_by_key(|s| s.id());
        Ok(Self {
            servos,
            clock,
            start_s: now,
            rng: FaultRng::new(faults.seed),
            faults,
            parser: PacketParser::new(),
            baud,
            stats: DeviceStats::default(),
            plant: None,
            imu: None,
        })
    }

    /// The servos, in id order.
    pub fn servos(&self) -> &[SimServo] {
        &self.servos
    }

    /// The servo with bus id `id`.
    pub fn servo(&self, id: u8) -> Option<&SimServo> {
        self.servos.iter().find(|s| s.id() == id)
    }

    /// Mutable access to one servo (tests use it to push a servo around).
    pub fn servo_mut(&mut self, id: u8) -> Option<&mut SimServo> {
        self.servos.iter_mut().find(|s| s.id() == id)
    }

    /// What the device has seen so far.
    pub fn stats(&self) -> &DeviceStats {
        &self.stats
    }

    /// The fault spec in force.
    pub fn faults(&self) -> &FaultSpec {
        &self.faults
    }

    /// The clock the servos move on.
    pub fn clock(&self) -> &Arc<dyn Clock> {
        &self.clock
    }

    /// The simulated baud rate, if wire time is modelled.
    pub fn baud(&self) -> Option<u32> {
        self.baud
    }

    /// Seconds since the device started.
    pub fn elapsed_s(&self) -> f64 {
        self.clock.now_s() - self.start_s
    }

    /// Whether the `unplug` fault has the port gone right now.
    pub fn unplugged(&self) -> bool {
        self.faults.is_unplugged(self.elapsed_s())
    }

    /// Advances every servo's dynamics to the clock's present: the plant's, when one is
    /// set, else each servo's own model.
    pub fn update(&mut self) {
        let now = self.clock.now_s();
        match &mut self.plant {
            Some(p) => p.advance(now, &mut self.servos),
            None => {
                for s in &mut self.servos {
                    s.update(now);
                }
            }
        }
    }

    /// Puts a physical model behind the servos (see [`Plant`]); it takes over their
    /// motion from the next update on.
    pub fn set_plant(&mut self, plant: Box<dyn Plant>) {
        self.plant = Some(plant);
        self.update();
    }

    /// Puts a gyro board on the bus at `imu.id` (or takes it off): it answers Read of its
    /// rate registers with the plant's base rotation rate.
    pub fn set_imu(&mut self, imu: Option<Imu>) {
        self.imu = imu;
    }

    /// The gyro board, if `id` is its and it is alive (a `dead` fault on its id silences
    /// it like a servo).
    fn imu_at(&self, id: u8) -> Option<Imu> {
        let imu = self.imu.filter(|m| m.id == id)?;
        let taken = self.servos.iter().any(|s| s.id() == id);
        (!taken && !self.faults.is_dead(id, self.elapsed_s())).then_some(imu)
    }

    /// Answers a Read addressed to the gyro board, if `id` is its: the rate registers
    /// hold the plant's base angular velocity, encoded as the rig file says.
    fn imu_read(&mut self, id: u8, params: &[u8], out: &mut Vec<(u8, Vec<u8>)>) -> bool {
        let Some(imu) = self.imu_at(id) else {
            return false;
        };
        let w = self
            .plant
            .as_ref()
            .and_then(|p| p.gyro_rad_s())
            .unwrap_or(glam::Vec3::ZERO);
        let mut regs = [0u8; 6];
        for (k, r) in imu.raw_from_rate(w).iter().enumerate() {
            regs[2 * k..2 * k + 2].copy_from_slice(&r.to_le_bytes());
        }
        let (err, data): (u8, &[u8]) = match read_args(params) {
            Some((a, n))
                if a >= imu.gyro_address
                    && u32::from(a) + u32::from(n) <= u32::from(imu.gyro_address) + 6 =>
            {
                let from = usize::from(a - imu.gyro_address);
                (0, &regs[from..from + usize::from(n)])
            }
            Some(_) => (se::ACCESS, &[]),
            None => (se::DATA_LENGTH, &[]),
        };
        imu_status(id, err, data, out);
        true
    }

    /// The plant behind the servos, if any.
    pub fn plant(&self) -> Option<&dyn Plant> {
        self.plant.as_deref()
    }

    /// Wire time of `n` bytes at the simulated baud rate.
    pub fn wire_s(&self, n: usize) -> f64 {
        self.baud.map(|b| wire_time_s(n, b)).unwrap_or(0.0)
    }

    /// Takes bytes written by the host and returns the status packets the servos send in
    /// answer, in order.
    pub fn receive(&mut self, mut bytes: &[u8]) -> Vec<Reply> {
        if self.unplugged() {
            self.stats.lost_while_unplugged += bytes.len() as u64;
            self.parser.clear();
            return Vec::new();
        }
        self.update();
        let mut answers: Vec<(u8, Vec<u8>)> = Vec::new();
        while !bytes.is_empty() {
            let n = self.parser.push(bytes);
            bytes = &bytes[n..];
            while let Some(r) = self.parser.next_packet() {
                match r {
                    Ok(p) => {
                        self.stats.instructions += 1;
                        if !p.is_status() {
                            self.handle(&p, &mut answers);
                        }
                    }
                    Err(e) => {
                        self.stats.bad_instructions += 1;
                        if let FrameError::Crc { id, .. } = e {
                            if id != BROADCAST_ID {
                                if let Some(i) = self.live_index(id) {
                                    self.status(i, se::CRC, &[], ins::WRITE, &mut answers);
                                }
                            }
                        }
                    }
                }
            }
            if n == 0 {
                // A full buffer that holds no packet: drop it rather than stall.
                self.parser.clear();
            }
        }
        self.schedule(answers)
    }

    /// Turns answers into timed replies, applying drop/corrupt/spike faults.
    fn schedule(&mut self, answers: Vec<(u8, Vec<u8>)>) -> Vec<Reply> {
        let mut t = 0.0;
        if let Some((p, d)) = self.faults.spike {
            if !answers.is_empty() && self.rng.chance(p) {
                self.stats.spikes += 1;
                t += d;
            }
        }
        let mut out = Vec::with_capacity(answers.len());
        for (id, mut bytes) in answers {
            let delay = self.servo(id).map(|s| s.return_delay_s()).unwrap_or(0.0);
            t += delay + self.wire_s(bytes.len());
            if self.rng.chance(self.faults.drop) {
                self.stats.dropped += 1;
                continue;
            }
            if bytes.len() > 9 && self.rng.chance(self.faults.corrupt) {
                let i = 8 + self.rng.below(bytes.len() - 8);
                bytes[i] ^= 1 << self.rng.below(8);
                self.stats.corrupted += 1;
            }
            self.stats.statuses += 1;
            out.push(Reply {
                done_after_s: t,
                id,
                bytes,
            });
        }
        out
    }

    fn live_index(&mut self, id: u8) -> Option<usize> {
        let now = self.elapsed_s();
        let i = self.servos.iter().position(|s| s.id() == id)?;
        if self.faults.is_dead(id, now) {
            self.stats.dead_ignored += 1;
            return None;
        }
        Some(i)
    }

    fn live_indices(&mut self) -> Vec<usize> {
        let ids: Vec<u8> = self.servos.iter().map(|s| s.id()).collect();
        ids.into_iter()
            .filter_map(|id| self.live_index(id))
            .collect()
    }

    /// Queues a status packet from servo `i`, honouring its Status Return Level.
    fn status(
        &mut self,
        i: usize,
        error: u8,
        data: &[u8],
        instr: u8,
        out: &mut Vec<(u8, Vec<u8>)>,
    ) {
        let s = &self.servos[i];
        let level = s.table().get_at(addr::STATUS_RETURN_LEVEL);
        let allowed = match instr {
            ins::PING => true,
            ins::READ | ins::SYNC_READ | ins::BULK_READ => level >= 1,
            _ => level >= 2,
        };
        if !allowed {
            return;
        }
        let alert = if s.hardware_error() != 0 {
            se::ALERT
        } else {
            0
        };
        let mut frame: heapless::Vec<u8, PACKET_CAP> = heapless::Vec::new();
        if encode_status(s.id(), error | alert, data, &mut frame).is_ok() {
            out.push((s.id(), frame.to_vec()));
        }
    }

    fn targets(&mut self, id: u8) -> Vec<usize> {
        if id == BROADCAST_ID {
            self.live_indices()
        } else {
            self.live_index(id).into_iter().collect()
        }
    }

    fn handle(&mut self, p: &Packet<PACKET_CAP>, out: &mut Vec<(u8, Vec<u8>)>) {
        let params = &p.params[..];
        let broadcast = p.id == BROADCAST_ID;
        match p.instruction {
            ins::PING => {
                if let Some(imu) = self.imu_at(p.id) {
                    let [lo, hi] = IMU_MODEL_NUMBER.to_le_bytes();
                    imu_status(imu.id, 0, &[lo, hi, 1], out);
                    return;
                }
                for i in self.targets(p.id) {
                    let mut data = control_table::MODEL_NUMBER.to_le_bytes().to_vec();
                    data.push(control_table::FIRMWARE_VERSION);
                    self.status(i, 0, &data, ins::PING, out);
                }
            }
            ins::READ => {
                if broadcast || self.imu_read(p.id, params, out) {
                    return;
                }
                for i in self.targets(p.id) {
                    let (err, data) = match read_args(params) {
                        None => (se::DATA_LENGTH, Vec::new()),
                        Some((a, n)) => match self.servos[i].table().read(a, n) {
                            Some(d) => (0, d.to_vec()),
                            None => (se::ACCESS, Vec::new()),
                        },
                    };
                    self.status(i, err, &data, ins::READ, out);
                }
            }
            ins::WRITE | ins::REG_WRITE => {
                for i in self.targets(p.id) {
                    let err = if params.len() < 3 {
                        se::DATA_LENGTH
                    } else {
                        let a = u16::from_le_bytes([params[0], params[1]]);
                        let data = &params[2..];
                        if p.instruction == ins::WRITE {
                            apply_write(&mut self.servos[i], a, data)
                        } else {
                            match validate_write(&self.servos[i], a, data) {
                                Ok(_) => {
                                    self.servos[i].set_registered(Some((a, data.to_vec())));
                                    0
                                }
                                Err(e) => e,
                            }
                        }
                    };
                    if !broadcast {
                        self.status(i, err, &[], p.instruction, out);
                    }
                }
            }
            ins::ACTION => {
                for i in self.targets(p.id) {
                    let err = match self.servos[i].registered().cloned() {
                        Some((a, data)) => {
                            self.servos[i].set_registered(None);
                            apply_write(&mut self.servos[i], a, &data)
                        }
                        None => se::INSTRUCTION,
                    };
                    if !broadcast {
                        self.status(i, err, &[], ins::ACTION, out);
                    }
                }
            }
            ins::REBOOT => {
                for i in self.targets(p.id) {
                    if !broadcast {
                        self.status(i, 0, &[], ins::REBOOT, out);
                    }
                    self.servos[i].reboot();
                }
            }
            ins::FACTORY_RESET => {
                let mode = params.first().copied().unwrap_or(0xFF);
                for i in self.targets(p.id) {
                    if !matches!(mode, 0x01 | 0x02 | 0xFF) {
                        if !broadcast {
                            self.status(i, se::DATA_RANGE, &[], ins::FACTORY_RESET, out);
                        }
                        continue;
                    }
                    if self.servos[i].torque_enabled() {
                        if !broadcast {
                            self.status(i, se::ACCESS, &[], ins::FACTORY_RESET, out);
                        }
                        continue;
                    }
                    if !broadcast {
                        self.status(i, 0, &[], ins::FACTORY_RESET, out);
                    }
                    factory_reset(&mut self.servos[i], mode);
                }
            }
            ins::SYNC_READ => {
                let Some((a, n)) = read_args(params) else {
                    return;
                };
                for &id in &params[4..] {
                    if let Some(i) = self.live_index(id) {
                        let (err, data) = match self.servos[i].table().read(a, n) {
                            Some(d) => (0, d.to_vec()),
                            None => (se::ACCESS, Vec::new()),
                        };
                        self.status(i, err, &data, ins::SYNC_READ, out);
                    }
                }
            }
            ins::SYNC_WRITE => {
                let Some((a, n)) = read_args(params) else {
                    return;
                };
                let n = n as usize;
                if n == 0 {
                    return;
                }
                for chunk in params[4..].chunks(n + 1) {
                    if chunk.len() != n + 1 {
                        break;
                    }
                    if let Some(i) = self.live_index(chunk[0]) {
                        apply_write(&mut self.servos[i], a, &chunk[1..]);
                    }
                }
            }
            ins::BULK_READ => {
                for e in params.chunks(5) {
                    if e.len() != 5 {
                        break;
                    }
                    let (a, n) = (
                        u16::from_le_bytes([e[1], e[2]]),
                        u16::from_le_bytes([e[3], e[4]]),
                    );
                    if let Some(i) = self.live_index(e[0]) {
                        let (err, data) = match self.servos[i].table().read(a, n) {
                            Some(d) => (0, d.to_vec()),
                            None => (se::ACCESS, Vec::new()),
                        };
                        self.status(i, err, &data, ins::BULK_READ, out);
                    }
                }
            }
            ins::BULK_WRITE => {
                let mut rest = params;
                while rest.len() >= 5 {
                    let id = rest[0];
                    let a = u16::from_le_bytes([rest[1], rest[2]]);
                    let n = u16::from_le_bytes([rest[3], rest[4]]) as usize;
                    if rest.len() < 5 + n {
                        break;
                    }
                    if let Some(i) = self.live_index(id) {
                        apply_write(&mut self.servos[i], a, &rest[5..5 + n]);
                    }
                    rest = &rest[5 + n..];
                }
            }
            _ => {
                if !broadcast {
                    for i in self.targets(p.id) {
                        self.status(i, se::INSTRUCTION, &[], p.instruction, out);
                    }
                }
            }
        }
    }
}

/// Queues a status packet from the gyro board (it has no return delay or status level to
/// honour, unlike a servo's [`SimDevice::status`]).
fn imu_status(id: u8, error: u8, data: &[u8], out: &mut Vec<(u8, Vec<u8>)>) {
    let mut frame: heapless::Vec<u8, PACKET_CAP> = heapless::Vec::new();
    if encode_status(id, error, data, &mut frame).is_ok() {
        out.push((id, frame.to_vec()));
    }
}

fn read_args(params: &[u8]) -> Option<(u16, u16)> {
    if params.len() < 4 {
        return None;
    }
    Some((
        u16::from_le_bytes([params[0], params[1]]),
        u16::from_le_bytes([params[2], params[3]]),
    ))
}

/// Checks a write against the control table; returns the items and values it sets, or
/// the status error code.
pub fn validate_write(
    servo: &SimServo,
    address: u16,
    data: &[u8],
) -> Result<Vec<(&'static Item, i64)>, u8> {
    let mut out = Vec::new();
    let mut a = address as usize;
    let end = address as usize + data.len();
    if end > TABLE_LEN {
        return Err(se::ACCESS);
    }
    while a < end {
        let Some(it) = control_table::item_at(a as u16) else {
            return Err(se::ACCESS);
        };
        let size = it.size as usize;
        if a + size > end {
            return Err(se::DATA_LENGTH);
        }
        if it.access == Access::ReadOnly {
            return Err(se::ACCESS);
        }
        if it.area == Area::Eeprom && servo.torque_enabled() {
            return Err(se::ACCESS);
        }
        let off = a - address as usize;
        let v = ControlTable::decode(it, &data[off..off + size]);
        if v < it.min || v > it.max {
            return Err(se::DATA_RANGE);
        }
        if it.address == addr::GOAL_POSITION {
            let t = servo.table();
            if v < t.get_at(addr::MIN_POSITION_LIMIT) || v > t.get_at(addr::MAX_POSITION_LIMIT) {
                return Err(se::DATA_LIMIT);
            }
        }
        out.push((it, v));
        a += size;
    }
    Ok(out)
}

/// Validates and applies a write; returns the status error code (0 = done). A rejected
/// write changes nothing.
pub fn apply_write(servo: &mut SimServo, address: u16, data: &[u8]) -> u8 {
    let items = match validate_write(servo, address, data) {
        Ok(items) => items,
        Err(e) => return e,
    };
    for (it, v) in items {
        if it.address == addr::TORQUE_ENABLE {
            servo.set_torque(v == 1);
        } else {
            servo.table_mut().set_raw(it, v);
        }
    }
    0
}

fn factory_reset(servo: &mut SimServo, mode: u8) {
    let id = servo.table().get_at(addr::ID);
    let baud = servo.table().get_at(addr::BAUD_RATE);
    let pos = servo.position_ticks().round() as i64;
    *servo.table_mut() = ControlTable::factory();
    // Position limits go back to 0..4095, as on the real servo.
    if mode == 0x01 || mode == 0x02 {
        servo.table_mut().set_at(addr::ID, id);
    }
    if mode == 0x02 {
        servo.table_mut().set_at(addr::BAUD_RATE, baud);
    }
    servo.table_mut().set_at(addr::GOAL_POSITION, pos);
    servo.reboot();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::SimClock;
    use servo_protocol::packet::{decode, encode_instruction};

    fn device(n: u8, faults: &str) -> (SimDevice, SimClock) {
        let clock = SimClock::new();
        let cfgs: Vec<_> = (1..=n).map(SimServoConfig::centred).collect();
        let d = SimDevice::new(
            &cfgs,
            FaultSpec::parse(faults).unwrap(),
            Arc::new(clock.clone()),
            Some(1_000_000),
        )
        .unwrap();
        (d, clock)
    }

    fn send(d: &mut SimDevice, id: u8, instr: u8, params: &[u8]) -> Vec<Packet<PACKET_CAP>> {
        let mut v: heapless::Vec<u8, PACKET_CAP> = heapless::Vec::new();
        encode_instruction(id, instr, params, &mut v).unwrap();
        d.receive(&v)
            .into_iter()
            .map(|r| decode::<PACKET_CAP>(&r.bytes).unwrap())
            .collect()
    }

    fn write4(a: u16, v: u32) -> Vec<u8> {
        let mut p = a.to_le_bytes().to_vec();
        p.extend_from_slice(&v.to_le_bytes());
        p
    }

    #[test]
    fn ping_answers_model_1060_and_broadcast_ping_answers_all_in_id_order() {
        let (mut d, _) = device(3, "");
        let r = send(&mut d, 2, ins::PING, &[]);
        assert_eq!(r.len(), 1);
        assert_eq!(
            (r[0].id, r[0].error(), r[0].data()),
            (2, 0, &[0x24, 0x04, 46][..])
        );
        let r = send(&mut d, BROADCAST_ID, ins::PING, &[]);
        assert_eq!(r.iter().map(|p| p.id).collect::<Vec<_>>(), vec![1, 2, 3]);
        assert!(send(&mut d, 9, ins::PING, &[]).is_empty());
    }

    #[test]
    fn goal_outside_the_position_limits_is_a_data_limit_error_and_ignored() {
        let (mut d, _) = device(1, "");
        let r = send(
            &mut d,
            1,
            ins::WRITE,
            &write4(addr::MIN_POSITION_LIMIT, 1000),
        );
        assert_eq!(r[0].error(), 0);
        let r = send(&mut d, 1, ins::WRITE, &write4(addr::GOAL_POSITION, 500));
        assert_eq!(r[0].error(), se::DATA_LIMIT);
        assert_eq!(d.servo(1).unwrap().goal_ticks(), 2048);
        let r = send(&mut d, 1, ins::WRITE, &write4(addr::GOAL_POSITION, 3000));
        assert_eq!(r[0].error(), 0);
        assert_eq!(d.servo(1).unwrap().goal_ticks(), 3000);
    }

    #[test]
    fn eeprom_writes_need_torque_off() {
        let (mut d, _) = device(1, "");
        send(&mut d, 1, ins::WRITE, &[64, 0, 1]);
        let r = send(
            &mut d,
            1,
            ins::WRITE,
            &write4(addr::MAX_POSITION_LIMIT, 3000),
        );
        assert_eq!(r[0].error(), se::ACCESS);
        assert_eq!(
            d.servo(1).unwrap().table().get_at(addr::MAX_POSITION_LIMIT),
            4095
        );
        send(&mut d, 1, ins::WRITE, &[64, 0, 0]);
        let r = send(
            &mut d,
            1,
            ins::WRITE,
            &write4(addr::MAX_POSITION_LIMIT, 3000),
        );
        assert_eq!(r[0].error(), 0);
    }

    #[test]
    fn read_only_range_and_length_errors() {
        let (mut d, _) = device(1, "");
        assert_eq!(
            send(&mut d, 1, ins::WRITE, &write4(132, 5))[0].error(),
            se::ACCESS
        );
        assert_eq!(
            send(&mut d, 1, ins::WRITE, &[64, 0, 2])[0].error(),
            se::DATA_RANGE
        );
        assert_eq!(
            send(&mut d, 1, ins::WRITE, &[116, 0, 1, 2])[0].error(),
            se::DATA_LENGTH
        );
        assert_eq!(
            send(&mut d, 1, ins::WRITE, &[14, 0, 1])[0].error(),
            se::ACCESS
        );
        assert_eq!(
            send(&mut d, 1, ins::READ, &[132, 0])[0].error(),
            se::DATA_LENGTH
        );
        assert_eq!(send(&mut d, 1, 0x77, &[])[0].error(), se::INSTRUCTION);
    }

    #[test]
    fn reg_write_waits_for_action() {
        let (mut d, _) = device(2, "");
        send(&mut d, 1, ins::WRITE, &[64, 0, 1]);
        assert_eq!(
            send(&mut d, 1, ins::REG_WRITE, &write4(116, 3000))[0].error(),
            0
        );
        assert_eq!(d.servo(1).unwrap().goal_ticks(), 2048);
        assert_eq!(
            d.servo(1)
                .unwrap()
                .table()
                .get_at(addr::REGISTERED_INSTRUCTION),
            1
        );
        assert!(send(&mut d, BROADCAST_ID, ins::ACTION, &[]).is_empty());
        assert_eq!(d.servo(1).unwrap().goal_ticks(), 3000);
        assert_eq!(
            send(&mut d, 2, ins::ACTION, &[])[0].error(),
            se::INSTRUCTION
        );
    }

    #[test]
    fn sync_write_then_sync_read_roundtrip_with_motion() {
        let (mut d, clock) = device(3, "");
        // Torque on for all by broadcast write (no status).
        assert!(send(&mut d, BROADCAST_ID, ins::WRITE, &[64, 0, 1]).is_empty());
        let mut p = vec![116, 0, 4, 0];
        for id in 1..=3u8 {
            p.push(id);
            p.extend_from_slice(&(2048u32 + 100 * id as u32).to_le_bytes());
        }
        assert!(send(&mut d, BROADCAST_ID, ins::SYNC_WRITE, &p).is_empty());
        clock.advance(1.0);
        let r = send(
            &mut d,
            BROADCAST_ID,
            ins::SYNC_READ,
            &[132, 0, 4, 0, 3, 1, 2],
        );
        let got: Vec<(u8, u32)> = r
            .iter()
            .map(|p| (p.id, u32::from_le_bytes(p.data().try_into().unwrap())))
            .collect();
        assert_eq!(got, vec![(3, 2348), (1, 2148), (2, 2248)]);
    }

    #[test]
    fn bulk_read_and_bulk_write_address_each_servo_separately() {
        let (mut d, _) = device(2, "");
        let mut p = vec![1, 65, 0, 1, 0, 1];
        p.extend_from_slice(&[2, 108, 0, 4, 0]);
        p.extend_from_slice(&77u32.to_le_bytes());
        assert!(send(&mut d, BROADCAST_ID, ins::BULK_WRITE, &p).is_empty());
        let r = send(
            &mut d,
            BROADCAST_ID,
            ins::BULK_READ,
            &[1, 65, 0, 1, 0, 2, 108, 0, 4, 0],
        );
        assert_eq!(r[0].data(), &[1]);
        assert_eq!(r[1].data(), &77u32.to_le_bytes());
    }

    #[test]
    fn reboot_clears_ram_and_answers_first() {
        let (mut d, _) = device(1, "");
        send(&mut d, 1, ins::WRITE, &[64, 0, 1]);
        let r = send(&mut d, 1, ins::REBOOT, &[]);
        assert_eq!(r.len(), 1);
        assert!(!d.servo(1).unwrap().torque_enabled());
    }

    #[test]
    fn status_return_level_zero_answers_only_ping() {
        let (mut d, _) = device(1, "");
        assert!(send(&mut d, 1, ins::WRITE, &[68, 0, 0]).is_empty());
        assert!(send(&mut d, 1, ins::READ, &[132, 0, 4, 0]).is_empty());
        assert_eq!(send(&mut d, 1, ins::PING, &[]).len(), 1);
    }

    #[test]
    fn replies_carry_return_delay_and_wire_time() {
        let (mut d, _) = device(2, "");
        let mut v: heapless::Vec<u8, 64> = heapless::Vec::new();
        encode_instruction(BROADCAST_ID, ins::SYNC_READ, &[132, 0, 4, 0, 1, 2], &mut v).unwrap();
        let r = d.receive(&v);
        // Each status is 15 bytes = 150 µs at 1 Mbit/s, after a 500 µs return delay.
        assert!((r[0].done_after_s - 650e-6).abs() < 1e-9);
        assert!((r[1].done_after_s - 1300e-6).abs() < 1e-9);
    }

    #[test]
    fn a_corrupted_instruction_gets_a_crc_error_status() {
        let (mut d, _) = device(1, "");
        let mut v: heapless::Vec<u8, 64> = heapless::Vec::new();
        encode_instruction(1, ins::READ, &[132, 0, 4, 0], &mut v).unwrap();
        v[9] ^= 0x10;
        let r = d.receive(&v);
        assert_eq!(decode::<64>(&r[0].bytes).unwrap().error(), se::CRC);
        assert_eq!(d.stats().bad_instructions, 1);
    }

    #[test]
    fn faults_drop_corrupt_dead_and_unplug() {
        let (mut d, _) = device(2, "drop=1");
        assert!(send(&mut d, 1, ins::PING, &[]).is_empty());
        assert_eq!(d.stats().dropped, 1);

        let (mut d, _) = device(2, "corrupt=1");
        let mut v: heapless::Vec<u8, 64> = heapless::Vec::new();
        encode_instruction(1, ins::PING, &[], &mut v).unwrap();
        let r = d.receive(&v);
        assert!(matches!(
            decode::<64>(&r[0].bytes),
            Err(FrameError::Crc { .. })
        ));

        let (mut d, clock) = device(2, "dead=2@1s,unplug=5s+1s");
        assert_eq!(send(&mut d, BROADCAST_ID, ins::PING, &[]).len(), 2);
        clock.advance(1.0);
        assert_eq!(send(&mut d, BROADCAST_ID, ins::PING, &[]).len(), 1);
        clock.advance(4.5);
        assert!(d.unplugged());
        assert!(send(&mut d, 1, ins::PING, &[]).is_empty());
        clock.advance(1.0);
        assert!(!d.unplugged());
        assert_eq!(send(&mut d, 1, ins::PING, &[]).len(), 1);
    }

    #[test]
    fn duplicate_ids_and_bad_limits_are_rejected() {
        let clock: Arc<dyn Clock> = Arc::new(SimClock::new());
        let c = SimServoConfig::centred(1);
        assert_eq!(
            SimDevice::new(
                &[c.clone(), c.clone()],
                FaultSpec::none(),
                clock.clone(),
                None
            )
            .unwrap_err(),
            SimError::DuplicateId(1)
        );
        let bad = SimServoConfig {
            min_ticks: 3000,
            max_ticks: 100,
            ..c
        };
        assert!(matches!(
            SimDevice::new(&[bad], FaultSpec::none(), clock, None),
            Err(SimError::BadLimits { .. })
        ));
    }
}
