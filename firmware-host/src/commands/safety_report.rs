//! The body-safety stage's figures as the commands report them: a line on stderr, the
//! `safety` object of `summary.json`, and `safety.csv` (one row per frame).

use anyhow::Context as _;
use retarget::safety::{FrameSafety, SafetyStats};
use std::io::Write as _;
use std::path::Path;

/// Metres → millimetres for the reports, `None` when not finite.
fn mm(m: f32) -> Option<f64> {
    m.is_finite().then(|| f64::from(m) * 1e3)
}

/// One line: self-collision corrections and balance figures.
pub fn one_line(s: &SafetyStats) -> String {
    let mut line = format!(
        "safety: {} frames; self-collision corrected {} (min distance {})",
        s.frames,
        s.collision_frames,
        mm(s.collision_min_distance_m).map_or("-".into(), |d| format!("{d:.1} mm")),
    );
    if s.balance_frames > 0 {
        line += &format!(
            "; balance margin min {:.1} mm, p5 {:.0} mm, intervened {} of {} frames ({} moving the COM), legs moved {:.2}° mean",
            f64::from(s.margin_min_m) * 1e3,
            s.margin_quantile_m(0.05).map_or(f64::NAN, |m| f64::from(m) * 1e3),
            s.balance_intervened,
            s.balance_frames,
            s.balance_com_shifted,
            s.leg_deg_mean()
        );
    }
    if let Some(f) = s.safe_stand_from {
        line += &format!(
            "; SAFE STAND from frame {f} ({} frames)",
            s.safe_stand_frames
        );
    }
    line
}

/// The `safety` object of `summary.json`.
pub fn summary_json(s: &SafetyStats, balance_on: bool) -> serde_json::Value {
    serde_json::json!({
        "frames": s.frames,
        "self_collision": {
            "frames_corrected": s.collision_frames,
            "min_distance_mm": mm(s.collision_min_distance_m),
        },
        "balance": {
            "on": balance_on,
            "frames": s.balance_frames,
            "frames_intervened": s.balance_intervened,
            "frames_com_moved": s.balance_com_shifted,
            "margin_min_mm": mm(s.margin_min_m),
            "margin_p5_mm": s.margin_quantile_m(0.05).and_then(mm),
            "dance_margin_min_mm": mm(s.margin_before_min_m),
            "frames_margin_short": s.margin_short_frames,
            "max_sole_tilt_deg": s.max_sole_tilt_deg,
            "leg_deg_moved_mean": s.leg_deg_mean(),
            "leg_deg_moved_max": s.leg_deg_max,
        },
        "safe_stand": s.safe_stand_from.is_some(),
        "safe_stand_from_frame": s.safe_stand_from,
        "safe_stand_frames": s.safe_stand_frames,
    })
}

/// `safety.csv`: per frame, the self-collision and balance figures.
pub fn write_csv(path: &Path, frames: &[FrameSafety]) -> anyhow::Result<()> {
    let file = std::fs::File::create(path)
        .with_context(|| format!("{}: cannot create", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let write = |w: &mut std::io::BufWriter<std::fs::File>| -> std::io::Result<()> {
        writeln!(
            w,
            "frame,collision_corrected,min_distance_mm,balance_active,margin_mm,com_margin_mm,zmp_margin_mm,intervened,com_moved,leg_deg_moved,sole_tilt_deg,support_mask,safe_stand"
        )?;
        for (i, f) in frames.iter().enumerate() {
            let b = &f.balance;
            writeln!(
                w,
                "{i},{},{:.2},{},{:.2},{:.2},{:.2},{},{},{:.3},{:.3},{},{}",
                u8::from(f.collision.corrected),
                f.final_min_distance_m * 1e3,
                u8::from(b.active),
                b.margin_m * 1e3,
                b.com_margin_m * 1e3,
                b.zmp_margin_m * 1e3,
                u8::from(b.intervened),
                u8::from(b.com_shifted),
                b.leg_deg_moved,
                b.sole_tilt_deg,
                b.support_mask,
                u8::from(f.safe_stand),
            )?;
        }
        w.flush()
    };
    write(&mut w).with_context(|| format!("{}: cannot write", path.display()))
}
