//! The simulated rig served on a pseudo-terminal, driven by the real `dynamixel2` client
//! exactly as hardware would be.

use driver::bus::sim::pty::PtyServer;
use driver::bus::sim::{lock, SharedDevice};
use driver::bus::sim::{xl430_rig, FaultSpec, SimDevice};
use driver::bus::sim_bus::sim_servos_for_rig;
use driver::bus::{open_bus, BusError, BusSpec, ServoBus};
use driver::clock::{Clock, SystemClock};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

struct Rigged {
    server: PtyServer,
    link: PathBuf,
    _dir: tempfile::TempDir,
    clock: Arc<dyn Clock>,
}

fn serve(n: usize, faults: &str, baud: Option<u32>) -> Rigged {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("bus");
    let clock: Arc<dyn Clock> = Arc::new(SystemClock::new());
    let servos = sim_servos_for_rig(&xl430_rig(n)).unwrap();
    let device: SharedDevice = Arc::new(Mutex::new(
        SimDevice::new(
            &servos,
            FaultSpec::parse(faults).unwrap(),
            clock.clone(),
            baud,
        )
        .unwrap(),
    ));
    let server = PtyServer::start(device, &link).unwrap();
    Rigged {
        server,
        link,
        _dir: dir,
        clock,
    }
}

fn open(r: &Rigged, n: usize) -> Result<Box<dyn ServoBus>, BusError> {
    let spec = BusSpec::parse(&format!("sim:{}@1000000", r.link.display())).unwrap();
    open_bus(&spec, &xl430_rig(n), r.clock.clone())
}

#[test]
fn twenty_servo_sync_write_and_read_round_trip_over_a_pty() {
    let r = serve(20, "", Some(1_000_000));
    let mut bus = open(&r, 20).unwrap();
    bus.set_torque(true).unwrap();
    let targets: Vec<f32> = (0..20).map(|i| -45.0 + 4.5 * i as f32).collect();
    bus.write_positions_deg(&targets).unwrap();
    // At 300 °/s the 45° moves finish within 0.3 s.
    std::thread::sleep(Duration::from_millis(500));
    // Goals landed in every servo's control table (one sync write, no status back).
    {
        let d = lock(r.server.device());
        for (i, s) in d.servos().iter().enumerate() {
            let expect = (2048.0 + targets[i] * 4096.0 / 360.0).round() as i64;
            assert_eq!(s.goal_ticks(), expect, "servo {}", s.id());
            assert!(s.torque_enabled());
        }
    }
    let mut out = vec![0.0f32; 20];
    // On a heavily loaded CI box an answer can miss its 34 ms window; allow two retries
    // (a timeout, unlike a CRC error, can come from scheduling alone).
    for _ in 0..3 {
        bus.read_positions_deg(&mut out).unwrap();
        if out.iter().all(|o| !o.is_nan()) {
            break;
        }
    }
    for (o, t) in out.iter().zip(&targets) {
        assert!((o - t).abs() < 0.1, "read {o}, wanted {t}");
    }
    assert!(bus
        .health()
        .iter()
        .all(|h| h.responding && h.crc_errors == 0));
    let found = bus.scan().unwrap();
    assert_eq!(found.len(), 20);
    assert!(found.iter().all(|f| f.model_number == 1060));
}

#[test]
fn a_dead_servo_is_a_missing_servo_at_open_and_timeouts_later() {
    let r = serve(3, "dead=2", None);
    let err = open(&r, 3).err().expect("servo 2 is dead");
    assert!(
        err.to_string()
            .contains("servo `servo_2` (id 2) does not answer"),
        "{err}"
    );

    let r = serve(3, "dead=2@0.3s", None);
    let mut bus = open(&r, 3).unwrap();
    std::thread::sleep(Duration::from_millis(350));
    let mut out = [0.0f32; 3];
    bus.read_positions_deg(&mut out).unwrap();
    assert!(
        out[1].is_nan() && !out[0].is_nan() && !out[2].is_nan(),
        "{out:?}"
    );
    let h = bus.health();
    assert_eq!((h[1].timeouts, h[1].responding), (1, false));
    assert_eq!(h[0].timeouts + h[2].timeouts, 0);
}

