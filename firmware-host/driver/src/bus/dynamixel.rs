//! Dynamixel X-series servos over Protocol 2.0: [`DxlBus`] implements [`ServoBus`] on
//! any [`DxlLink`]; [`Dxl2Link`] is the link over a real serial port, built on the
//! `dynamixel2` crate (0.9.1, which talks through `serial2`).
//!
//! Per cycle the bus sends one Sync Write of Goal Position (116) and one Sync Read of
//! Present Position (132). Every goal is clamped twice before it is encoded: to the rig's
//! joint limits, then to the servo's own Min/Max Position Limit (48/52) read at open, so
//! no command can leave either. Profile Velocity/Acceleration (112/108) are set from the
//! rig's speed and acceleration limits, so the servo itself enforces them too.

use crate::bus::link::{DxlLink, LinkError, StatusReply};
use crate::bus::{BusError, FoundServo, ServoBus, ServoHealth};
use retarget::rig::{Controller, Imu, Rig, Servo};
use servo_protocol::xseries as addr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Pings and reads at open are retried this often before a servo counts as missing.
const OPEN_ATTEMPTS: usize = 3;

/// One rig servo as the bus drives it.
#[derive(Debug, Clone)]
struct DxlServo {
    servo: Servo,
    /// Lowest and highest goal in ticks: rig limits ∩ the servo's position limits.
    min_ticks: i32,
    max_ticks: i32,
}

impl DxlServo {
    fn goal_ticks(&self, deg: f32) -> i32 {
        let raw = self.servo.deg_to_raw(self.servo.clamp_deg(deg));
        let t = if raw.is_finite() { raw.round() } else { 0.0 } as i64;
        t.clamp(i64::from(self.min_ticks), i64::from(self.max_ticks)) as i32
    }
}

/// Profile Velocity (0.229 rpm units) for a speed limit in deg/s.
pub fn profile_velocity_units(deg_s: f32) -> u32 {
    let rpm = f64::from(deg_s.max(0.0)) / 6.0;
    ((rpm / 0.229).round() as u32).clamp(1, 32767)
}

/// Profile Acceleration (214.577 rev/min² units) for an acceleration limit in deg/s².
pub fn profile_acceleration_units(deg_s2: f32) -> u32 {
    let rev_min2 = f64::from(deg_s2.max(0.0)) / 360.0 * 3600.0;
    ((rev_min2 / 214.577).round() as u32).clamp(1, 32767)
}

/// The rig's tick range for one servo: `deg_to_raw` of its joint limits, ordered.
pub fn rig_tick_range(s: &Servo) -> (i32, i32) {
    let a = s.deg_to_raw(s.min_deg);
    let b = s.deg_to_raw(s.max_deg);
    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
    // Inward rounding: never a tick outside the joint limits.
    (lo.ceil() as i32, hi.floor() as i32)
}

/// A rig's Dynamixel servos on one Protocol 2.0 link.
pub struct DxlBus<L: DxlLink> {
    link: L,
    spec: String,
    servos: Vec<DxlServo>,
    ids: Vec<u8>,
    health: Vec<ServoHealth>,
    entries: Vec<u8>,
    alerts: Vec<usize>,
    results: Vec<(usize, Result<StatusReply, LinkError>)>,
    /// The rig's gyro board on this link, if it has one.
    imu: Option<Imu>,
}

impl<L: DxlLink> std::fmt::Debug for DxlBus<L> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DxlBus")
            .field("spec", &self.spec)
            .field("ids", &self.ids)
            .finish_non_exhaustive()
    }
}

fn link_to_bus(e: LinkError, port: &str) -> BusError {
    match e {
        LinkError::Disconnected(_) => BusError::Disconnected {
            port: port.to_string(),
        },
        other => BusError::Protocol(format!("{port}: {other}")),
    }
}

