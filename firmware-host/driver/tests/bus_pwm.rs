//! Maestro and SSC-32 buses write byte-exact frames to a serial port (a PTY here).

use driver::bus::pwm::PwmBus;
use driver::bus::ServoBus;
use retarget::rig::{Controller, Drive, FaultPolicy, JointGeometry, PwmKind, Rig, Servo};
use serial2::SerialPort;
use std::os::unix::io::AsRawFd;
use std::path::PathBuf;
use std::time::Duration;

fn pwm_rig(kind: PwmKind, channels: &[u8]) -> Rig {
    let servos = channels
        .iter()
        .enumerate()
        .map(|(i, &ch)| Servo {
            id: i as u8 + 1,
            name: format!("ch{ch}"),
            controller: Controller::Pwm {
                kind,
                channel: ch,
                us_per_deg: 10.0,
                center_us: 1500.0,
            },
            zero_offset_deg: 0.0,
            direction: 1.0,
            min_deg: -60.0,
            max_deg: 60.0,
            max_vel_deg_s: 300.0,
            max_acc_deg_s2: 3000.0,
            drive: Drive::None,
            geometry: JointGeometry::default(),
        })
        .collect();
    Rig {
        name: "pwm".into(),
        servos,
        actuator_latency_ms: 0.0,
        on_fault: FaultPolicy::Drop,
        poses: [("rest".to_string(), vec![0.0; channels.len()])].into(),
        source: PathBuf::from("<test>"),
        urdf: None,
        ..Rig::default()
    }
}

/// A PTY pair: the master end the test reads, and the slave path the bus opens.
fn pty() -> (SerialPort, SerialPort, PathBuf) {
    let (mut master, slave) = SerialPort::pair().unwrap();
    master.set_read_timeout(Duration::from_millis(500)).unwrap();
    let path = std::fs::read_link(format!("/proc/self/fd/{}", slave.as_raw_fd())).unwrap();
    (master, slave, path)
}

fn read_n(master: &SerialPort, n: usize) -> Vec<u8> {
    let mut got = Vec::new();
    let mut buf = [0u8; 256];
    while got.len() < n {
        let k = master.read(&mut buf).unwrap();
        got.extend_from_slice(&buf[..k]);
    }
    got
}

#[test]
fn maestro_bus_sends_set_multiple_targets_in_quarter_microseconds() {
    let (master, _slave, path) = pty();
    // Rig order 4, 3, 9: channels 3-4 form one 0x9F block, 9 gets a 0x84.
    let rig = pwm_rig(PwmKind::Maestro, &[4, 3, 9]);
    let mut bus = PwmBus::open(PwmKind::Maestro, &path, 115_200, &rig, "maestro:test").unwrap();
    // ch4 → 0° = 1500 µs = 6000; ch3 → −50° = 1000 µs = 4000; ch9 → +200° clamps to +60° = 2100 µs = 8400.
    bus.write_positions_deg(&[0.0, -50.0, 200.0]).unwrap();
    let got = read_n(&master, 11);
    assert_eq!(
        got,
        vec![0x9F, 0x02, 0x03, 0x20, 0x1F, 0x70, 0x2E, 0x84, 0x09, 0x50, 0x41]
    );
    let mut out = [0.0f32; 3];
    bus.read_positions_deg(&mut out).unwrap();
    assert_eq!(out, [0.0, -50.0, 60.0], "last commanded, clamped");
    bus.set_torque(false).unwrap();
    assert_eq!(
        read_n(&master, 11),
        vec![0x9F, 0x02, 0x03, 0, 0, 0, 0, 0x84, 0x09, 0, 0]
    );
}

#[test]
fn ssc32_bus_sends_one_group_move() {
    let (master, _slave, path) = pty();
    let rig = pwm_rig(PwmKind::Ssc32, &[5, 10]);
    let mut bus = PwmBus::open(PwmKind::Ssc32, &path, 115_200, &rig, "ssc32:test").unwrap();
    bus.write_positions_deg(&[10.0, -75.0]).unwrap();
    let expected = b"#5P1600#10P900\r";
    assert_eq!(read_n(&master, expected.len()), expected.to_vec());
    bus.set_torque(false).unwrap();
    assert_eq!(read_n(&master, 8), b"#5L#10L\r".to_vec());
}

#[test]
fn a_dynamixel_servo_on_a_pwm_bus_is_refused() {
    let (_master, _slave, path) = pty();
    let rig = driver::bus::sim::xl430_rig(1);
    let err = PwmBus::open(PwmKind::Maestro, &path, 115_200, &rig, "maestro:x").unwrap_err();
    assert!(
        err.to_string()
            .contains("servo `servo_1` is a dynamixel XL430-W250 servo"),
        "{err}"
    );
    let rig = pwm_rig(PwmKind::Maestro, &[2, 2]);
    let err = PwmBus::open(PwmKind::Maestro, &path, 115_200, &rig, "maestro:x").unwrap_err();
    assert!(err.to_string().contains("share channel 2"), "{err}");
}
