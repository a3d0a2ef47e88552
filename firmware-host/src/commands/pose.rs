//! `mathdance bus pose --bus SPEC --rig R --pose NAME`: move a rig to one of its named
//! poses, slowly (soft start speed), through the output loop's limits and safety.

use super::rig_arg::load_rig;
use anyhow::{bail, Context as _};
use driver::bus::{open_bus, BusSpec};
use driver::clock::{Clock, SimClock, SystemClock};
use driver::output::{EndReason, OutputConfig, OutputLoop};
use std::path::PathBuf;
use std::sync::Arc;

/// Arguments of `bus pose`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Bus spec: dxl:PORT[@BAUD], sim[@BAUD][+FAULTS], sim:PATH[@BAUD], maestro:PORT, ssc32:PORT.
    #[arg(long)]
    pub bus: String,
    /// Rig file (or `xl430xN` for N built-in XL430 servos).
    #[arg(long)]
    pub rig: String,
    /// Name of the pose in the rig file's `[poses]` (`rest` always exists).
    #[arg(long, default_value = "rest")]
    pub pose: String,
    /// Speed as a fraction of each servo's max velocity (0 < S <= 1).
    #[arg(long, default_value_t = 0.3)]
    pub speed: f32,
    /// Loop rate, Hz (1..=200).
    #[arg(long, default_value_t = 50.0)]
    pub rate: f64,
    /// Read present positions every N ticks.
    #[arg(long, default_value_t = 1)]
    pub read_every: u32,
    /// Turn torque off once the pose is reached (default: keep holding it).
    #[arg(long)]
    pub torque_off: bool,
    /// Telemetry CSV: t_s, then cmd:<servo>, pos:<servo> per servo, one row per tick.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Simulated time (only with `--bus sim`): finishes as fast as the computation.
    #[arg(long)]
    pub fast: bool,
}

/// Moves the rig to the pose; prints the run's summary on stderr.
pub fn run(args: Args) -> anyhow::Result<()> {
    let rig = load_rig(&args.rig)?;
    let Some(pose) = rig.pose_deg(&args.pose).map(<[f32]>::to_vec) else {
        let names: Vec<&str> = rig.poses.keys().map(String::as_str).collect();
        bail!(
            "rig {}: no pose `{}` (it has: {})",
            rig.source.display(),
            args.pose,
            names.join(", ")
        );
    };
    let spec = BusSpec::parse(&args.bus)?;
    let clock: Arc<dyn Clock> = if args.fast {
        if !super::model_arg::simulated_bus(&spec) {
            bail!("--fast (simulated time) only works with --bus sim or physics, not `{spec}`");
        }
        Arc::new(SimClock::new())
    } else {
        Arc::new(SystemClock::new())
    };
    let bus = open_bus(&spec, &rig, clock.clone()).with_context(|| format!("opening {spec}"))?;
    let cfg = OutputConfig {
        rate_hz: args.rate,
        read_every: args.read_every,
        soft_vel_frac: args.speed,
        stop_flag: Some(driver::signals::stop_flag()?),
        log_path: args.log.clone(),
        ..OutputConfig::default()
    };
    let report = OutputLoop::move_to_pose(bus, &rig, clock, cfg, &pose, args.torque_off)?;
    eprint!("{report}");
    match &report.end {
        EndReason::PoseReached => {
            eprintln!(
                "rig `{}` is at pose `{}`; torque {}",
                rig.name,
                args.pose,
                if report.torque_off {
                    "off"
                } else {
                    "on (holding)"
                }
            );
            Ok(())
        }
        EndReason::Stopped => bail!("interrupted: the rig eased to rest and torque is off"),
        other => bail!("pose move ended early: {other}"),
    }
}
