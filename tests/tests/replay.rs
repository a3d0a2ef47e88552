//! `mathdance replay` end to end: the bundled track on the simulated bus in simulated
//! time, checked through the telemetry it writes.

use mathdance_e2e::telemetry::{bas_on_and_off_beat, Telemetry};
use mathdance_e2e::{mathdance, repo_root};
use retarget::rig::Rig;
use std::path::{Path, PathBuf};
use std::process::Output;

fn run(args: &[&str], out_dir: &Path) -> Output {
    mathdance()
        .arg("replay")
        .args(args)
        .arg("--out-dir")
        .arg(out_dir)
        .output()
        .expect("run mathdance")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn rig() -> Rig {
    Rig::load(&repo_root().join("configs/rigs/humanoid20.toml")).expect("bundled rig")
}

fn beats(dir: &Path) -> (Vec<f64>, f64) {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("beats.json")).expect("beats.json"))
            .expect("beats JSON");
    let beats: Vec<f64> = v["beats"]
        .as_array()
        .expect("beats")
        .iter()
        .map(|b| b.as_f64().expect("beat time"))
        .collect();
    let bpm = v["tempo_bpm"].as_f64().expect("tempo");
    (beats, 60.0 / bpm)
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary"))
        .expect("summary JSON")
}

/// Every command inside the rig's limits; most servos moved; soft start from rest and
/// soft stop back to rest.
fn check_safe_dance(tel: &Telemetry, rig: &Rig) {
    let n = tel.servos();
    assert_eq!(n, rig.servos.len());
    let rest = rig.rest_pose_deg();
    for k in 0..tel.ticks() {
        for (i, s) in rig.servos.iter().enumerate() {
            let c = tel.cmd[k * n + i];
            assert!(
                c >= s.min_deg - 1e-3 && c <= s.max_deg + 1e-3,
                "{} commanded {c} outside [{}, {}] at tick {k}",
                s.name,
                s.min_deg,
                s.max_deg
            );
        }
    }
    let moving = (0..n)
        .filter(|&i| {
            let p = tel.pos_of(i);
            let (lo, hi) = p
                .iter()
                .filter(|v| v.is_finite())
                .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
            hi - lo > 2.0
        })
        .count();
    // Two thirds at least: on a standing rig the planted feet pin both legs' hip yaw,
    // hip roll and ankle roll (6 of humanoid20's 20) to the trunk's sway.
    assert!(moving >= n * 2 / 3, "only {moving} of {n} servos moved");
    // Soft start: the first command is the present (rest) pose, and the first 0.1 s
    // moves slowly (at most the soft speed, 30 % of max).
    for (i, s) in rig.servos.iter().enumerate() {
        assert!(
            // One 20 ms tick at the soft-start speed (30 % of the servo's maximum)
            // moves at most ~1.2° from rest.
            (tel.cmd[i] - rest[i]).abs() < 2.0,
            "{} starts away from rest",
            s.name
        );
        let k = tel
            .t_s
            .iter()
            .position(|&t| t >= tel.t_s[0] + 0.1)
            .expect("0.1 s");
        let moved = (tel.cmd[k * n + i] - tel.cmd[i]).abs();
        let soft = 0.3 * s.max_vel_deg_s * (tel.t_s[k] - tel.t_s[0]) as f32 + 0.5;
        assert!(
            moved <= soft,
            "{} moved {moved}° in the soft start (> {soft})",
            s.name
        );
    }
    // Soft stop: the run ends at rest.
    let last = tel.ticks() - 1;
    for (i, s) in rig.servos.iter().enumerate() {
        let p = tel.pos[last * n + i];
        assert!(
            (p - rest[i]).abs() < 1.5,
            "{} ends at {p}, not at rest",
            s.name
        );
    }
}

#[test]
fn replay_fast_of_the_bundled_dance_is_safe_and_writes_its_outputs() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = run(
        &["--fast", "--motion", "bundled", "--duration", "12"],
        dir.path(),
    );
    assert!(out.status.success(), "replay failed: {}", stderr(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains(&dir.path().display().to_string()),
        "{stdout}"
    );
    let tel = Telemetry::load(&dir.path().join("telemetry.csv"));
    check_safe_dance(&tel, &rig());
    let s = summary(dir.path());
    assert_eq!(s["torque_off"], true);
    assert_eq!(s["end"], "Finished");
    // 12 s of dance, then the standing rig's 1-s dance-out.
    assert_eq!(s["frames_sent"], 360 + 30);
    // Preview: 10 fps, one frame per 3 motion frames.
    let gif = std::fs::read(dir.path().join("preview.gif")).expect("preview.gif");
    assert_eq!(mathdance_e2e::gif_frame_count(&gif), 120);
}

