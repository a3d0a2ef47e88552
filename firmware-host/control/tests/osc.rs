//! OSC against the control channel and a running output loop: every address in, garbage,
//! the access rules, beats/state/faults out, and the packet-to-torque-off latency on the
//! simulated XL430 bus.

use driver::bus::{BusError, FoundServo, ServoBus, ServoHealth, SimBus, SimBusOptions};
use driver::clock::{Clock, SystemClock};
use driver::output::testing::{FakeBus, FakeEvent};
use driver::output::{
    Accent, ControlEnd, EndReason, OutputConfig, OutputLoop, ShowControl, TimedTargets,
};
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
use show_control::osc::{OscConfig, OscServer};
use show_control::AccessError;
use std::net::{SocketAddr, UdpSocket};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn msg(addr: &str, args: Vec<OscType>) -> Vec<u8> {
    rosc::encoder::encode(&OscPacket::Message(OscMessage {
        addr: addr.into(),
        args,
    }))
    .expect("encodes")
}

fn local_server(control: &ShowControl, out: Option<SocketAddr>) -> OscServer {
    OscServer::start(
        OscConfig {
            listen: "127.0.0.1:0".parse().expect("addr"),
            allow: Vec::new(),
            out,
        },
        control.clone(),
    )
    .expect("server starts")
}

fn sender() -> UdpSocket {
    UdpSocket::bind("127.0.0.1:0").expect("sender socket")
}

/// Waits (bounded) until `cond` holds.
fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "timed out waiting: {what}"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn every_input_address_reaches_the_show() {
    let control = ShowControl::new();
    let server = local_server(&control, None);
    let to = server.local_addr();
    let s = sender();
    let mut n = 0;
    let mut send = |bytes: Vec<u8>| {
        s.send_to(&bytes, to).expect("send");
        n += 1;
        let want = n;
        wait_for("applied", || server.counts().applied == want);
    };
    send(msg("/mathdance/pause", vec![]));
    assert!(control.paused());
    send(msg("/mathdance/resume", vec![OscType::Float(1.0)]));
    assert!(!control.paused());
    // A button's release (0) is not a press.
    send(msg("/mathdance/pause", vec![OscType::Float(0.0)]));
    assert!(!control.paused());
    send(msg("/mathdance/pause", vec![OscType::Int(1)]));
    assert!(control.paused());
    send(msg("/mathdance/resume", vec![OscType::Bool(true)]));
    assert!(!control.paused());
    send(msg("/mathdance/accent", vec![OscType::Float(1.2)]));
    assert_eq!(control.accent(), Accent::new(1.0).unwrap());
    send(msg("/mathdance/accent", vec![OscType::Int(4)]));
    assert_eq!(control.accent().level(), 4);
    send(msg("/mathdance/energy", vec![OscType::Double(0.25)]));
    assert_eq!(control.energy(), 0.25);
    let name = music::genres::genre_name(2).expect("genre 2");
    send(msg("/mathdance/genre", vec![OscType::String(name.into())]));
    assert_eq!(control.genre(), Some(2));
    send(msg(
        "/mathdance/genre",
        vec![OscType::String("none".into())],
    ));
    assert_eq!(control.genre(), None);
    send(msg("/mathdance/stop", vec![]));
    assert!(control.stop_requested());
    // E-stop acts whatever the arguments (here a release value).
    send(msg("/mathdance/estop", vec![OscType::Float(0.0)]));
    assert!(control.estop_requested());
    let c = server.shutdown();
    assert_eq!((c.malformed, c.rejected, c.refused), (0, 0, 0), "{c:?}");
}

#[test]
fn garbage_is_counted_and_ignored_and_the_listener_keeps_working() {
    let control = ShowControl::new();
    let server = local_server(&control, None);
    let to = server.local_addr();
    let s = sender();
    let valid = msg("/mathdance/accent", vec![OscType::Float(2.0)]);
    let malformed: Vec<Vec<u8>> = vec![
        vec![],
        b"hello, rig".to_vec(),
        vec![0xff; 64],
        valid[..valid.len() - 3].to_vec(), // truncated
        b"#bundle\0".to_vec(),             // a bundle without its time tag
        (0..1500u32).map(|i| (i * 7919 % 251) as u8).collect(),
    ];
    for m in &malformed {
        s.send_to(m, to).expect("send");
    }
    let rejected = [
        msg("/mathdance/accent", vec![OscType::String("loud".into())]),
        msg("/mathdance/accent", vec![OscType::Float(9.0)]),
        msg("/mathdance/accent", vec![]),
        msg("/mathdance/energy", vec![OscType::Float(f32::NAN)]),
        msg("/mathdance/energy", vec![OscType::Float(1.5)]),
        msg(
            "/mathdance/genre",
            vec![OscType::String("polka-metal".into())],
        ),
        msg("/mathdance/genre", vec![OscType::Int(3)]),
        msg("/mathdance/pause", vec![OscType::String("yes".into())]),
        msg("/mathdance/dance-harder", vec![]),
        msg("/other/estop", vec![]),
    ];
    for m in &rejected {
        s.send_to(m, to).expect("send");
    }
    let total = (malformed.len() + rejected.len()) as u64;
    wait_for("all counted", || {
        let c = server.counts();
        c.malformed + c.rejected == total
    });
    let c = server.counts();
    assert_eq!(c.malformed, malformed.len() as u64, "{c:?}");
    assert_eq!(c.rejected, rejected.len() as u64, "{c:?}");
    assert_eq!(c.applied, 0);
    // Nothing changed…
    assert_eq!(control.accent(), Accent::DEFAULT);
    assert_eq!(control.energy(), 1.0);
    assert!(!control.estop_requested() && !control.stop_requested());
    // … and the listener still works, bundles included.
    let bundle = rosc::encoder::encode(&OscPacket::Bundle(OscBundle {
        timetag: OscTime::from((0, 1)),
        content: vec![
            OscPacket::Message(OscMessage {
                addr: "/mathdance/accent".into(),
                args: vec![OscType::Float(2.0)],
            }),
            OscPacket::Message(OscMessage {
                addr: "/mathdance/pause".into(),
                args: vec![],
            }),
        ],
    }))
    .expect("encodes");
    s.send_to(&bundle, to).expect("send");
    wait_for("bundle applied", || server.counts().applied == 2);
    assert_eq!(control.accent().level(), 2);
    assert!(control.paused());
}

