//! `--bus physics` end to end, humanoid20 on the floor: with balance and the ankles'
//! gyro damping (the defaults) the default show and two other tracks stand for their
//! whole length — never falling, never touching themselves, the soles sliding less than
//! 2 cm; the same shows with `--no-balance` fall within seconds (so these tests can
//! fail); runs are deterministic.
//! A third track is a known failure, ignored with its reason.
//! Mounted rigs under physics are covered in the driver's `bus_physics` tests.

use mathdance_e2e::{mathdance, write_looped_sample};
use serde_json::Value;
use std::path::Path;

/// Runs `replay` with `args` on the physics bus into `dir`; returns `summary.json`.
fn replay(dir: &Path, args: &[&str]) -> Value {
    let o = mathdance()
        .args(["replay", "--fast", "--bus", "physics", "--no-preview"])
        .args(args)
        .arg("--out-dir")
        .arg(dir)
        .output()
        .expect("run mathdance");
    assert!(
        o.status.success(),
        "replay {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    summary(dir)
}

/// The `summary.json` a run wrote into `dir`.
fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary"))
        .expect("summary JSON")
}

/// The bar for a balanced show: stands, no self-contact, soles slide < 2 cm,
/// the rig turns less than 5° in place, the balance stage kept its margin and never had
/// to give up.
fn assert_stands(s: &Value, what: &str, min_s: f64) {
    let p = &s["physics"];
    assert_eq!(p["support"], "standing", "{what}: {p}");
    assert_eq!(p["fell"], false, "{what} fell: {p}");
    assert!(
        p["simulated_s"].as_f64().unwrap_or(0.0) >= min_s,
        "{what}: {p}"
    );
    assert_eq!(p["self_contact_substeps"], 0, "{what}: {p}");
    let slip = p["max_foot_slip_m"].as_f64().unwrap_or(f64::INFINITY);
    assert!(slip <= 0.02, "{what}: soles slid {slip} m");
    // Nor does it turn in place (a numerical creep of the contacts' friction once did).
    let turn = p["max_base_turn_deg"].as_f64().unwrap_or(f64::INFINITY);
    assert!(turn <= 5.0, "{what}: turned {turn}° about the vertical");
    let b = &s["safety"]["balance"];
    assert_eq!(b["on"], true, "{what}: {b}");
    assert!(
        b["margin_min_mm"].as_f64().unwrap_or(-1.0) >= 10.0,
        "{what}: {b}"
    );
    assert_eq!(s["safety"]["safe_stand"], false, "{what}: {}", s["safety"]);
}

fn assert_falls(s: &Value, what: &str) {
    let p = &s["physics"];
    assert_eq!(p["fell"], true, "{what} stood without balance: {p}");
    let t = p["fell_at_s"].as_f64().expect("fell_at_s");
    assert!(t < 10.0, "{what} fell only at {t} s");
}

#[test]
fn the_default_show_stands_with_balance_and_falls_without() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let on = replay(&tmp.path().join("on"), &[]);
    assert_stands(&on, "the default show", 30.0);
    // The rig's gyro was read every tick (the ankles damped), and never failed.
    let reads = on["gyro_reads"].as_u64().unwrap_or(0);
    assert!(reads > 1500, "{reads} gyro reads in 30 s at 50 Hz");
    assert_eq!(on["gyro_errors"], 0);
    // Open loop it stands too (this show does not rock), and reads no gyro.
    let open = replay(&tmp.path().join("open"), &["--no-gyro", "--duration", "8"]);
    assert_eq!(open["physics"]["fell"], false, "{}", open["physics"]);
    assert_eq!(open["gyro_reads"], 0);
    let off = replay(
        &tmp.path().join("off"),
        &["--no-balance", "--duration", "8"],
    );
    assert_falls(&off, "the default show");
}