/// The latency compensation, checked with a motion whose accents are on the beats (the
/// bundled track's procedural choreography) through the full show path, servo dynamics on:
/// the servos' present positions land on the beat.
#[test]
fn replay_lands_the_servos_motion_on_the_beat() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = run(
        &["--fast", "--motion", "bundled", "--no-preview"],
        dir.path(),
    );
    assert!(out.status.success(), "replay failed: {}", stderr(&out));
    let tel = Telemetry::load(&dir.path().join("telemetry.csv"));
    let (beats, period) = beats(dir.path());
    let (on, off) = bas_on_and_off_beat(&tel, &beats, period);
    eprintln!("BAS on beat {on:.3}, half a beat off {off:.3}");
    assert!(on >= 0.30, "BAS {on:.3} < 0.30");
    assert!(
        on >= off + 0.10,
        "BAS on beat {on:.3} not 0.10 above off-beat {off:.3}"
    );
}

/// The same check with the trained model: the embedded default, or the model folder
/// `MATHDANCE_TEST_MODEL=DIR`.
/// (The beat lock is on, as by default; `--no-beat-lock` plays the raw model.)
#[test]
fn replay_with_the_trained_model_lands_on_the_beat() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut args = vec!["--fast".to_string(), "--no-preview".into()];
    if let Some(model) = std::env::var_os("MATHDANCE_TEST_MODEL").map(PathBuf::from) {
        args.push("--model".into());
        args.push(model.display().to_string());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = run(&args, dir.path());
    assert!(out.status.success(), "replay failed: {}", stderr(&out));
    let tel = Telemetry::load(&dir.path().join("telemetry.csv"));
    check_safe_dance(&tel, &rig());
    let (beats, period) = beats(dir.path());
    let (on, off) = bas_on_and_off_beat(&tel, &beats, period);
    eprintln!("model BAS on beat {on:.3}, half a beat off {off:.3}");
    assert!(on >= 0.30, "BAS {on:.3} < 0.30");
    assert!(
        on >= off + 0.10,
        "BAS on beat {on:.3} not 0.10 above off-beat {off:.3}"
    );
}

#[test]
fn replay_survives_injected_bus_faults_and_stays_inside_the_limits() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = run(
        &[
            "--fast",
            "--motion",
            "bundled",
            "--duration",
            "8",
            "--no-preview",
            "--bus",
            "sim+drop=0.02,corrupt=0.02,seed=3",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "replay failed: {}", stderr(&out));
    assert_eq!(summary(dir.path())["torque_off"], true);
    let tel = Telemetry::load(&dir.path().join("telemetry.csv"));
    let rig = rig();
    let n = tel.servos();
    for k in 0..tel.ticks() {
        for (i, sv) in rig.servos.iter().enumerate() {
            let c = tel.cmd[k * n + i];
            assert!(
                c >= sv.min_deg - 1e-3 && c <= sv.max_deg + 1e-3,
                "{} = {c}",
                sv.name
            );
        }
    }
    // Dropped and corrupted answers show up as unread (NaN) positions somewhere.
    assert!(tel.pos.iter().any(|p| p.is_nan()), "no fault was visible");
}

#[test]
fn bad_input_is_one_line_and_a_non_zero_exit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let not_audio = dir.path().join("notes.wav");
    std::fs::write(&not_audio, "this is not audio").expect("write");
    let missing = dir.path().join("missing.wav");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec![missing.display().to_string()], "missing.wav"),
        (vec![not_audio.display().to_string()], "notes.wav"),
        (vec!["--rig".into(), "no/such/rig.toml".into()], "rig.toml"),
        (
            vec!["--bus".into(), "can:/dev/x".into()],
            "unknown bus `can`",
        ),
        (
            vec!["--fast".into(), "--bus".into(), "dxl:/dev/null".into()],
            "--fast",
        ),
        (
            vec![
                "--bus".into(),
                "dxl:/dev/no-such-port".into(),
                "--motion".into(),
                "bundled".into(),
                "--no-audio".into(),
            ],
            "no-such-port",
        ),
        (vec!["--genre".into(), "polka-step".into()], "polka-step"),
    ];
    for (args, needle) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = run(&args, &dir.path().join("out"));
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{args:?}: not one line: {err}");
        assert!(lines[0].starts_with("mathdance: error: "), "{err}");
        assert!(lines[0].contains(needle), "{args:?}: {err} lacks {needle}");
    }
}
