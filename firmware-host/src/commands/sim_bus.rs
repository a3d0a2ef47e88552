//! `mathdance sim-bus`: emulated XL430 servos for a rig, served on a pseudo-terminal.

use crate::commands::rig_arg::load_rig;
use driver::bus::physics::{PhysicsOptions, PhysicsRig};
use driver::bus::sim::lock;
use driver::bus::sim::pty::PtyServer;
use driver::bus::sim::{control_table, FaultSpec, SimDevice};
use driver::bus::sim_bus::sim_servos_for_rig;
use driver::clock::{Clock, SystemClock};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Run a simulated Dynamixel bus for a rig on a pseudo-terminal.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Rig file (.toml/.urdf), or `xl430xN` for N built-in XL430 servos.
    #[arg(long)]
    pub rig: String,
    /// Path of the symlink to create; point any Dynamixel client at it.
    #[arg(long)]
    pub link: PathBuf,
    /// Simulated baud rate (wire time of every byte); 0 = no wire time.
    #[arg(long, default_value_t = 1_000_000)]
    pub baud: u32,
    /// Faults to inject, e.g. `drop=0.01,corrupt=0.001,dead=7,unplug=10s`.
    #[arg(long, default_value = "")]
    pub faults: String,
    /// Return Delay Time of every servo, µs (XL430 factory value 500; even, at most 508).
    #[arg(long, default_value_t = 500)]
    pub return_delay_us: u32,
    /// Move the servos with the rig simulated in a rigid-body engine (floor, gravity,
    /// torque-limited servos; the rig needs a body), not each servo's own model. The
    /// physics advances to wall time at every packet; if the machine falls behind, time
    /// is skipped (reported at the end).
    #[arg(long)]
    pub physics: bool,
}

/// Serves until Ctrl-C / SIGTERM, then removes the link.
pub fn run(args: Args) -> anyhow::Result<()> {
    let rig = load_rig(&args.rig)?;
    let faults = FaultSpec::parse(&args.faults)?;
    let servos = sim_servos_for_rig(&rig)?;
    let clock: Arc<dyn Clock> = Arc::new(SystemClock::new());
    let baud = (args.baud > 0).then_some(args.baud);
    let mut device = SimDevice::new(&servos, faults.clone(), clock, baud)?;
    device.set_imu(rig.imu);
    if args.return_delay_us > 508 {
        anyhow::bail!(
            "--return-delay-us {}: the XL430 allows at most 508 µs (254 × 2 µs)",
            args.return_delay_us
        );
    }
    for c in &servos {
        if let Some(s) = device.servo_mut(c.id) {
            s.table_mut().set_at(
                control_table::addr::RETURN_DELAY_TIME,
                i64::from(args.return_delay_us / 2),
            );
        }
    }
    if args.physics {
        let plant = PhysicsRig::new(&rig, PhysicsOptions::default())?;
        device.set_plant(Box::new(plant));
    }
    let device = Arc::new(Mutex::new(device));
    // The process-wide stop flag (Ctrl-C, SIGTERM, SIGHUP).
    let stop = driver::signals::stop_flag()?;
    let server = PtyServer::start(device.clone(), &args.link)?;
    let target = std::fs::read_link(&args.link)
        .map(|p| p.display().to_string())
        .unwrap_or_else(|_| "?".into());
    let ids: Vec<String> = servos.iter().map(|s| s.id.to_string()).collect();
    eprintln!(
        "sim-bus: {} XL430-W250 (ids {}) for rig `{}` on {} -> {}{}{}{}; Ctrl-C to stop",
        servos.len(),
        ids.join(","),
        rig.name,
        args.link.display(),
        target,
        baud.map(|b| format!(", {b} baud")).unwrap_or_default(),
        if faults.is_empty() {
            String::new()
        } else {
            format!(", faults {faults}")
        },
        if args.physics {
            ", moved by the physics rig"
        } else {
            ""
        },
    );
    while !stop.load(Ordering::Acquire) {
        if !server.is_running() {
            anyhow::bail!("the PTY server stopped unexpectedly");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let stats = lock(&device).stats().clone();
    let physics = lock(&device).plant().map(|p| p.summary());
    server.stop();
    if let Some(p) = physics {
        eprintln!(
            "sim-bus: physics ({}): {} over {:.1} s simulated ({:.1} s skipped); max tilt {:.1}°",
            p.support,
            match p.fell_at_s {
                Some(t) => format!("fell at {t:.2} s"),
                None => "did not fall".to_string(),
            },
            p.simulated_s,
            p.skipped_s,
            p.max_trunk_tilt_deg
        );
    }
    eprintln!(
        "sim-bus: stopped; {} instructions ({} bad), {} statuses, {} dropped, {} corrupted, {} spikes, {} ignored by dead servos",
        stats.instructions,
        stats.bad_instructions,
        stats.statuses,
        stats.dropped,
        stats.corrupted,
        stats.spikes,
        stats.dead_ignored
    );
    Ok(())
}
