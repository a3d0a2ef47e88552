//! Arguments shared by `replay` and `generate`: the rig (embedded default), the genre,
//! token sampling, and where output folders go.

use super::{Exit, EXIT_FAULT, EXIT_INTERRUPTED};
use anyhow::{bail, Context as _};
use driver::output::EndReason;
use driver::show::{ShowEnd, ShowOutcome};
use retarget::rig::Rig;
use retarget::rig_source::RigSource;
use std::path::{Path, PathBuf};

/// The rig `replay`, `live` and `generate` dance on without `--rig`.
pub const DEFAULT_RIG: &str = "humanoid20";

/// The shipped humanoid20, embedded so `replay` works from any directory.
pub fn default_rig() -> anyhow::Result<Rig> {
    Ok(Rig::from_source(RigSource::Shipped(DEFAULT_RIG))?)
}

/// `--rig` if given (a rig file or a shipped rig's name), else the shipped humanoid20.
pub fn rig_or_default(arg: Option<&str>) -> anyhow::Result<Rig> {
    match arg {
        Some(a) => super::rig_arg::load_rig(a),
        None => default_rig(),
    }
}

/// A genre by id (0..=15) or FineDance name (case-insensitive).
pub fn parse_genre(text: &str) -> anyhow::Result<u8> {
    if let Ok(id) = text.parse::<u8>() {
        if music::genres::genre_name(id).is_some() {
            return Ok(id);
        }
        bail!("--genre {id}: ids are 0..=15");
    }
    if let Some(id) = music::genres::genre_id(text) {
        return Ok(id);
    }
    let lower = text.to_ascii_lowercase();
    for id in 0..16u8 {
        if let Some(name) = music::genres::genre_name(id) {
            if name.to_ascii_lowercase() == lower {
                return Ok(id);
            }
        }
    }
    let names: Vec<&str> = (0..16u8).filter_map(music::genres::genre_name).collect();
    bail!(
        "--genre `{text}`: unknown; use an id 0..=15 or one of {}",
        names.join(", ")
    )
}

/// A fresh folder `base/<prefix>-YYYYMMDD-HHMMSS` (UTC; `-2`, `-3`, … if taken).
pub fn timestamped_dir(base: &Path, prefix: &str) -> anyhow::Result<PathBuf> {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (y, mo, d) = civil_from_days((secs / 86_400) as i64);
    let rem = secs % 86_400;
    let stamp = format!(
        "{y:04}{mo:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    );
    for k in 1..1000 {
        let name = if k == 1 {
            format!("{prefix}-{stamp}")
        } else {
            format!("{prefix}-{stamp}-{k}")
        };
        let dir = base.join(name);
        if !dir.exists() {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("{}: cannot create the output folder", dir.display()))?;
            return Ok(dir);
        }
    }
    bail!("{}: too many output folders for one second", base.display())
}

/// Days since 1970-01-01 → (year, month, day), proleptic Gregorian (H. Hinnant).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_800), (2026, 12, 13));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }

    #[test]
    fn genres_by_id_and_name() {
        assert_eq!(parse_genre("2").unwrap(), 2);
        let name = music::genres::genre_name(5).unwrap();
        assert_eq!(parse_genre(&name.to_ascii_uppercase()).unwrap(), 5);
        assert!(parse_genre("16").is_err());
        assert!(parse_genre("polka-step")
            .unwrap_err()
            .to_string()
            .contains("unknown"));
    }

    #[test]
    fn the_embedded_rig_loads() {
        let rig = default_rig().unwrap();
        assert_eq!(rig.servos.len(), 20);
        assert_eq!(
            rig.source,
            PathBuf::from("configs/rigs/humanoid20.toml (embedded)")
        );
    }
}

