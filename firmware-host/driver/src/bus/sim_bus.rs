//! The in-process simulated bus (`--bus sim`): a [`DxlBus`] whose link passes real
//! Protocol 2.0 bytes to a [`SimDevice`] in memory — no PTY, but the same encoder, parser,
//! CRC checks and faults as over a serial line, so a corrupted status is a CRC error here
//! exactly as it is on the wire.
//!
//! With `timing` on, every transaction takes the time it would on the wire (instruction
//! bytes, return delays, status bytes, 34 ms for each answer that never comes) on the
//! bus's [`Clock`]: a [`crate::clock::SimClock`] jumps forward, a
//! [`crate::clock::SystemClock`] really waits.

use crate::bus::dynamixel::{rig_tick_range, DxlBus};
use crate::bus::link::{DxlLink, LinkError, StatusReply};
use crate::bus::sim::{
    lock, DeviceStats, FaultSpec, PhysicsSummary, Reply, SharedDevice, SimDevice, SimServoConfig,
};
use crate::bus::{BusError, FoundServo, ServoBus, ServoHealth};
use crate::clock::Clock;
use retarget::rig::{Controller, Rig};
use servo_protocol::packet::{encode_instruction, FrameError, PacketParser};
use servo_protocol::{instruction as ins, BROADCAST_ID};
use std::sync::{Arc, Mutex};

/// How long a host waits for a status that never comes (the ROBOTIS SDK's 34 ms).
pub const STATUS_TIMEOUT_S: f64 = 0.034;

const CAP: usize = crate::bus::sim::device::PACKET_CAP;

/// Options of the in-process simulated bus.
#[derive(Debug, Clone, PartialEq)]
pub struct SimBusOptions {
    /// Baud rate for wire time (`None`: bytes are instantaneous).
    pub baud: Option<u32>,
    /// Faults to inject.
    pub faults: FaultSpec,
    /// Whether transactions take their wire time on the clock.
    pub timing: bool,
    /// Return Delay Time of every servo in µs (the XL430's factory value is 500; many
    /// rigs set 0 to shorten sync reads).
    pub return_delay_us: u32,
}

impl Default for SimBusOptions {
    fn default() -> Self {
        Self {
            baud: Some(1_000_000),
            faults: FaultSpec::none(),
            timing: true,
            return_delay_us: 500,
        }
    }
}

/// The rig as the simulator sees it: Dynamixel servos stay as they are; a PWM servo is
/// stood in for by an XL430 twin with the same id, name, limits, offset and direction, so
/// `--bus sim` works for hobby-servo rigs too (angles in and out are the same degrees).
pub fn sim_rig(rig: &Rig) -> Rig {
    let mut twin = rig.clone();
    for s in &mut twin.servos {
        if matches!(s.controller, Controller::Pwm { .. }) {
            s.controller = Controller::Dynamixel {
                model: "XL430-W250".into(),
                ticks_per_rev: 4096,
                center_ticks: 2048,
            };
        }
    }
    twin
}

/// The simulated servos for a rig: one XL430 per rig servo (see [`sim_rig`]), its
/// position limits set to the rig's joint limits (in ticks), resting at the rest pose,
/// lagging its goal by the rig's declared actuator latency.
pub fn sim_servos_for_rig(rig: &Rig) -> Result<Vec<SimServoConfig>, BusError> {
    let rig = sim_rig(rig);
    let rest = rig.rest_pose_deg();
    rig.servos
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let (lo, hi) = rig_tick_range(s);
            let (lo, hi) = (lo.clamp(0, 4095), hi.clamp(0, 4095));
            if lo >= hi {
                return Err(BusError::BadSpec {
                    spec: "sim".into(),
                    reason: format!(
                        "servo `{}`: limits {}..{}° do not fit an XL430's 0..4095 ticks",
                        s.name, s.min_deg, s.max_deg
                    ),
                });
            }
            let rest_deg = rest.get(i).copied().unwrap_or(0.0);
            let start = s.deg_to_raw(s.clamp_deg(rest_deg)).round() as i32;
            Ok(SimServoConfig {
                id: s.id,
                min_ticks: lo,
                max_ticks: hi,
                initial_ticks: start.clamp(lo, hi),
                response_lag_s: f64::from(rig.actuator_latency_ms.max(0.0)) / 1e3,
            })
        })
        .collect()
}

