//! `--bus physics` end to end: the default show on humanoid20 without balance falls (the
//! issue's finding, for the balance work to turn around), the run is deterministic, and
//! the physics columns and summary are written.

use mathdance_e2e::mathdance;
use std::path::Path;

fn replay(dir: &Path) {
    let o = mathdance()
        .args([
            "replay",
            "--fast",
            "--bus",
            "physics",
            "--duration",
            "6",
            "--no-preview",
            "--out-dir",
        ])
        .arg(dir)
        .output()
        .expect("run mathdance");
    assert!(
        o.status.success(),
        "replay failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn the_default_show_falls_without_balance_and_the_same_run_gives_the_same_telemetry() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    replay(&a);
    replay(&b);
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(a.join("summary.json")).expect("summary.json"),
    )
    .expect("summary JSON");
    let p = &summary["physics"];
    assert_eq!(p["support"], "standing", "{p}");
    assert_eq!(p["fell"], true, "{p}");
    let t = p["fell_at_s"].as_f64().expect("fell_at_s");
    // The issue saw it topple within 1.1–1.4 s of the first crouch; the plant's clock
    // starts when the bus opens, a little before the first command.
    assert!((0.5..4.0).contains(&t), "fell at {t} s");
    let tel_a = std::fs::read_to_string(a.join("telemetry.csv")).expect("telemetry");
    let tel_b = std::fs::read_to_string(b.join("telemetry.csv")).expect("telemetry");
    let header = tel_a.lines().next().unwrap_or_default();
    for col in [
        "trunk_tilt_deg",
        "base_height_m",
        "foot_slip_m",
        "self_contacts",
        "torque_saturated",
    ] {
        assert!(header.split(',').any(|c| c == col), "no {col} in {header}");
    }
    assert!(tel_a.lines().count() > 100);
    assert!(
        tel_a == tel_b,
        "two identical runs wrote different telemetry"
    );
}