impl<L: DxlLink> DxlBus<L> {
    /// Binds `rig` to the servos on `link`: every rig servo must be a Dynamixel and must
    /// answer a ping; its position limits are read and its profile set from the rig.
    /// `spec` is what [`ServoBus::describe`] reports.
    pub fn open(mut link: L, rig: &Rig, spec: &str) -> Result<Self, BusError> {
        let mut servos = Vec::with_capacity(rig.servos.len());
        for s in &rig.servos {
            if !matches!(s.controller, Controller::Dynamixel { .. }) {
                return Err(BusError::BadSpec {
                    spec: spec.to_string(),
                    reason: format!(
                        "servo `{}` is a {} servo, but this bus speaks Dynamixel",
                        s.name,
                        s.controller.describe()
                    ),
                });
            }
            let missing = || BusError::MissingServo {
                name: s.name.clone(),
                id: s.id,
                bus: spec.to_string(),
            };
            // A noisy bus may lose an answer: try a few times before calling it missing.
            let mut pinged = Err(LinkError::Timeout);
            for _ in 0..OPEN_ATTEMPTS {
                pinged = link.ping(s.id);
                if !matches!(pinged, Err(LinkError::Timeout) | Err(LinkError::Crc)) {
                    break;
                }
            }
            match pinged {
                Ok(_) => {}
                Err(LinkError::Disconnected(_)) => {
                    return Err(BusError::Disconnected {
                        port: link.port_name(),
                    })
                }
                Err(_) => return Err(missing()),
            }
            // Max Position Limit (48) and Min Position Limit (52), 8 bytes.
            let mut lim = Err(LinkError::Timeout);
            for _ in 0..OPEN_ATTEMPTS {
                lim = link.read(s.id, addr::MAX_POSITION_LIMIT, 8);
                if lim.is_ok() {
                    break;
                }
            }
            let lim = lim.map_err(|_| missing())?;
            let (servo_max, servo_min) = if lim.data.len() == 8 {
                (
                    i32::from_le_bytes([lim.data[0], lim.data[1], lim.data[2], lim.data[3]]),
                    i32::from_le_bytes([lim.data[4], lim.data[5], lim.data[6], lim.data[7]]),
                )
            } else {
                return Err(BusError::Protocol(format!(
                    "servo `{}` (id {}) answered its position limits with {} bytes",
                    s.name,
                    s.id,
                    lim.data.len()
                )));
            };
            let (lo, hi) = rig_tick_range(s);
            let (min_ticks, max_ticks) = (lo.max(servo_min), hi.min(servo_max));
            if min_ticks > max_ticks {
                return Err(BusError::Protocol(format!(
                    "servo `{}` (id {}): rig limits {}..{} ticks do not overlap the servo's position limits {}..{}",
                    s.name, s.id, lo, hi, servo_min, servo_max
                )));
            }
            servos.push(DxlServo {
                servo: s.clone(),
                min_ticks,
                max_ticks,
            });
        }
        let ids = servos.iter().map(|s| s.servo.id).collect();
        let n = servos.len();
        let mut bus = Self {
            link,
            spec: spec.to_string(),
            servos,
            ids,
            health: vec![
                ServoHealth {
                    responding: true,
                    ..ServoHealth::default()
                };
                n
            ],
            entries: Vec::with_capacity(n * 9),
            alerts: Vec::with_capacity(n),
            results: Vec::with_capacity(n),
            imu: None,
        };
        if let Some(imu) = rig.imu {
            // A rig file may name a gyro board the rig was built without: dance open
            // loop rather than time out on it every tick.
            match bus.link.ping(imu.id) {
                Ok(_) => bus.imu = Some(imu),
                Err(e) => tracing::warn!(
                    id = imu.id,
                    error = %e,
                    "the rig's gyro does not answer a ping: dancing without ankle damping"
                ),
            }
        }
        bus.write_profiles(None)?;
        Ok(bus)
    }

    /// The link underneath (tests reach the simulator through it).
    pub fn link(&self) -> &L {
        &self.link
    }

