//! `mathdance generate` end to end with a random-init model (the pipeline, not the
//! dance quality): every output format, exact frame counts, BVH that parses back, a
//! preview with the right number of frames, servo angles inside the rig's limits.

use mathdance_e2e::{mathdance, random_model, repo_root, write_test_track};
use retarget::rig::Rig;
use std::process::Output;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn generate_writes_npy_bvh_json_preview_and_angles() {
    let dir = tempfile::tempdir().expect("temp dir");
    let model = random_model(dir.path());
    let track = write_test_track(dir.path(), 8.0);
    let frames = 100;
    let rig_path = repo_root().join("configs/rigs/humanoid20.toml");
    let bvh = dir.path().join("dance.bvh");
    let gif = dir.path().join("dance.gif");
    let csv = dir.path().join("angles.csv");
    let out = mathdance()
        .arg("generate")
        .arg(&track)
        .arg("-o")
        .arg(&bvh)
        .args(["--frames", &frames.to_string(), "--seed", "3", "--model"])
        .arg(&model)
        .arg("--preview")
        .arg(&gif)
        .arg("--rig")
        .arg(&rig_path)
        .arg("--angles")
        .arg(&csv)
        .output()
        .expect("run mathdance");
    assert!(out.status.success(), "generate failed: {}", stderr(&out));
    let m = retarget::bvh::read_bvh(&bvh).expect("BVH parses back");
    assert_eq!(m.num_frames(), frames);
    assert_eq!(
        mathdance_e2e::gif_frame_count(&std::fs::read(&gif).expect("gif")),
        34
    );
    let rig = Rig::load(&rig_path).expect("rig");
    let text = std::fs::read_to_string(&csv).expect("angles CSV");
    let rows: Vec<Vec<f32>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    assert_eq!(rows.len(), frames);
    for r in &rows {
        for (a, s) in r[1..].iter().zip(&rig.servos) {
            assert!(
                *a >= s.min_deg - 1e-3 && *a <= s.max_deg + 1e-3,
                "{} = {a}",
                s.name
            );
        }
    }

    for ext in ["npy", "json"] {
        let path = dir.path().join(format!("dance.{ext}"));
        let out = mathdance()
            .arg("generate")
            .arg(&track)
            .arg("-o")
            .arg(&path)
            .args(["--frames", "40", "--seed", "3", "--model"])
            .arg(&model)
            .output()
            .expect("run mathdance");
        assert!(
            out.status.success(),
            "generate .{ext} failed: {}",
            stderr(&out)
        );
        if ext == "npy" {
            let m = retarget::read_npy(&path).expect("npy");
            assert_eq!(m.num_frames(), 40);
            // Same seed, same music → the same first frames as the BVH run's.
            let b = retarget::bvh::read_bvh(&bvh).expect("bvh");
            // Horizontal root only: BVH import re-seats the floor when a clip's lowest
            // ankle contradicts y = 0, which a random model's poses do.
            let (p, q) = (m.pose(0), b.pose(0));
            let flat = |v: glam::Vec3| glam::Vec2::new(v.x, v.z);
            assert!(
                (flat(p.root) - flat(q.root)).length() < 1e-3,
                "{:?} vs {:?}",
                p.root,
                q.root
            );
        } else {
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&path).expect("json")).expect("JSON");
            assert_eq!(v["fps"], 30.0);
            assert_eq!(v["names"].as_array().expect("names").len(), 147);
            let f = v["frames"].as_array().expect("frames");
            assert_eq!(f.len(), 40);
            assert!(f
                .iter()
                .all(|r| r.as_array().is_some_and(|r| r.len() == 147)));
        }
    }
}

#[test]
fn generate_refuses_bad_requests_in_one_line() {
    let dir = tempfile::tempdir().expect("temp dir");
    let model = random_model(dir.path());
    let track = write_test_track(dir.path(), 2.0);
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["-o".into(), "x.txt".into()], ".npy, .bvh or .json"),
        (
            vec![
                "-o".into(),
                "x.npy".into(),
                "--frames".into(),
                "1000".into(),
            ],
            "--frames 1000",
        ),
        (
            vec!["-o".into(), "x.npy".into(), "--genre".into(), "99".into()],
            "--genre 99",
        ),
        (
            vec!["-o".into(), "x.npy".into(), "--accent".into(), "5".into()],
            "--accent 5",
        ),
    ];
    for (args, needle) in cases {
        let out = mathdance()
            .arg("generate")
            .arg(&track)
            .args(&args)
            .arg("--model")
            .arg(&model)
            .current_dir(dir.path())
            .output()
            .expect("run mathdance");
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// BAS (evaluation::metrics::bas) of a written .npy dance against beats in seconds.
fn bas_of(path: &std::path::Path, beats_s: &[f64]) -> f64 {
    let m = retarget::read_npy(path).expect("npy");
    let skel = retarget::Skeleton::smpl_neutral();
    let p = evaluation::metrics::joints::joint_positions(&skel, &m).expect("positions");
    evaluation::metrics::bas::bas(&p, beats_s, 30.0).expect("BAS")
}

/// By default `generate` time-warps the trained model's dance so its accents land on the
/// beat (`--no-beat-lock` writes the network's motion as is), and keeps dancing to the
/// last frame rather than holding a pose while the warp waits for motion.
#[test]
fn generate_locks_the_default_dance_onto_the_beats() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (audio, beats) = music::audio::synth::drum_track(120.0, 20.0, 22_050, 0.25);
    let track = dir.path().join("drums.wav");
    corpus::synth::music::wav::write_wav(&track, &audio.samples, audio.sample_rate)
        .expect("write track");
    let frames = 540;
    let mut scores = Vec::new();
    for flag in [None, Some("--no-beat-lock")] {
        let path = dir.path().join(format!("dance{}.npy", scores.len()));
        let out = mathdance()
            .arg("generate")
            .arg(&track)
            .arg("-o")
            .arg(&path)
            .args(["--frames", &frames.to_string(), "--seed", "0"])
            .args(flag)
            .output()
            .expect("run mathdance");
        assert!(out.status.success(), "generate failed: {}", stderr(&out));
        let m = retarget::read_npy(&path).expect("npy");
        assert_eq!(m.num_frames(), frames);
        // Still moving over the last second.
        let last = m.slice(frames - 30, frames);
        let first = last.frame(0);
        assert!(
            (1..30).any(|t| last
                .frame(t)
                .iter()
                .zip(first)
                .any(|(a, b)| (a - b).abs() > 1e-3)),
            "{flag:?}: the last second holds one pose"
        );
        scores.push(bas_of(&path, &beats));
    }
    let (locked, raw) = (scores[0], scores[1]);
    eprintln!("BAS locked {locked:.3}, raw {raw:.3}");
    assert!(locked >= 0.45, "BAS {locked:.3} < 0.45");
    assert!(locked >= raw + 0.15, "locked {locked:.3} vs raw {raw:.3}");
}
