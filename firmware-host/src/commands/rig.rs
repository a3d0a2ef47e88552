//! `mathdance rig check FILE [--json]`: validate a rig (`.toml` or bare `.urdf`) and
//! print its servo table.

use anyhow::Context;
use retarget::rig::Drive;
use std::io::Write;

/// Rig files: validation and inspection.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    command: RigCommand,
}

#[derive(clap::Subcommand, Debug)]
enum RigCommand {
    /// Validate a rig file (.toml, or a bare .urdf) and print its servos.
    Check {
        /// The rig: a file, or a shipped rig's name (`humanoid20`, `puppet`).
        file: String,
        /// Print `{"name", "servos": [{"name", "id", "min_deg", "max_deg", "max_vel_deg_s"}…]}`.
        #[arg(long)]
        json: bool,
    },
}

/// Run `rig …`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        RigCommand::Check { file, json } => check(&file, json),
    }
}

/// An `f32` as the JSON number with its shortest exact decimal form (so `89.99998f32`
/// prints as `89.99998`, not as its widened `f64` `89.99998474121094`).
fn json_f32(v: f32) -> serde_json::Value {
    v.to_string()
        .parse::<f64>()
        .ok()
        .and_then(serde_json::Number::from_f64)
        .map_or(serde_json::Value::Null, serde_json::Value::Number)
}

fn check(file: &str, json: bool) -> anyhow::Result<()> {
    let rig = super::rig_arg::load_rig(file).context("invalid rig")?;
    let mut out = std::io::stdout().lock();
    if json {
        let servos: Vec<serde_json::Value> = rig
            .servos
            .iter()
            .map(|s| {
                serde_json::json!({
                    "name": s.name,
                    "id": s.id,
                    "min_deg": json_f32(s.min_deg),
                    "max_deg": json_f32(s.max_deg),
                    "max_vel_deg_s": json_f32(s.max_vel_deg_s),
                })
            })
            .collect();
        let doc = serde_json::json!({ "name": rig.name, "servos": servos });
        writeln!(out, "{}", serde_json::to_string_pretty(&doc)?)?;
        return Ok(());
    }
    writeln!(
        out,
        "rig {} ({}): {} servos, actuator latency {} ms, on fault: {:?}",
        rig.name,
        rig.source.display(),
        rig.servos.len(),
        rig.actuator_latency_ms,
        rig.on_fault
    )?;
    writeln!(
        out,
        "{:>3}  {:<22} {:<24} {:>9} {:>9} {:>8} {:>9}  drive",
        "id", "name", "controller", "min_deg", "max_deg", "vel/s", "acc/s2"
    )?;
    for s in &rig.servos {
        writeln!(
            out,
            "{:>3}  {:<22} {:<24} {:>9.3} {:>9.3} {:>8.1} {:>9.1}  {}",
            s.id,
            s.name,
            s.controller.describe(),
            s.min_deg,
            s.max_deg,
            s.max_vel_deg_s,
            s.max_acc_deg_s2,
            s.drive.describe()
        )?;
    }
    let poses: Vec<&str> = rig.poses.keys().map(String::as_str).collect();
    writeln!(out, "poses: {}", poses.join(", "))?;
    if rig.servos.iter().any(|s| s.drive == Drive::None) {
        writeln!(
            out,
            "note: servos without a drive: this rig can be checked but not retargeted \
             (write a rig TOML with `urdf = ...` and a `drive` per servo)"
        )?;
    }
    Ok(())
}