    /// Mutable access to the link.
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }

    /// The goal in ticks a joint angle maps to for rig servo `index` (after both clamps).
    pub fn goal_ticks(&self, index: usize, deg: f32) -> Option<i32> {
        self.servos.get(index).map(|s| s.goal_ticks(deg))
    }

    /// Writes Profile Acceleration and Velocity (8 bytes from 108) for all servos, or one.
    fn write_profiles(&mut self, only: Option<usize>) -> Result<(), BusError> {
        self.entries.clear();
        for (i, s) in self.servos.iter().enumerate() {
            if only.is_some_and(|o| o != i) {
                continue;
            }
            self.entries.push(s.servo.id);
            self.entries.extend_from_slice(
                &profile_acceleration_units(s.servo.max_acc_deg_s2).to_le_bytes(),
            );
            self.entries
                .extend_from_slice(&profile_velocity_units(s.servo.max_vel_deg_s).to_le_bytes());
        }
        let port = self.link.port_name();
        self.link
            .sync_write(addr::PROFILE_ACCELERATION, 8, &self.entries)
            .map_err(|e| link_to_bus(e, &port))
    }

    fn note_error(&mut self, i: usize, e: &LinkError) {
        let h = &mut self.health[i];
        match e {
            LinkError::Timeout => {
                h.timeouts += 1;
                h.responding = false;
            }
            LinkError::Crc => {
                h.crc_errors += 1;
                h.responding = false;
            }
            LinkError::Status(_) => {
                h.status_errors += 1;
                h.responding = true;
            }
            LinkError::Disconnected(_) | LinkError::Other(_) => h.responding = false,
        }
    }

    fn note_reply(&mut self, i: usize, r: &StatusReply) {
        self.health[i].responding = true;
        if r.alert {
            self.alerts.push(i);
        }
    }

    /// Reads Hardware Error Status (70) of the servos whose last status had the alert bit.
    fn read_alerts(&mut self) {
        let alerts = std::mem::take(&mut self.alerts);
        for &i in &alerts {
            match self.link.read(self.ids[i], addr::HARDWARE_ERROR_STATUS, 1) {
                Ok(r) => {
                    if let Some(&e) = r.data.first() {
                        if e != 0 {
                            self.health[i].hardware_error = e;
                        }
                    }
                }
                Err(e) => self.note_error(i, &e),
            }
        }
        self.alerts = alerts;
        self.alerts.clear();
    }
}

impl<L: DxlLink> ServoBus for DxlBus<L> {
    fn write_positions_deg(&mut self, targets_deg: &[f32]) -> Result<(), BusError> {
        if targets_deg.len() != self.servos.len() {
            return Err(BusError::Protocol(format!(
                "{} targets for a rig of {} servos",
                targets_deg.len(),
                self.servos.len()
            )));
        }
        // Real-time path: reuses `entries`, no allocation.
        self.entries.clear();
        for (s, &deg) in self.servos.iter().zip(targets_deg) {
            self.entries.push(s.servo.id);
            self.entries
                .extend_from_slice(&(s.goal_ticks(deg) as u32).to_le_bytes());
        }
        self.link
            .sync_write(addr::GOAL_POSITION, 4, &self.entries)
            .map_err(|e| link_to_bus(e, &self.link.port_name()))
    }

    fn read_gyro_rad_s(&mut self) -> Result<Option<glam::Vec3>, BusError> {
        let Some(imu) = self.imu else {
            return Ok(None);
        };
        let reply = self
            .link
            .read(imu.id, imu.gyro_address, 6)
            .map_err(|e| link_to_bus(e, &self.link.port_name()))?;
        let d = &reply.data;
        if d.len() != 6 {
            return Err(BusError::Protocol(format!(
                "{}: the imu (id {}) answered {} bytes for its 6 bytes of rates",
                self.link.port_name(),
                imu.id,
                d.len()
            )));
        }
        let raw = [
            i16::from_le_bytes([d[0], d[1]]),
            i16::from_le_bytes([d[2], d[3]]),
            i16::from_le_bytes([d[4], d[5]]),
        ];
        Ok(Some(imu.rate_from_raw(raw)))
    }