/// A [`DxlLink`] into an in-memory [`SimDevice`].
pub struct MemLink {
    device: SharedDevice,
    clock: Arc<dyn Clock>,
    timing: bool,
    parser: PacketParser<CAP>,
    tx: heapless::Vec<u8, CAP>,
    connected: bool,
}

impl std::fmt::Debug for MemLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MemLink")
            .field("timing", &self.timing)
            .field("connected", &self.connected)
            .finish()
    }
}

/// What came back for one expected id.
enum Answer {
    Reply(StatusReply),
    Error(LinkError),
}

impl MemLink {
    /// A link into `device`, timing transactions on `clock` when `timing` is set.
    pub fn new(device: SharedDevice, clock: Arc<dyn Clock>, timing: bool) -> Self {
        Self {
            device,
            clock,
            timing,
            parser: PacketParser::new(),
            tx: heapless::Vec::new(),
            connected: true,
        }
    }

    /// The device behind the link.
    pub fn device(&self) -> &SharedDevice {
        &self.device
    }

    /// Sends one instruction and collects the answers of `expect` ids (empty: none;
    /// `None`: whoever answers, as for a broadcast ping).
    fn transact(
        &mut self,
        id: u8,
        instr: u8,
        params: &[u8],
        expect: Option<&[u8]>,
    ) -> Result<Vec<(u8, Answer)>, LinkError> {
        if !self.connected {
            return Err(LinkError::Disconnected("port closed".into()));
        }
        encode_instruction(id, instr, params, &mut self.tx)
            .map_err(|e| LinkError::Other(e.to_string()))?;
        let t0 = self.clock.now_s();
        let (replies, wire_in): (Vec<Reply>, f64) = {
            let mut dev = lock(&self.device);
            if dev.unplugged() {
                self.connected = false;
                return Err(LinkError::Disconnected("port vanished".into()));
            }
            let wire_in = dev.wire_s(self.tx.len());
            (dev.receive(&self.tx), wire_in)
        };
        self.parser.clear();
        let mut got: Vec<(u8, Answer)> = Vec::with_capacity(replies.len());
        let mut last_done = 0.0f64;
        for r in &replies {
            last_done = last_done.max(r.done_after_s);
            let mut rest: &[u8] = &r.bytes;
            while !rest.is_empty() {
                let n = self.parser.push(rest);
                rest = &rest[n..];
                while let Some(p) = self.parser.next_packet() {
                    match p {
                        Ok(p) if p.is_status() => {
                            let err = p.error() & 0x7F;
                            let alert = p.error() & 0x80 != 0;
                            let a = if err != 0 {
                                Answer::Error(LinkError::Status(err))
                            } else {
                                Answer::Reply(StatusReply {
                                    id: p.id,
                                    alert,
                                    data: p.data().to_vec(),
                                })
                            };
                            got.push((p.id, a));
                        }
                        Ok(_) => {}
                        Err(FrameError::Crc { id, .. }) => {
                            got.push((id, Answer::Error(LinkError::Crc)))
                        }
                        Err(_) => {}
                    }
                }
                if n == 0 {
                    self.parser.clear();
                }
            }
        }
        let missing = match expect {
            Some(ids) => ids
                .iter()
                .filter(|&&i| !got.iter().any(|(g, _)| *g == i))
                .count(),
            None => 0,
        };
        if self.timing {
            let scan_wait = if expect.is_none() {
                STATUS_TIMEOUT_S
            } else {
                0.0
            };
            let total = wire_in + last_done + missing as f64 * STATUS_TIMEOUT_S + scan_wait;
            self.clock.sleep_until(t0 + total);
        }
        Ok(got)
    }

    fn single(&mut self, id: u8, instr: u8, params: &[u8]) -> Result<StatusReply, LinkError> {
        let got = self.transact(id, instr, params, Some(&[id]))?;
        match got.into_iter().find(|(g, _)| *g == id) {
            Some((_, Answer::Reply(r))) => Ok(r),
            Some((_, Answer::Error(e))) => Err(e),
            None => Err(LinkError::Timeout),
        }
    }
}