/// How the generator picks each token (shared by `generate` and `replay`).
#[derive(clap::Args, Debug, Clone)]
pub struct SamplingArgs {
    /// Sampling seed (same seed, options and track → same dance).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Sample among the K most likely tokens; 1 is greedy (always the most likely).
    #[arg(long, value_name = "K", default_value_t = 10)]
    pub top_k: usize,
    /// Softmax temperature of the sampling (> 0; lower is more conservative).
    #[arg(long, value_name = "T", default_value_t = 1.0)]
    pub temperature: f32,
    /// Longest run of one token per body half (one token = 8 frames, 0.27 s) before the
    /// model must pick another: a repeated token is a frozen pose. 0 allows any run.
    #[arg(long, value_name = "N", default_value_t = nets::dance::DEFAULT_MAX_REPEAT)]
    pub max_repeat: usize,
}

impl SamplingArgs {
    /// The generator options these arguments and `genre` ask for.
    pub fn options(&self, genre: Option<u8>) -> anyhow::Result<nets::dance::GenerateOptions> {
        use nets::generator::Sampling;
        if self.top_k == 0 {
            bail!("--top-k 0: keep at least one candidate (1 is greedy)");
        }
        if !(self.temperature.is_finite() && self.temperature > 0.0) {
            bail!(
                "--temperature {}: must be a positive number",
                self.temperature
            );
        }
        let sampling = if self.top_k == 1 {
            Sampling::Greedy
        } else {
            Sampling::TopK {
                k: self.top_k,
                temperature: self.temperature,
            }
        };
        Ok(nets::dance::GenerateOptions {
            genre,
            sampling,
            seed: self.seed,
            max_repeat: self.max_repeat,
        })
    }
}

/// `--out-dir DIR` (created) if given, else a fresh `out/<prefix>-<UTC time>/`.
pub fn out_dir_or_new(dir: Option<&Path>, prefix: &str) -> anyhow::Result<PathBuf> {
    match dir {
        Some(d) => {
            std::fs::create_dir_all(d)
                .with_context(|| format!("{}: cannot create the output folder", d.display()))?;
            Ok(d.to_path_buf())
        }
        None => timestamped_dir(Path::new("out"), prefix),
    }
}

/// The last component of `p`, for "wrote a, b, c in DIR" messages.
pub fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// How a show's ending maps onto the process result (see the exit codes in `--help`):
/// `Ok` only when the motion ran to its end and the loop ended with it; `failed` names
/// what a generation error came from (e.g. "the default model failed").
pub fn show_result(outcome: &ShowOutcome, failed: &str) -> anyhow::Result<()> {
    let r = &outcome.report;
    match outcome.end {
        ShowEnd::Finished if matches!(r.end, EndReason::StreamEnded) => Ok(()),
        ShowEnd::Finished | ShowEnd::LoopEnded => Err(Exit::new(
            EXIT_FAULT,
            if r.held_standing {
                format!(
                    "the show ended early: {}; the standing rig is held where it stood, \
                     torque on: support it before turning it off",
                    r.end
                )
            } else {
                format!("the show ended early: {}; the rig was eased to rest", r.end)
            },
        )
        .into()),
        ShowEnd::Interrupted => Err(Exit::new(
            EXIT_INTERRUPTED,
            format!(
                "interrupted: the rig eased to rest, torque {}",
                if r.torque_off { "off" } else { "state unknown" }
            ),
        )
        .into()),
        ShowEnd::EStopped => Err(Exit::new(
            EXIT_FAULT,
            format!(
                "EMERGENCY STOP: torque {}",
                if r.torque_off {
                    "off"
                } else {
                    "state unknown (the torque-off write failed)"
                }
            ),
        )
        .into()),
        // The operator ended the show from the control surface: a normal ending.
        ShowEnd::Stopped => {
            eprintln!(
                "stopped from the control surface: the rig eased to rest, torque {}",
                if r.torque_off { "off" } else { "state unknown" }
            );
            Ok(())
        }
        ShowEnd::GenerationFailed => Err(Exit::new(
            EXIT_FAULT,
            format!(
                "{failed}: {}; the rig was eased to rest",
                outcome
                    .generation_error
                    .as_ref()
                    .map(|e| e.0.as_str())
                    .unwrap_or("unknown error")
            ),
        )
        .into()),
    }
}