    fn read_positions_deg(&mut self, out: &mut [f32]) -> Result<(), BusError> {
        if out.len() != self.servos.len() {
            return Err(BusError::Protocol(format!(
                "{} slots for a rig of {} servos",
                out.len(),
                self.servos.len()
            )));
        }
        out.fill(f32::NAN);
        let mut results = std::mem::take(&mut self.results);
        results.clear();
        let ids = std::mem::take(&mut self.ids);
        let sent = self
            .link
            .sync_read(addr::PRESENT_POSITION, 4, &ids, &mut |i, r| {
                results.push((i, r))
            });
        self.ids = ids;
        if let Err(e) = sent {
            self.results = results;
            return Err(link_to_bus(e, &self.link.port_name()));
        }
        let mut gone = false;
        for (i, r) in results.drain(..) {
            match r {
                Ok(reply) if reply.data.len() == 4 => {
                    let ticks = i32::from_le_bytes([
                        reply.data[0],
                        reply.data[1],
                        reply.data[2],
                        reply.data[3],
                    ]);
                    out[i] = self.servos[i].servo.raw_to_deg(ticks as f32);
                    self.note_reply(i, &reply);
                }
                Ok(_) => self.note_error(i, &LinkError::Crc),
                Err(LinkError::Disconnected(_)) => gone = true,
                Err(e) => self.note_error(i, &e),
            }
        }
        self.results = results;
        if gone {
            return Err(BusError::Disconnected {
                port: self.link.port_name(),
            });
        }
        self.read_alerts();
        Ok(())
    }

    fn torque_off_now(&mut self) -> Result<(), BusError> {
        // One sync write (no status replies): every servo lets go in the same packet.
        self.entries.clear();
        for s in &self.servos {
            self.entries.extend_from_slice(&[s.servo.id, 0]);
        }
        self.link
            .sync_write(addr::TORQUE_ENABLE, 1, &self.entries)
            .map_err(|e| link_to_bus(e, &self.link.port_name()))
    }

    fn set_torque(&mut self, on: bool) -> Result<(), BusError> {
        let port = self.link.port_name();
        for i in 0..self.ids.len() {
            match self
                .link
                .write(self.ids[i], addr::TORQUE_ENABLE, &[u8::from(on)])
            {
                Ok(r) => self.note_reply(i, &r),
                Err(LinkError::Disconnected(_)) => return Err(BusError::Disconnected { port }),
                Err(e) => self.note_error(i, &e),
            }
        }
        self.read_alerts();
        Ok(())
    }

    fn scan(&mut self) -> Result<Vec<FoundServo>, BusError> {
        let port = self.link.port_name();
        let mut found = self.link.scan().map_err(|e| link_to_bus(e, &port))?;
        // A broadcast ping ends at the first answer that comes late (a busy host, a slow
        // adapter) or collides; ask each rig servo it missed once more, directly.
        for &id in &self.ids {
            if found.iter().any(|f| f.id == id) {
                continue;
            }
            if let Ok((model_number, firmware)) = self.link.ping(id) {
                found.push(FoundServo {
                    id,
                    model_number,
                    firmware: Some(firmware),
                });
            }
        }
        found.sort_by_key(|f| f.id);
        Ok(found)
    }

    fn health(&self) -> &[ServoHealth] {
        &self.health
    }

    fn reconnect(&mut self) -> Result<(), BusError> {
        let port = self.link.port_name();
        self.link.reopen().map_err(|e| link_to_bus(e, &port))?;
        // Answering means at least one rig servo pings back.
        for i in 0..self.ids.len() {
            if self.link.ping(self.ids[i]).is_ok() {
                return Ok(());
            }
        }
        Err(BusError::Disconnected { port })
    }