impl DxlLink for MemLink {
    fn ping(&mut self, id: u8) -> Result<(u16, u8), LinkError> {
        let r = self.single(id, ins::PING, &[])?;
        if r.data.len() != 3 {
            return Err(LinkError::Crc);
        }
        Ok((u16::from_le_bytes([r.data[0], r.data[1]]), r.data[2]))
    }

    fn scan(&mut self) -> Result<Vec<FoundServo>, LinkError> {
        let got = self.transact(BROADCAST_ID, ins::PING, &[], None)?;
        let mut found: Vec<FoundServo> = got
            .into_iter()
            .filter_map(|(id, a)| match a {
                Answer::Reply(r) if r.data.len() == 3 => Some(FoundServo {
                    id,
                    model_number: u16::from_le_bytes([r.data[0], r.data[1]]),
                    firmware: Some(r.data[2]),
                }),
                _ => None,
            })
            .collect();
        found.sort_by_key(|f| f.id);
        Ok(found)
    }

    fn read(&mut self, id: u8, address: u16, len: u16) -> Result<StatusReply, LinkError> {
        let mut p = [0u8; 4];
        p[..2].copy_from_slice(&address.to_le_bytes());
        p[2..].copy_from_slice(&len.to_le_bytes());
        let r = self.single(id, ins::READ, &p)?;
        if r.data.len() != len as usize {
            return Err(LinkError::Crc);
        }
        Ok(r)
    }

    fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<StatusReply, LinkError> {
        let mut p = Vec::with_capacity(2 + data.len());
        p.extend_from_slice(&address.to_le_bytes());
        p.extend_from_slice(data);
        self.single(id, ins::WRITE, &p)
    }

    fn sync_write(&mut self, address: u16, len: u16, entries: &[u8]) -> Result<(), LinkError> {
        let mut p: heapless::Vec<u8, CAP> = heapless::Vec::new();
        p.extend_from_slice(&address.to_le_bytes())
            .and_then(|_| p.extend_from_slice(&len.to_le_bytes()))
            .and_then(|_| p.extend_from_slice(entries))
            .map_err(|_| LinkError::Other("sync write too long".into()))?;
        self.transact(BROADCAST_ID, ins::SYNC_WRITE, &p, Some(&[]))
            .map(|_| ())
    }

    fn sync_read(
        &mut self,
        address: u16,
        len: u16,
        ids: &[u8],
        on_reply: &mut dyn FnMut(usize, Result<StatusReply, LinkError>),
    ) -> Result<(), LinkError> {
        let mut p: heapless::Vec<u8, CAP> = heapless::Vec::new();
        p.extend_from_slice(&address.to_le_bytes())
            .and_then(|_| p.extend_from_slice(&len.to_le_bytes()))
            .and_then(|_| p.extend_from_slice(ids))
            .map_err(|_| LinkError::Other("sync read too long".into()))?;
        let mut got = self.transact(BROADCAST_ID, ins::SYNC_READ, &p, Some(ids))?;
        for (i, &id) in ids.iter().enumerate() {
            let r = match got.iter().position(|(g, _)| *g == id) {
                Some(k) => match got.swap_remove(k).1 {
                    Answer::Reply(r) if r.data.len() == len as usize => Ok(r),
                    Answer::Reply(_) => Err(LinkError::Crc),
                    Answer::Error(e) => Err(e),
                },
                None => Err(LinkError::Timeout),
            };
            on_reply(i, r);
        }
        Ok(())
    }

    fn reboot(&mut self, id: u8) -> Result<(), LinkError> {
        self.single(id, ins::REBOOT, &[]).map(|_| ())
    }

    fn reopen(&mut self) -> Result<(), LinkError> {
        if lock(&self.device).unplugged() {
            self.connected = false;
            return Err(LinkError::Disconnected("port still gone".into()));
        }
        self.connected = true;
        Ok(())
    }

    fn port_name(&self) -> String {
        "sim".into()
    }
}

/// The in-process simulated bus: a rig's XL430s, emulated, behind [`ServoBus`].
pub struct SimBus {
    inner: DxlBus<MemLink>,
    device: SharedDevice,
}

impl std::fmt::Debug for SimBus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimBus").field("bus", &self.inner).finish()
    }
}

impl SimBus {
    /// Emulates one XL430-W250 per rig servo (ids, limits and rest pose from the rig) and
    /// binds the rig to them.
    pub fn new(rig: &Rig, clock: Arc<dyn Clock>, opts: SimBusOptions) -> Result<Self, BusError> {
        Self::new_named(rig, clock, opts, "sim")
    }

