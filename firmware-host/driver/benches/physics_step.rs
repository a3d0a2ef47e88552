//! Cost of the physics-simulated rig: wall-clock milliseconds per simulated second (1 kHz
//! substeps) for humanoid20 standing at rest and crouching, and for the mounted puppet,
//! on the calling thread only (rapier3d without its `parallel` feature).
//!
//! Besides criterion's estimate, each benchmark prints the median and p99 of the
//! individual simulated seconds it timed.

use criterion::{criterion_group, criterion_main, Criterion};
use driver::bus::physics::{PhysicsOptions, PhysicsRig};
use retarget::rig::Rig;
use std::time::{Duration, Instant};

fn percentiles(name: &str, mut v: Vec<Duration>) {
    if v.is_empty() {
        return;
    }
    v.sort();
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    eprintln!(
        "{name}: {} simulated seconds, median {:.1} ms, p99 {:.1} ms (wall clock) per simulated second",
        v.len(),
        at(0.5).as_secs_f64() * 1e3,
        at(0.99).as_secs_f64() * 1e3
    );
}

fn bench_rig(c: &mut Criterion, name: &str, rig_name: &str, crouch: bool) {
    let Ok(rig) = Rig::open(rig_name) else {
        eprintln!("{name}: rig {rig_name} does not load");
        return;
    };
    let Ok(mut p) = PhysicsRig::new(&rig, PhysicsOptions::default()) else {
        eprintln!("{name}: no physics rig");
        return;
    };
    p.set_torque(true);
    let knees: Vec<usize> = ["left_knee", "right_knee"]
        .iter()
        .filter_map(|n| rig.servo_by_name(n).map(|(i, _)| i))
        .collect();
    let mut samples = Vec::new();
    let mut k = 0u32;
    c.bench_function(name, |b| {
        b.iter(|| {
            let mut goals = rig.rest_pose_deg();
            if crouch {
                for &i in &knees {
                    goals[i] = if k % 2 == 0 { 20.0 } else { 0.0 };
                }
            }
            k += 1;
            p.set_goals_deg(&goals);
            let t0 = Instant::now();
            p.step(1000);
            samples.push(t0.elapsed());
        })
    });
    percentiles(name, samples);
}

fn physics(c: &mut Criterion) {
    bench_rig(
        c,
        "physics: humanoid20 at rest, 1 s simulated",
        "humanoid20",
        false,
    );
    bench_rig(
        c,
        "physics: humanoid20 bending its knees, 1 s simulated",
        "humanoid20",
        true,
    );
    bench_rig(
        c,
        "physics: puppet (mounted), 1 s simulated",
        "puppet",
        false,
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(10));
    targets = physics
}
criterion_main!(benches);