#[test]
fn a_non_loopback_listener_without_allowed_senders_is_refused_in_one_line() {
    let err = OscServer::start(
        OscConfig {
            listen: "0.0.0.0:0".parse().expect("addr"),
            allow: Vec::new(),
            out: None,
        },
        ShowControl::new(),
    )
    .expect_err("refused");
    assert!(matches!(
        err,
        show_control::OscError::Access(AccessError::NotLoopback { .. })
    ));
    let text = err.to_string();
    assert!(!text.contains('\n'), "{text}");
    assert!(text.contains("--osc-allow"), "{text}");
}

#[test]
fn senders_not_allowed_are_refused() {
    // Linux routes all of 127/8 to lo: 127.0.0.2 is a second, distinct sender.
    let control = ShowControl::new();
    let server = OscServer::start(
        OscConfig {
            listen: "127.0.0.1:0".parse().expect("addr"),
            allow: vec!["127.0.0.2".parse().expect("ip")],
            out: None,
        },
        control.clone(),
    )
    .expect("starts");
    let to = server.local_addr();
    sender()
        .send_to(&msg("/mathdance/estop", vec![]), to)
        .expect("send");
    wait_for("refused", || server.counts().refused == 1);
    assert!(
        !control.estop_requested(),
        "a refused sender stopped the rig"
    );
    let allowed = UdpSocket::bind("127.0.0.2:0").expect("bind 127.0.0.2");
    allowed
        .send_to(&msg("/mathdance/pause", vec![]), to)
        .expect("send");
    wait_for("applied", || server.counts().applied == 1);
    assert!(control.paused());
}

/// Every OSC message a socket receives within `for_s`, until `stop` says so.
fn collect(sock: &UdpSocket, mut stop: impl FnMut(&[OscMessage]) -> bool) -> Vec<OscMessage> {
    sock.set_read_timeout(Some(Duration::from_millis(20)))
        .expect("timeout");
    let mut buf = [0u8; 2048];
    let mut got = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(10) && !stop(&got) {
        if let Ok((n, _)) = sock.recv_from(&mut buf) {
            if let Ok((_, OscPacket::Message(m))) = rosc::decoder::decode_udp(&buf[..n]) {
                got.push(m);
            }
        }
    }
    got
}

fn three_servo_rig() -> retarget::rig::Rig {
    driver::bus::sim::xl430_rig(3)
}