    /// As [`SimBus::new`], the bus described as `scheme` (`physics` for the physics rig,
    /// whose plant is set on the device after).
    pub fn new_named(
        rig: &Rig,
        clock: Arc<dyn Clock>,
        opts: SimBusOptions,
        scheme: &str,
    ) -> Result<Self, BusError> {
        let servos = sim_servos_for_rig(rig)?;
        let mut device = SimDevice::new(&servos, opts.faults.clone(), clock.clone(), opts.baud)
            .map_err(|e| BusError::BadSpec {
                spec: "sim".into(),
                reason: e.to_string(),
            })?;
        device.set_imu(rig.imu);
        let delay_units = i64::from((opts.return_delay_us / 2).min(254));
        for c in &servos {
            if let Some(s) = device.servo_mut(c.id) {
                s.table_mut().set_at(
                    crate::bus::sim::control_table::addr::RETURN_DELAY_TIME,
                    delay_units,
                );
            }
        }
        Self::with_device_named(
            rig,
            Arc::new(Mutex::new(device)),
            clock,
            opts.timing,
            scheme,
        )
    }

    /// Binds `rig` to an existing device (e.g. one with more or fewer servos than the rig,
    /// to test missing ids).
    pub fn with_device(
        rig: &Rig,
        device: SharedDevice,
        clock: Arc<dyn Clock>,
        timing: bool,
    ) -> Result<Self, BusError> {
        Self::with_device_named(rig, device, clock, timing, "sim")
    }

    fn with_device_named(
        rig: &Rig,
        device: SharedDevice,
        clock: Arc<dyn Clock>,
        timing: bool,
        scheme: &str,
    ) -> Result<Self, BusError> {
        let spec = {
            let d = lock(&device);
            let mut s = scheme.to_string();
            if let Some(b) = d.baud() {
                s.push_str(&format!("@{b}"));
            }
            if !d.faults().is_empty() {
                s.push_str(&format!("+{}", d.faults()));
            }
            s
        };
        let link = MemLink::new(device.clone(), clock, timing);
        let inner = DxlBus::open(link, &sim_rig(rig), &spec)?;
        Ok(Self { inner, device })
    }

    /// The simulated servos (inspect positions, torque, errors; or push them around).
    pub fn device(&self) -> &SharedDevice {
        &self.device
    }

    /// The device's fault and traffic counters.
    pub fn device_stats(&self) -> DeviceStats {
        lock(&self.device).stats().clone()
    }

    /// The goal in ticks a joint angle maps to for rig servo `index` (after clamping).
    pub fn goal_ticks(&self, index: usize, deg: f32) -> Option<i32> {
        self.inner.goal_ticks(index, deg)
    }
}