#[test]
fn a_gyro_board_that_dies_mid_show_leaves_the_rig_dancing_open_loop() {
    // The board (id 200) stops answering at 4 s: the run stops asking it after 25 failed
    // reads and dances on open loop, standing, to its normal end.
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("dead");
    let o = mathdance()
        .args(["replay", "--fast", "--no-preview", "--duration", "8"])
        .args(["--bus", "physics+dead=200@4s", "--out-dir"])
        .arg(&dir)
        .output()
        .expect("run mathdance");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dead = summary(&dir);
    assert_eq!(dead["physics"]["fell"], false, "{}", dead["physics"]);
    assert_eq!(dead["gyro_errors"], 25, "{dead}");
    let reads = dead["gyro_reads"].as_u64().unwrap_or(0);
    assert!(
        (150..=210).contains(&reads),
        "{reads} reads before the board died at 4 s"
    );
}

/// A recorded groove looped to 60 s stands with balance for its whole length and falls
/// without it within 10 s.
fn groove_stands_with_balance_and_falls_without(name: &str) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let track = write_looped_sample(tmp.path(), name, 60.0);
    let track = track.to_str().expect("utf-8 path");
    let on = replay(&tmp.path().join(format!("{name}_on")), &[track]);
    assert_stands(&on, name, 60.0);
    let off = replay(
        &tmp.path().join(format!("{name}_off")),
        &[track, "--no-balance", "--duration", "8"],
    );
    assert_falls(&off, name);
}

#[test]
fn two_recorded_grooves_stand_for_60_s_with_balance_and_fall_without() {
    for name in ["loop_compus", "loop_tabla"] {
        groove_stands_with_balance_and_falls_without(name);
    }
}

/// Its own test: on the AMD EPYC box of 2026-12-25 the shipped dance to this loop fell at
/// 30.0 s under physics, with the ankles' gyro damping too (a slow topple); it stands
/// since the legs dance half of the dance's leg motion
/// (`docs/decisions/2026-12-25-half-the-legs.md`).
#[test]
fn loop_safari_stands_for_60_s_with_balance_and_falls_without() {
    groove_stands_with_balance_and_falls_without("loop_safari");
}

#[test]
fn the_same_physics_run_gives_the_same_telemetry() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    replay(&a, &["--duration", "4"]);
    replay(&b, &["--duration", "4"]);
    let tel_a = std::fs::read_to_string(a.join("telemetry.csv")).expect("telemetry");
    let tel_b = std::fs::read_to_string(b.join("telemetry.csv")).expect("telemetry");
    let header = tel_a.lines().next().unwrap_or_default();
    for col in [
        "trunk_tilt_deg",
        "base_height_m",
        "foot_slip_m",
        "base_turn_deg",
        "self_contacts",
        "torque_saturated",
        "cop_margin_mm",
        "com_margin_mm",
    ] {
        assert!(header.split(',').any(|c| c == col), "no {col} in {header}");
    }
    assert!(tel_a.lines().count() > 100);
    assert!(
        tel_a == tel_b,
        "two identical runs wrote different telemetry"
    );
}

#[test]
fn a_knee_that_dies_mid_show_leaves_the_rig_held_standing_not_toppled() {
    // Servo 12 (left knee) stops answering and obeying at 6 s. Easing the others to rest
    // around the stuck knee (what a mounted rig does) folded humanoid20 over at 9.8 s;
    // a standing rig is held where it stood, torque on, and the run says so.
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("dead");
    let o = mathdance()
        .args(["replay", "--fast", "--no-preview", "--duration", "12"])
        .args(["--bus", "physics+dead=12@6s", "--out-dir"])
        .arg(&dir)
        .output()
        .expect("run mathdance");
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("held where it stood"), "{err}");
    let s = summary(&dir);
    assert_eq!(s["held_standing"], true, "{s}");
    assert_eq!(s["torque_off"], false, "{s}");
    assert_eq!(s["physics"]["fell"], false, "{}", s["physics"]);
}