    fn reboot(&mut self, servo_index: usize) -> Result<(), BusError> {
        let Some(&id) = self.ids.get(servo_index) else {
            return Err(BusError::Protocol(format!(
                "no servo #{servo_index} in a rig of {}",
                self.ids.len()
            )));
        };
        let port = self.link.port_name();
        self.link.reboot(id).map_err(|e| match e {
            LinkError::Disconnected(_) => BusError::Disconnected { port: port.clone() },
            other => BusError::Protocol(format!("rebooting servo id {id}: {other}")),
        })?;
        self.health[servo_index].hardware_error = 0;
        // A reboot resets RAM: the profile goes back to unlimited unless re-written.
        self.write_profiles(Some(servo_index))
    }

    fn describe(&self) -> String {
        self.spec.clone()
    }
}

// ---------------------------------------------------------------------------------------
// The real serial link.

type Dxl2 = dynamixel2::Bus<Vec<u8>, Vec<u8>>;

/// A Protocol 2.0 link over a serial port through `dynamixel2`.
pub struct Dxl2Link {
    bus: Option<Dxl2>,
    path: PathBuf,
    baud: u32,
}

impl std::fmt::Debug for Dxl2Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dxl2Link")
            .field("path", &self.path)
            .field("baud", &self.baud)
            .finish()
    }
}

/// Buffer size for the `dynamixel2` bus: a stuffed sync write for 253 servos fits.
const DXL2_BUFFER: usize = 4096;

/// A one-line reason for an I/O error opening a port.
pub fn port_error(path: &std::path::Path, e: &std::io::Error) -> BusError {
    let message = match e.kind() {
        std::io::ErrorKind::NotFound => "no such port (is the adapter plugged in?)".to_string(),
        std::io::ErrorKind::PermissionDenied => {
            "permission denied (add yourself to the `dialout` group, or check the device's mode)"
                .to_string()
        }
        _ if e.raw_os_error() == Some(25) => {
            "not a serial port (inappropriate ioctl for device)".to_string()
        }
        _ => e.to_string(),
    };
    BusError::Port {
        port: path.display().to_string(),
        message,
    }
}

fn is_gone(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::BrokenPipe
            | std::io::ErrorKind::NotConnected
            | std::io::ErrorKind::UnexpectedEof
            | std::io::ErrorKind::NotFound
    ) || matches!(e.raw_os_error(), Some(5) | Some(6) | Some(9) | Some(19))
}

fn io_to_link(e: std::io::Error) -> LinkError {
    if e.kind() == std::io::ErrorKind::TimedOut || e.kind() == std::io::ErrorKind::WouldBlock {
        LinkError::Timeout
    } else if is_gone(&e) {
        LinkError::Disconnected(e.to_string())
    } else {
        LinkError::Other(e.to_string())
    }
}

fn read_to_link(e: dynamixel2::ReadError) -> LinkError {
    match e {
        dynamixel2::ReadError::Io(io) => io_to_link(io),
        dynamixel2::ReadError::InvalidMessage(_) => LinkError::Crc,
        dynamixel2::ReadError::MotorError(m) => LinkError::Status(m.error_number()),
        dynamixel2::ReadError::BufferFull(_) => LinkError::Crc,
    }
}

fn write_to_link(e: dynamixel2::WriteError) -> LinkError {
    match e {
        dynamixel2::WriteError::Write(io) | dynamixel2::WriteError::DiscardBuffer(io) => {
            let l = io_to_link(io);
            if l == LinkError::Timeout {
                LinkError::Disconnected("write timed out".into())
            } else {
                l
            }
        }
        dynamixel2::WriteError::BufferTooSmall(b) => LinkError::Other(format!(
            "instruction of {} bytes does not fit the {}-byte buffer",
            b.required_size, b.total_size
        )),
    }
}

fn transfer_to_link(e: dynamixel2::TransferError) -> LinkError {
    match e {
        dynamixel2::TransferError::WriteError(w) => write_to_link(w),
        dynamixel2::TransferError::ReadError(r) => read_to_link(r),
    }
}

impl Dxl2Link {
    /// Opens `path` at `baud` (8N1, raw).
    pub fn open(path: impl Into<PathBuf>, baud: u32) -> Result<Self, BusError> {
        let path = path.into();
        let bus = Dxl2::open_with_buffers(&path, baud, vec![0; DXL2_BUFFER], vec![0; DXL2_BUFFER])
            .map_err(|e| port_error(&path, &e))?;
        Ok(Self {
            bus: Some(bus),
            path,
            baud,
        })
    }