impl ServoBus for SimBus {
    fn write_positions_deg(&mut self, targets_deg: &[f32]) -> Result<(), BusError> {
        self.inner.write_positions_deg(targets_deg)
    }
    fn read_gyro_rad_s(&mut self) -> Result<Option<glam::Vec3>, BusError> {
        self.inner.read_gyro_rad_s()
    }
    fn read_positions_deg(&mut self, out: &mut [f32]) -> Result<(), BusError> {
        self.inner.read_positions_deg(out)
    }
    fn set_torque(&mut self, on: bool) -> Result<(), BusError> {
        self.inner.set_torque(on)
    }
    fn torque_off_now(&mut self) -> Result<(), BusError> {
        self.inner.torque_off_now()
    }
    fn scan(&mut self) -> Result<Vec<FoundServo>, BusError> {
        self.inner.scan()
    }
    fn health(&self) -> &[ServoHealth] {
        self.inner.health()
    }
    fn reconnect(&mut self) -> Result<(), BusError> {
        self.inner.reconnect()
    }
    fn reboot(&mut self, servo_index: usize) -> Result<(), BusError> {
        self.inner.reboot(servo_index)
    }
    fn extra_telemetry_columns(&self) -> &'static [&'static str] {
        lock(&self.device)
            .plant()
            .map_or(&[], |p| p.telemetry_columns())
    }

    fn extra_telemetry(&self, out: &mut [f32]) {
        if let Some(p) = lock(&self.device).plant() {
            p.telemetry(out);
        }
    }

    fn physics_summary(&self) -> Option<PhysicsSummary> {
        lock(&self.device).plant().map(|p| p.summary())
    }

    fn describe(&self) -> String {
        self.inner.describe()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::sim::xl430_rig;
    use crate::clock::SimClock;

    fn bus(n: usize, faults: &str) -> (SimBus, SimClock) {
        let clock = SimClock::new();
        let opts = SimBusOptions {
            faults: FaultSpec::parse(faults).unwrap(),
            ..SimBusOptions::default()
        };
        let b = SimBus::new(&xl430_rig(n), Arc::new(clock.clone()), opts).unwrap();
        (b, clock)
    }

    #[test]
    fn write_then_read_back_after_the_servos_move() {
        let (mut b, clock) = bus(4, "");
        b.set_torque(true).unwrap();
        b.write_positions_deg(&[10.0, -20.0, 45.0, 0.0]).unwrap();
        clock.advance(2.0);
        let mut out = [0.0f32; 4];
        b.read_positions_deg(&mut out).unwrap();
        for (o, t) in out.iter().zip([10.0, -20.0, 45.0, 0.0]) {
            assert!((o - t).abs() < 0.1, "{o} vs {t}");
        }
        assert!(b.health().iter().all(|h| h.responding && h.timeouts == 0));
    }

    #[test]
    fn targets_beyond_the_rig_limits_are_clamped_before_encoding() {
        let (mut b, clock) = bus(1, "");
        b.set_torque(true).unwrap();
        b.write_positions_deg(&[500.0]).unwrap();
        clock.advance(3.0);
        let goal = lock(b.device()).servo(1).unwrap().goal_ticks();
        // +90° = 2048 + 1024 ticks, rounded inward.
        assert_eq!(goal, 3072);
        assert_eq!(b.goal_ticks(0, f32::NAN), Some(2048));
    }

    #[test]
    fn sync_write_of_20_servos_takes_1_14_ms_of_wire_time() {
        let (mut b, clock) = bus(20, "");
        let t0 = clock.now_s();
        b.write_positions_deg(&[0.0; 20]).unwrap();
        let dt = clock.now_s() - t0;
        assert!((dt - 1.14e-3).abs() < 1e-6, "took {dt}");
    }

    #[test]
    fn a_rig_id_missing_from_the_bus_is_a_clear_error() {
        let clock: Arc<dyn Clock> = Arc::new(SimClock::new());
        let dev = SimDevice::new(
            &[SimServoConfig::centred(1)],
            FaultSpec::none(),
            clock.clone(),
            None,
        )
        .unwrap();
        let err = SimBus::with_device(&xl430_rig(2), Arc::new(Mutex::new(dev)), clock, false)
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "servo `servo_2` (id 2) does not answer on sim"
        );
    }

    #[test]
    fn a_pwm_rig_runs_on_xl430_twins() {
        let mut rig = xl430_rig(2);
        for (i, s) in rig.servos.iter_mut().enumerate() {
            s.controller = Controller::Pwm {
                kind: retarget::rig::PwmKind::Maestro,
                channel: i as u8,
                us_per_deg: 10.0,
                center_us: 1500.0,
            };
            s.direction = -1.0;
        }
        let clock = SimClock::new();
        let mut b = SimBus::new(&rig, Arc::new(clock.clone()), SimBusOptions::default()).unwrap();
        b.set_torque(true).unwrap();
        b.write_positions_deg(&[30.0, -45.0]).unwrap();
        clock.advance(2.0);
        let mut out = [0.0f32; 2];
        b.read_positions_deg(&mut out).unwrap();
        assert!(
            (out[0] - 30.0).abs() < 0.1 && (out[1] + 45.0).abs() < 0.1,
            "{out:?}"
        );
        // direction −1: +30° is below the twin's centre.
        assert!(lock(b.device()).servo(1).unwrap().goal_ticks() < 2048);
    }

    #[test]
    fn scan_lists_every_servo_with_its_model() {
        let (mut b, _) = bus(3, "");
        let found = b.scan().unwrap();
        assert_eq!(
            found.iter().map(|f| f.id).collect::<Vec<_>>(),
            vec![1, 2, 3]
        );
        assert!(found.iter().all(|f| f.model_number == 1060));
    }
}