#[test]
fn beats_state_and_faults_go_out() {
    let out = UdpSocket::bind("127.0.0.1:0").expect("receiver");
    let control = ShowControl::new();
    let server = local_server(&control, Some(out.local_addr().expect("addr")));
    let clock: Arc<dyn Clock> = Arc::new(SystemClock::new());
    let (bus, h) = FakeBus::new(&[0.0; 3], clock.clone());
    h.state()
        .schedule
        .push((0.2, FakeEvent::HardwareError(2, 0x20)));
    let handle = OutputLoop::spawn(
        Box::new(bus),
        three_servo_rig(),
        clock,
        OutputConfig {
            control: Some(control.clone()),
            ..OutputConfig::default()
        },
    )
    .expect("loop");
    control.publish_beats(1);
    std::thread::sleep(Duration::from_millis(30));
    control.publish_beats(2);
    wait_for("the fault", || control.fault_count() > 0);
    sender()
        .send_to(&msg("/mathdance/estop", vec![]), server.local_addr())
        .expect("send");
    let got = collect(&out, |m| {
        m.iter()
            .any(|m| m.addr == "/mathdance/state" && m.args == [OscType::String("estop".into())])
    });
    let report = handle.wait().expect("report");
    assert_eq!(report.end, EndReason::EStop);
    let beats: Vec<&[OscType]> = got
        .iter()
        .filter(|m| m.addr == "/mathdance/beat")
        .map(|m| m.args.as_slice())
        .collect();
    assert_eq!(beats, [[OscType::Int(1)], [OscType::Int(2)]], "{got:?}");
    let states: Vec<String> = got
        .iter()
        .filter(|m| m.addr == "/mathdance/state")
        .filter_map(|m| match m.args.as_slice() {
            [OscType::String(s)] => Some(s.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(
        states.first().map(String::as_str),
        Some("starting"),
        "{states:?}"
    );
    assert_eq!(
        states.last().map(String::as_str),
        Some("estop"),
        "{states:?}"
    );
    let fault = got
        .iter()
        .find(|m| m.addr == "/mathdance/fault")
        .expect("a fault message");
    assert_eq!(
        fault.args,
        [
            OscType::Int(2),
            OscType::String("hardware error status 0x20".into())
        ]
    );
    let c = server.shutdown();
    assert!(c.sent >= 5 && c.send_errors == 0, "{c:?}");
}

/// The simulated XL430 bus, noting when a torque-off write has gone out.
struct TorqueWatch {
    inner: SimBus,
    off_at: Arc<Mutex<Option<Instant>>>,
}

impl TorqueWatch {
    fn note_off(&self) {
        if let Ok(mut t) = self.off_at.lock() {
            t.get_or_insert_with(Instant::now);
        }
    }
}

impl ServoBus for TorqueWatch {
    fn write_positions_deg(&mut self, targets_deg: &[f32]) -> Result<(), BusError> {
        self.inner.write_positions_deg(targets_deg)
    }
    fn read_positions_deg(&mut self, out: &mut [f32]) -> Result<(), BusError> {
        self.inner.read_positions_deg(out)
    }
    fn set_torque(&mut self, on: bool) -> Result<(), BusError> {
        let r = self.inner.set_torque(on);
        if !on && r.is_ok() {
            self.note_off();
        }
        r
    }
    fn torque_off_now(&mut self) -> Result<(), BusError> {
        let r = self.inner.torque_off_now();
        if r.is_ok() {
            self.note_off();
        }
        r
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
    fn describe(&self) -> String {
        self.inner.describe()
    }
}

/// One `/mathdance/estop` packet against a dancing 20-servo rig on the simulated XL430
/// bus (1 Mbit/s wire time) at 50 Hz: seconds from the send to the end of the torque-off
/// write.
fn packet_to_torque_off(offset: Duration) -> f64 {
    let rig =
        retarget::rig::Rig::from_source(retarget::rig_source::RigSource::Shipped("humanoid20"))
            .expect("rig");
    let clock: Arc<dyn Clock> = Arc::new(SystemClock::new());
    let off_at = Arc::new(Mutex::new(None));
    let bus = TorqueWatch {
        inner: SimBus::new(&rig, clock.clone(), SimBusOptions::default()).expect("sim bus"),
        off_at: off_at.clone(),
    };
    let control = ShowControl::new();
    let server = local_server(&control, None);
    let n = rig.servos.len();
    let handle = OutputLoop::spawn(
        Box::new(bus),
        &rig,
        clock.clone(),
        OutputConfig {
            control: Some(control.clone()),
            ..OutputConfig::default()
        },
    )
    .expect("loop");
    let tx = handle.sender();
    for k in 0..30 {
        let t = f64::from(k) / 30.0;
        let deg: Vec<f32> = (0..n)
            .map(|i| 5.0 * ((t * 3.0 + i as f64).sin() as f32))
            .collect();
        tx.try_send(TimedTargets::new(t, &deg).expect("fits"))
            .expect("room");
    }
    std::thread::sleep(Duration::from_millis(250) + offset);
    let s = sender();
    let packet = msg("/mathdance/estop", vec![OscType::Float(1.0)]);
    let sent = Instant::now();
    s.send_to(&packet, server.local_addr()).expect("send");
    let report = handle.wait().expect("report");
    assert_eq!(report.end, EndReason::EStop, "{report}");
    assert!(report.torque_off);
    assert_eq!(control.end(), ControlEnd::EStop);
    let off = off_at
        .lock()
        .ok()
        .and_then(|t| *t)
        .expect("torque-off written");
    off.duration_since(sent).as_secs_f64()
}

#[test]
fn an_estop_packet_turns_torque_off_on_the_simulated_bus_within_milliseconds() {
    let mut ms: Vec<f64> = (0..25u32)
        .map(|i| packet_to_torque_off(Duration::from_micros(u64::from(i * 797 % 20_000))) * 1e3)
        .collect();
    ms.sort_by(f64::total_cmp);
    let q = |q: f64| ms[((q * ms.len() as f64).ceil() as usize).clamp(1, ms.len()) - 1];
    eprintln!(
        "OSC /mathdance/estop → torque-off written (sim XL430 bus, 20 servos, 50 Hz): \
         median {:.3} ms, p99 {:.3} ms, max {:.3} ms over {} runs",
        q(0.5),
        q(0.99),
        ms[ms.len() - 1],
        ms.len()
    );
    assert!(ms[ms.len() - 1] < 100.0, "{ms:?}");
}