    fn bus(&mut self) -> Result<&mut Dxl2, LinkError> {
        self.bus
            .as_mut()
            .ok_or_else(|| LinkError::Disconnected("port closed".into()))
    }

    /// Drops the port after a fatal error so later calls report `Disconnected` until
    /// [`DxlLink::reopen`].
    fn check<T>(&mut self, r: Result<T, LinkError>) -> Result<T, LinkError> {
        if matches!(r, Err(LinkError::Disconnected(_))) {
            self.bus = None;
        }
        r
    }
}

impl DxlLink for Dxl2Link {
    fn ping(&mut self, id: u8) -> Result<(u16, u8), LinkError> {
        let r = self
            .bus()?
            .ping(id)
            .map(|r| (r.data.model, r.data.firmware))
            .map_err(transfer_to_link);
        self.check(r)
    }

    fn scan(&mut self) -> Result<Vec<FoundServo>, LinkError> {
        let mut found = Vec::new();
        let r = self
            .bus()?
            .scan_cb(|r| {
                found.push(FoundServo {
                    id: r.motor_id,
                    model_number: r.data.model,
                    firmware: Some(r.data.firmware),
                })
            })
            .map_err(transfer_to_link);
        // A corrupted answer ends the crate's scan early; what was found still counts.
        match self.check(r) {
            Ok(()) | Err(LinkError::Crc) | Err(LinkError::Status(_)) => {}
            Err(e) => return Err(e),
        }
        found.sort_by_key(|f| f.id);
        found.dedup_by_key(|f| f.id);
        Ok(found)
    }

    fn read(&mut self, id: u8, address: u16, len: u16) -> Result<StatusReply, LinkError> {
        let r = self
            .bus()?
            .read(id, address, len)
            .map(|r| StatusReply {
                id: r.motor_id,
                alert: r.alert,
                data: r.data,
            })
            .map_err(transfer_to_link);
        self.check(r)
    }

    fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<StatusReply, LinkError> {
        let r = self
            .bus()?
            .write(id, address, data)
            .map(|r| StatusReply {
                id: r.motor_id,
                alert: r.alert,
                data: Vec::new(),
            })
            .map_err(transfer_to_link);
        self.check(r)
    }

    fn sync_write(&mut self, address: u16, len: u16, entries: &[u8]) -> Result<(), LinkError> {
        let stride = len as usize + 1;
        let items = entries
            .chunks_exact(stride)
            .map(|c| dynamixel2::instructions::SyncWriteData {
                motor_id: c[0],
                data: &c[1..],
            });
        let r = self
            .bus()?
            .sync_write(address, len, items)
            .map_err(write_to_link);
        self.check(r)
    }