/// The end reason `summary.json` records: `finished`, `estop`, `stopped` (from the
/// control surface), `interrupted` (a signal), `fault` (the loop ended by itself) or
/// `generation_failed`.
pub fn end_reason(outcome: &ShowOutcome) -> &'static str {
    match outcome.end {
        ShowEnd::Finished if matches!(outcome.report.end, EndReason::StreamEnded) => "finished",
        ShowEnd::Finished | ShowEnd::LoopEnded => "fault",
        ShowEnd::EStopped => "estop",
        ShowEnd::Stopped => "stopped",
        ShowEnd::Interrupted => "interrupted",
        ShowEnd::GenerationFailed => "generation_failed",
    }
}

/// What a show dances with, shared by `replay` and `live`: the rig, the bus, the model, the
/// genre and the token sampling.
#[derive(clap::Args, Debug)]
pub struct DanceArgs {
    /// Rig file (`.toml`). Default: the embedded configs/rigs/humanoid20.toml.
    #[arg(long)]
    pub rig: Option<String>,
    /// Bus spec: sim[@BAUD][+FAULTS] (in-process simulated servos), physics[@BAUD][+FAULTS]
    /// (the same, moved by the rig simulated in a rigid-body engine: floor, gravity, falls),
    /// dxl:PORT[@BAUD], sim:PATH[@BAUD], maestro:PORT, ssc32:PORT.
    #[arg(long, default_value = "sim")]
    pub bus: String,
    /// Model folder (tokenizer.toml, norm.json, tokenizer.safetensors, generator.toml,
    /// generator.safetensors or .gguf). Default: the embedded edge model.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Genre to dance in: id 0..=15 or a FineDance genre name (default: let the model
    /// choose from the music).
    #[arg(long)]
    pub genre: Option<String>,
    #[command(flatten)]
    pub sampling: SamplingArgs,
}

/// How hard a beat-locked dance hits the beat, shared by `generate`, `replay`, `live` and
/// `eval generator` (see ARCHITECTURE.md, "Beat lock").
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct AccentArgs {
    /// How hard the dance hits each beat: 0 only moves its own accents onto the beats, 1
    /// a gentle sway into each beat, up to 4, the crispest stop on the beat.
    #[arg(long, value_name = "0..=4", default_value_t = 3)]
    pub accent: u32,
}

impl AccentArgs {
    /// The accent asked for.
    pub fn accent(&self) -> anyhow::Result<driver::output::Accent> {
        let k = self.accent;
        driver::output::Accent::new(f64::from(k)).map_err(|_| {
            anyhow::anyhow!("--accent {k}: must be 0 (no pulse) to 4 (the crispest hit)")
        })
    }

    /// The beat warp's settings for this accent.
    pub fn warp_config(&self) -> anyhow::Result<model::beatlock::WarpConfig> {
        Ok(self.accent()?.apply(model::beatlock::WarpConfig::default()))
    }
}

/// Whether a bus runs on the clock it is given (`sim`, `physics`), so `--fast` can use
/// simulated time.
pub fn simulated_bus(spec: &driver::bus::BusSpec) -> bool {
    matches!(
        spec,
        driver::bus::BusSpec::Sim { .. } | driver::bus::BusSpec::Physics { .. }
    )
}

/// The `physics` object of `summary.json` (`null` unless the bus simulated the rig's
/// physics): whether and when it fell, and what it went through.
pub fn physics_json(r: &driver::output::RunReport) -> serde_json::Value {
    match &r.physics {
        None => serde_json::Value::Null,
        Some(p) => serde_json::json!({
            "support": p.support,
            "fell": p.fell,
            "fell_at_s": p.fell_at_s,
            "fall_tilt_deg": p.fall_tilt_deg,
            "max_trunk_tilt_deg": p.max_trunk_tilt_deg,
            "min_base_height_m": p.min_base_height_m,
            "max_foot_slip_m": p.max_foot_slip_m,
            "max_base_turn_deg": p.max_base_turn_deg,
            "self_contact_substeps": p.self_contact_substeps,
            "max_self_contacts": p.max_self_contacts,
            "torque_saturation": p.torque_saturation,
            "max_saturated_servos": p.max_saturated_servos,
            "simulated_s": p.simulated_s,
            "substeps": p.substeps,
            "substep_s": p.substep_s,
            "skipped_s": p.skipped_s,
        }),
    }
}
