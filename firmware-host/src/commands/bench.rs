//! `mathdance bench …`: measurements that criterion cannot make (long fixed-rate runs).

use anyhow::Context;
use clap::{Args as ClapArgs, Subcommand};
use driver::bus::{open_bus, BusSpec};
use driver::clock::SystemClock;
use driver::output::{jitter, FaultAction, OutputConfig, OutputRig, ServoLimits};
use std::sync::Arc;

/// Arguments of `mathdance bench`.
#[derive(ClapArgs, Debug)]
pub struct Args {
    #[command(subcommand)]
    what: Bench,
}

#[derive(Subcommand, Debug)]
enum Bench {
    /// Output-loop period jitter on the real clock (median/p99 of |period − nominal|).
    OutputJitter(JitterArgs),
}

#[derive(ClapArgs, Debug)]
struct JitterArgs {
    /// Loop rate, Hz (1..=200).
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// Wall-clock length of the run, seconds.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Servos on the (cost-free, fake) bus when no --bus is given.
    #[arg(long, default_value_t = 20)]
    servos: usize,
    /// Run on this bus instead (e.g. `sim` for emulated XL430s with real wire time, or
    /// real hardware); needs --rig.
    #[arg(long, requires = "rig")]
    bus: Option<String>,
    /// Rig file (or `xl430xN`) for --bus.
    #[arg(long)]
    rig: Option<String>,
    /// Read present positions every N ticks.
    #[arg(long, default_value_t = 1)]
    read_every: u32,
    /// SCHED_FIFO priority of the loop thread (1..=99; 0 = normal scheduling).
    #[arg(long, default_value_t = 50)]
    rt_priority: u8,
}

/// Runs the chosen benchmark and prints its numbers on stdout.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.what {
        Bench::OutputJitter(a) => output_jitter(a),
    }
}

fn output_jitter(a: JitterArgs) -> anyhow::Result<()> {
    if !(a.seconds.is_finite() && a.seconds > 0.0) {
        anyhow::bail!("--seconds {} must be > 0", a.seconds);
    }
    let cfg = OutputConfig {
        rate_hz: a.rate,
        read_every: a.read_every,
        realtime_priority: (a.rt_priority > 0).then_some(a.rt_priority),
        ..OutputConfig::default()
    };
    if let (Some(spec), Some(rig)) = (&a.bus, &a.rig) {
        let rig = super::rig_arg::load_rig(rig)?;
        let spec = BusSpec::parse(spec)?;
        let bus = open_bus(&spec, &rig, Arc::new(SystemClock::new()))
            .with_context(|| format!("opening {spec}"))?;
        let n = rig.servos.len();
        let s = jitter::measure(Some(bus), OutputRig::from(&rig), cfg, a.seconds)
            .context("output jitter run")?;
        print_stats(&s, &format!("{n} servos on {spec}"), a.seconds);
        return Ok(());
    }
    let rig = OutputRig {
        names: (0..a.servos).map(|i| format!("s{i}")).collect(),
        limits: vec![
            ServoLimits {
                min_deg: -150.0,
                max_deg: 150.0,
                max_vel_deg_s: 300.0,
                max_acc_deg_s2: 3000.0,
            };
            a.servos
        ],
        rest_deg: vec![0.0; a.servos],
        actuator_latency_s: 0.05,
        on_fault: FaultAction::StopRig,
        soft_move_min_s: 0.0,
        hold_on_fault: false,
        damping: None,
    };
    let s = jitter::measure(None, rig, cfg, a.seconds).context("output jitter run")?;
    print_stats(
        &s,
        &format!("{} servos on a cost-free fake bus", a.servos),
        a.seconds,
    );
    Ok(())
}

fn print_stats(s: &jitter::JitterStats, what: &str, seconds: f64) {
    println!(
        "output-jitter: {} Hz, {what}, {} ticks over {seconds} s, {}",
        s.rate_hz,
        s.ticks,
        if s.realtime {
            "SCHED_FIFO"
        } else {
            "normal scheduling"
        }
    );
    println!(
        "  period error: median {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        s.period_error_median_s * 1e3,
        s.period_error_p99_s * 1e3,
        s.period_error_max_s * 1e3
    );
    println!(
        "  wake lateness: median {:.3} ms, p99 {:.3} ms; overruns {}",
        s.lateness_median_s * 1e3,
        s.lateness_p99_s * 1e3,
        s.overruns
    );
}