    fn sync_read(
        &mut self,
        address: u16,
        len: u16,
        ids: &[u8],
        on_reply: &mut dyn FnMut(usize, Result<StatusReply, LinkError>),
    ) -> Result<(), LinkError> {
        // `dynamixel2`'s `sync_read_cb` checks each answer against the next expected id and
        // throws it away on a mismatch, so one dropped status also costs the next servo's.
        // Instead, send the same instruction and match answers to ids ourselves.
        let mut params = Vec::with_capacity(4 + ids.len());
        params.extend_from_slice(&address.to_le_bytes());
        params.extend_from_slice(&len.to_le_bytes());
        params.extend_from_slice(ids);
        let baud = self.baud;
        let bus = self.bus()?;
        let sent = bus
            .write_instruction(
                servo_protocol::BROADCAST_ID,
                servo_protocol::instruction::SYNC_READ,
                params.len(),
                |buf| buf.copy_from_slice(&params),
            )
            .map_err(write_to_link);
        self.check(sent)?;
        let mut done = vec![false; ids.len()];
        // Each answer gets the crate's own per-status allowance (wire time + 34 ms).
        let per_status =
            Duration::from_secs_f64(servo_protocol::wire_time_s(11 + len as usize, baud))
                + Duration::from_millis(34);
        let mut pending = ids.len();
        let mut deadline = Instant::now() + per_status;
        while pending > 0 {
            let Ok(bus) = self.bus() else { break };
            let r = bus.read_status_response_deadline(deadline);
            match r {
                Ok(resp) => {
                    let id = resp.packet_id();
                    let reply = StatusReply {
                        id,
                        alert: resp.alert(),
                        data: resp.parameters().to_vec(),
                    };
                    if let Some(i) = ids.iter().zip(&done).position(|(&x, &d)| x == id && !d) {
                        done[i] = true;
                        pending -= 1;
                        on_reply(i, Ok(reply));
                    }
                    deadline = Instant::now() + per_status;
                }
                Err(e) => {
                    let e = read_to_link(e);
                    if e == LinkError::Timeout {
                        break;
                    }
                    if let LinkError::Disconnected(_) = e {
                        self.bus = None;
                    }
                    // A broken status carries no trustworthy id: charge the next servo
                    // still waiting, the likeliest sender in sync-read order.
                    if let Some(i) = done.iter().position(|d| !d) {
                        done[i] = true;
                        pending -= 1;
                        on_reply(i, Err(e.clone()));
                    }
                    if matches!(e, LinkError::Disconnected(_)) {
                        break;
                    }
                    deadline = Instant::now() + per_status;
                }
            }
        }
        let gone = self.bus.is_none();
        for (i, d) in done.iter().enumerate() {
            if !d {
                on_reply(
                    i,
                    Err(if gone {
                        LinkError::Disconnected("port closed".into())
                    } else {
                        LinkError::Timeout
                    }),
                );
            }
        }
        Ok(())
    }

    fn reboot(&mut self, id: u8) -> Result<(), LinkError> {
        let r = self.bus()?.reboot(id).map(|_| ()).map_err(transfer_to_link);
        self.check(r)
    }

    fn reopen(&mut self) -> Result<(), LinkError> {
        self.bus = None;
        let bus = Dxl2::open_with_buffers(
            &self.path,
            self.baud,
            vec![0; DXL2_BUFFER],
            vec![0; DXL2_BUFFER],
        )
        .map_err(|e| LinkError::Disconnected(e.to_string()))?;
        self.bus = Some(bus);
        Ok(())
    }

    fn port_name(&self) -> String {
        self.path.display().to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Error, ErrorKind};
    use std::path::Path;

    #[test]
    fn port_errors_are_one_line_and_say_what_to_do() {
        let p = Path::new("/dev/ttyUSB0");
        let msg = |e: Error| port_error(p, &e).to_string();
        assert_eq!(
            msg(Error::from(ErrorKind::PermissionDenied)),
            "serial port /dev/ttyUSB0: permission denied (add yourself to the `dialout` group, or check the device's mode)"
        );
        assert_eq!(
            msg(Error::from(ErrorKind::NotFound)),
            "serial port /dev/ttyUSB0: no such port (is the adapter plugged in?)"
        );
        assert!(msg(Error::from_raw_os_error(25)).contains("not a serial port"));
    }

    #[test]
    fn profiles_follow_the_rig_limits() {
        // 300 °/s = 50 rpm = 218 × 0.229 rpm; 3000 °/s² = 30000 rev/min² = 140 × 214.577.
        assert_eq!(profile_velocity_units(300.0), 218);
        assert_eq!(profile_acceleration_units(3000.0), 140);
        assert_eq!(
            profile_velocity_units(0.0),
            1,
            "never 0, which would mean unlimited"
        );
    }

    #[test]
    fn lost_port_errors_map_to_disconnected() {
        assert!(matches!(
            io_to_link(Error::from_raw_os_error(5)),
            LinkError::Disconnected(_)
        ));
        assert_eq!(
            io_to_link(Error::from(ErrorKind::TimedOut)),
            LinkError::Timeout
        );
    }
}
