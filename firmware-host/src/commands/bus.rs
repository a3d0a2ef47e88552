//! `mathdance bus …`: talk to a servo bus directly (`bus pose` lives on the output branch).

use crate::commands::rig_arg::load_rig;
use driver::bus::dynamixel::Dxl2Link;
use driver::bus::link::DxlLink;
use driver::bus::{open_bus, BusSpec, FoundServo};
use driver::clock::SystemClock;
use std::sync::Arc;

/// Servo bus tools.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    pub command: BusCommand,
}

/// `bus` subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum BusCommand {
    /// List the servos that answer on a bus.
    Scan(ScanArgs),
    /// Move a rig to one of its named poses, slowly.
    Pose(super::pose::Args),
}

/// Arguments of `bus scan`.
#[derive(clap::Args, Debug)]
pub struct ScanArgs {
    /// Bus spec: `dxl:PORT[@BAUD]`, `sim[@BAUD][+FAULTS]`, `sim:PATH[@BAUD]`, `maestro:PORT`, `ssc32:PORT`.
    #[arg(long)]
    pub bus: String,
    /// Rig file (or `xl430xN`); needed for `sim`, `maestro` and `ssc32`, whose servos
    /// only the rig can name.
    #[arg(long)]
    pub rig: Option<String>,
}

/// Runs a `bus` subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        BusCommand::Scan(a) => scan(a),
        BusCommand::Pose(a) => super::pose::run(a),
    }
}

fn scan(args: ScanArgs) -> anyhow::Result<()> {
    let spec = BusSpec::parse(&args.bus)?;
    let found: Vec<FoundServo> = match (&spec, &args.rig) {
        (BusSpec::Dynamixel { port, baud } | BusSpec::SimLink { port, baud }, None) => {
            Dxl2Link::open(port, *baud)?
                .scan()
                .map_err(|e| anyhow::anyhow!("scanning {spec}: {e}"))?
        }
        (_, Some(rig)) => {
            let rig = load_rig(rig)?;
            open_bus(&spec, &rig, Arc::new(SystemClock::new()))?.scan()?
        }
        (_, None) => anyhow::bail!("`bus scan --bus {spec}` needs --rig to know the servos"),
    };
    println!("{} servo(s) on {spec}", found.len());
    for f in &found {
        println!("{f}");
    }
    Ok(())
}
