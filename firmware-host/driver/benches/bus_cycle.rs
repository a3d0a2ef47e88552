//! One servo-bus cycle (sync write of 20 goals + sync read of 20 positions):
//! over a PTY with the real `dynamixel2` client, and in-process; plus the simulated wire
//! time of a 20-servo sync write against the computed 1.14 ms at 1 Mbit/s.
//!
//! Besides criterion's estimates, each benchmark prints the median and p99 of the
//! individual cycles it timed.

use criterion::{criterion_group, criterion_main, Criterion};
use driver::bus::sim::lock;
use driver::bus::sim::pty::PtyServer;
use driver::bus::sim::{control_table::addr, xl430_rig, FaultSpec, SimDevice};
use driver::bus::sim_bus::sim_servos_for_rig;
use driver::bus::{open_bus, BusSpec, ServoBus, SimBus, SimBusOptions};
use driver::clock::{Clock, SimClock, SystemClock};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const N: usize = 20;

fn percentiles(name: &str, mut v: Vec<Duration>) {
    if v.is_empty() {
        return;
    }
    v.sort();
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    eprintln!(
        "{name}: {} cycles, median {:.3} ms, p99 {:.3} ms",
        v.len(),
        at(0.5).as_secs_f64() * 1e3,
        at(0.99).as_secs_f64() * 1e3
    );
}

fn cycle(bus: &mut dyn ServoBus, k: u64, out: &mut [f32]) {
    let a = (k % 90) as f32 - 45.0;
    let targets = [a; N];
    bus.write_positions_deg(&targets).unwrap();
    bus.read_positions_deg(out).unwrap();
}

fn bench_pty(c: &mut Criterion, name: &str, baud: Option<u32>, return_delay_2us: i64) {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("bus");
    let clock: Arc<dyn Clock> = Arc::new(SystemClock::new());
    let rig = xl430_rig(N);
    let servos = sim_servos_for_rig(&rig).unwrap();
    let device = Arc::new(Mutex::new(
        SimDevice::new(&servos, FaultSpec::none(), clock.clone(), baud).unwrap(),
    ));
    for id in 1..=N as u8 {
        lock(&device)
            .servo_mut(id)
            .unwrap()
            .table_mut()
            .set_at(addr::RETURN_DELAY_TIME, return_delay_2us);
    }
    let server = PtyServer::start(device, &link).unwrap();
    let spec = BusSpec::parse(&format!("sim:{}@1000000", link.display())).unwrap();
    let mut bus = open_bus(&spec, &rig, clock).unwrap();
    bus.set_torque(true).unwrap();
    let mut out = [0.0f32; N];
    let mut times = Vec::new();
    let mut k = 0u64;
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let t = Instant::now();
                cycle(bus.as_mut(), k, &mut out);
                let dt = t.elapsed();
                times.push(dt);
                total += dt;
                k += 1;
            }
            total
        })
    });
    percentiles(name, times);
    // On a loaded machine a status can miss the 34 ms timeout: report, do not fail.
    let timeouts: u64 = bus.health().iter().map(|h| h.timeouts).sum();
    let crcs: u64 = bus.health().iter().map(|h| h.crc_errors).sum();
    eprintln!("{name}: {timeouts} timeouts, {crcs} CRC errors");
    drop(bus);
    server.stop();
}

fn pty_cycles(c: &mut Criterion) {
    bench_pty(
        c,
        "pty_cycle_20_wire_1mbit_return_delay_500us",
        Some(1_000_000),
        250,
    );
    bench_pty(
        c,
        "pty_cycle_20_wire_1mbit_return_delay_0",
        Some(1_000_000),
        0,
    );
    bench_pty(c, "pty_cycle_20_no_wire_time", None, 0);
}

fn in_process_cycle(c: &mut Criterion) {
    let clock = SimClock::new();
    let opts = SimBusOptions {
        timing: false,
        ..SimBusOptions::default()
    };
    // (timing off: this measures the CPU cost of encode, decode and dynamics only.)
    let mut bus = SimBus::new(&xl430_rig(N), Arc::new(clock.clone()), opts).unwrap();
    bus.set_torque(true).unwrap();
    let mut out = [0.0f32; N];
    let mut k = 0u64;
    c.bench_function("sim_in_process_cycle_20", |b| {
        b.iter(|| {
            clock.advance(0.01);
            cycle(&mut bus, k, &mut out);
            k += 1;
        })
    });
}

fn wire_time(_c: &mut Criterion) {
    let clock = SimClock::new();
    let mut bus = SimBus::new(
        &xl430_rig(N),
        Arc::new(clock.clone()),
        SimBusOptions::default(),
    )
    .unwrap();
    let t0 = clock.now_s();
    bus.write_positions_deg(&[0.0; N]).unwrap();
    let write_s = clock.now_s() - t0;
    let t1 = clock.now_s();
    let mut out = [0.0f32; N];
    bus.read_positions_deg(&mut out).unwrap();
    let read_s = clock.now_s() - t1;
    eprintln!(
        "simulated wire time, 20 servos at 1 Mbit/s: sync write {:.3} ms (computed 114 B = 1.140 ms), sync read {:.3} ms (24 B + 20 x (500 us + 15 B))",
        write_s * 1e3,
        read_s * 1e3
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = wire_time, in_process_cycle, pty_cycles
}
criterion_main!(benches);