#[test]
fn dropped_and_corrupted_statuses_are_counted_per_servo() {
    let r = serve(4, "drop=0.2,corrupt=0.2,seed=3", None);
    // Opening pings every servo; with 40 % bad answers retry until it gets through.
    let mut bus = (0..100)
        .find_map(|_| open(&r, 4).ok())
        .expect("the bus opens within 100 tries");
    let mut out = [0.0f32; 4];
    for _ in 0..30 {
        bus.read_positions_deg(&mut out).unwrap();
    }
    let timeouts: u64 = bus.health().iter().map(|h| h.timeouts).sum();
    let crcs: u64 = bus.health().iter().map(|h| h.crc_errors).sum();
    let stats = lock(r.server.device()).stats().clone();
    assert!(timeouts > 0 && crcs > 0, "timeouts {timeouts}, crc {crcs}");
    // Every fault the device injected during the reads shows up on the host; the open's
    // pings may have eaten a few more.
    assert!(
        timeouts <= stats.dropped && crcs <= stats.corrupted,
        "{stats:?}"
    );
}

#[test]
fn an_unplugged_port_fails_then_reconnects_within_a_second_of_coming_back() {
    let r = serve(2, "unplug=0.4s+0.5s", None);
    let mut bus = open(&r, 2).unwrap();
    let mut out = [0.0f32; 2];
    let start = Instant::now();
    // Until the unplug everything works.
    bus.read_positions_deg(&mut out).unwrap();
    let mut saw_disconnect = false;
    let mut back_at = None;
    while start.elapsed() < Duration::from_secs(4) {
        match bus.read_positions_deg(&mut out) {
            Ok(()) if !out[0].is_nan() && saw_disconnect => {
                back_at = Some(start.elapsed());
                break;
            }
            Ok(()) => {}
            Err(BusError::Disconnected { .. }) => {
                saw_disconnect = true;
                while bus.reconnect().is_err() && start.elapsed() < Duration::from_secs(4) {
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
            Err(e) => panic!("unexpected {e}"),
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(saw_disconnect, "the unplug was never seen");
    let back = back_at.expect("never reconnected");
    // The port returns at 0.9 s; reconnected within 1 s of that.
    assert!(back < Duration::from_millis(1900), "back after {back:?}");
    assert_eq!(r.server.replug_count(), 1);
}

#[test]
fn an_overloaded_servo_reports_its_hardware_error_and_can_be_rebooted() {
    // Obstacle at 2150 ticks (~9°) on servo 1.
    let r = serve(1, "stall=1@2150", None);
    let mut bus = open(&r, 1).unwrap();
    bus.set_torque(true).unwrap();
    bus.write_positions_deg(&[30.0]).unwrap();
    std::thread::sleep(Duration::from_millis(800));
    let mut out = [0.0f32; 1];
    bus.read_positions_deg(&mut out).unwrap();
    assert!(
        (out[0] - 102.0 * 360.0 / 4096.0).abs() < 0.2,
        "stopped at the obstacle: {}",
        out[0]
    );
    assert_eq!(bus.health()[0].hardware_error, 0x20, "overload bit");
    bus.reboot(0).unwrap();
    assert_eq!(bus.health()[0].hardware_error, 0);
    assert_eq!(
        lock(r.server.device()).servo(1).unwrap().hardware_error(),
        0
    );
}

#[test]
fn missing_port_and_stopped_server_give_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let spec = BusSpec::parse(&format!("dxl:{}/nope@1000000", dir.path().display())).unwrap();
    let err = open_bus(&spec, &xl430_rig(1), Arc::new(SystemClock::new()))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("no such port"), "{err}");
    assert!(!err.contains('\n'));

    // A regular file is not a serial port.
    let file = dir.path().join("plain");
    std::fs::write(&file, b"").unwrap();
    let spec = BusSpec::parse(&format!("dxl:{}", file.display())).unwrap();
    let err = open_bus(&spec, &xl430_rig(1), Arc::new(SystemClock::new()))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("not a serial port"), "{err}");

    let r = serve(1, "", None);
    let link = r.link.clone();
    r.server.stop();
    assert!(!link.exists(), "stop removes the link");
}

#[test]
fn a_port_without_permission_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ttyLOCKED");
    std::fs::write(&path, b"").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o000)).unwrap();
    if std::fs::File::open(&path).is_ok() {
        // Running as root: permissions do not apply. The message itself is pinned by the
        // unit test `port_errors_are_one_line_and_say_what_to_do`.
        eprintln!("skipped: running as root");
        return;
    }
    let spec = BusSpec::parse(&format!("dxl:{}", path.display())).unwrap();
    let err = open_bus(&spec, &xl430_rig(1), Arc::new(SystemClock::new()))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("permission denied"), "{err}");
}
