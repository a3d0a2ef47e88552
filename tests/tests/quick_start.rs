//! The README's first command, end to end: the embedded demo dance retargeted onto the
//! bundled humanoid, checked against the rig's own limits.

use mathdance_e2e::{mathdance, repo_root};
use retarget::rig::Rig;

#[test]
fn quick_start_retarget_writes_angles_inside_the_rig_limits() {
    let dir = tempfile::tempdir().expect("temp dir");
    let csv = dir.path().join("out").join("angles.csv");
    let rig_path = repo_root().join("configs/rigs/humanoid20.toml");
    let out = mathdance()
        .args(["retarget", "--rig"])
        .arg(&rig_path)
        .arg("-o")
        .arg(&csv)
        .output()
        .expect("run mathdance");
    assert!(
        out.status.success(),
        "retarget failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    let rig = Rig::load(&rig_path).expect("bundled rig loads");
    let text = std::fs::read_to_string(&csv).expect("CSV written");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(header[0], "t_s");
    let names: Vec<&str> = rig.servos.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        &header[1..],
        names.as_slice(),
        "one column per servo, rig order"
    );

    let rows: Vec<Vec<f32>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f32>().expect("number"))
                .collect()
        })
        .collect();
    assert!(
        rows.len() >= 30 * 15,
        "about 20 s at 30 fps, got {} rows",
        rows.len()
    );
    let dt = 1.0 / 30.0;
    let mut moved = vec![0.0f32; rig.servos.len()];
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), header.len());
        assert!(
            (row[0] - k as f32 * dt).abs() < 1e-3,
            "row {k} time {}",
            row[0]
        );
        for (i, s) in rig.servos.iter().enumerate() {
            let a = row[i + 1];
            assert!(
                a >= s.min_deg - 1e-3 && a <= s.max_deg + 1e-3,
                "{} = {a} outside [{}, {}] at row {k}",
                s.name,
                s.min_deg,
                s.max_deg
            );
            if k > 0 {
                let v = (a - rows[k - 1][i + 1]).abs() / dt;
                assert!(
                    v <= s.max_vel_deg_s * 1.001 + 1e-2,
                    "{} moves at {v} deg/s > {} at row {k}",
                    s.name,
                    s.max_vel_deg_s
                );
                moved[i] = moved[i].max((a - rows[0][i + 1]).abs());
            }
        }
    }
    // A dance moves the arms and legs, not only the head.
    let moving = moved.iter().filter(|&&m| m > 5.0).count();
    assert!(
        moving >= 10,
        "only {moving} servos moved more than 5 deg: {moved:?}"
    );
}

#[test]
fn retarget_of_a_missing_motion_is_one_line_naming_the_file() {
    let out = mathdance()
        .args(["retarget", "no/such/clip.bvh", "-o", "/dev/null"])
        .output()
        .expect("run mathdance");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(err.contains("no/such/clip.bvh"), "names the file: {err}");
}

/// The README's first command exactly (`mathdance replay`, no arguments), from an empty
/// folder: everything it needs is embedded. It names the folder it wrote on stdout, and
/// that folder holds the preview GIF and the telemetry CSV.
#[test]
fn quick_start_replay_on_the_embedded_defaults_leaves_a_preview_and_telemetry() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = std::process::Command::new(mathdance_e2e::mathdance_bin())
        .arg("replay")
        .current_dir(dir.path())
        .output()
        .expect("run mathdance");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "replay failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let folder = stdout
        .split_whitespace()
        .find(|w| w.contains("replay-"))
        .unwrap_or_else(|| panic!("no output folder named in {stdout:?}"));
    let folder = dir.path().join(folder);
    for file in ["preview.gif", "telemetry.csv"] {
        let meta = std::fs::metadata(folder.join(file))
            .unwrap_or_else(|e| panic!("{file} missing from {}: {e}", folder.display()));
        assert!(meta.len() > 1000, "{file} is nearly empty");
    }
}
