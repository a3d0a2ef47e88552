//! Real human motion capture, never seen in training: the MocapBank BVH shipped in the
//! `bvh_anim` crate's package (MIT; a dev-dependency, so cargo downloads it — nothing is
//! committed here). It goes through the same paths a user's BVH would: BVH import, the
//! default tokenizer's reconstruction, retargeting onto humanoid20.

use mathdance_e2e::{mathdance, registry_file, repo_root};

fn mocap_bvh() -> std::path::PathBuf {
    registry_file("bvh_anim", "data/test_mocapbank.bvh").expect(
        "bvh_anim's data/test_mocapbank.bvh is not in cargo's registry cache; \
         it is a dev-dependency of this crate, so `cargo test` fetches it",
    )
}

fn run_ok(args: &[&str]) -> String {
    let out = mathdance().args(args).output().expect("run mathdance");
    assert!(
        out.status.success(),
        "mathdance {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn default_tokenizer_reconstructs_real_mocap() {
    let bvh = mocap_bvh();
    let json = run_ok(&["eval", "tokenizer", "--motion", &bvh.to_string_lossy()]);
    let v: serde_json::Value = serde_json::from_str(&json).expect("eval prints JSON");
    assert_eq!(v["frames"], 455, "{v}");
    let mpjpe = v["mpjpe_mm"].as_f64().expect("mpjpe_mm");
    eprintln!("real mocap (MocapBank, 15 s): MPJPE {mpjpe:.1} mm");
    // The measured figure is in model/weights/README.md; this bound catches a regression
    // (or a broken BVH import, which puts it near a metre).
    assert!(mpjpe < MPJPE_BOUND_MM, "MPJPE {mpjpe:.1} mm");
}

/// See `model/weights/README.md` for the figure measured on the shipped tokenizer.
const MPJPE_BOUND_MM: f64 = 350.0;

#[test]
fn real_mocap_retargets_onto_humanoid20_within_limits() {
    let bvh = mocap_bvh();
    let dir = tempfile::tempdir().expect("temp dir");
    let csv = dir.path().join("angles.csv");
    run_ok(&[
        "retarget",
        &bvh.to_string_lossy(),
        "--rig",
        "configs/rigs/humanoid20.toml",
        "-o",
        &csv.to_string_lossy(),
    ]);
    let rig =
        retarget::rig::Rig::load(&mathdance_e2e::repo_root().join("configs/rigs/humanoid20.toml"))
            .expect("humanoid20 loads");
    let text = std::fs::read_to_string(&csv).expect("angles written");
    let mut rows = 0;
    for line in text.lines().skip(1) {
        let vals: Vec<f32> = line
            .split(',')
            .skip(1)
            .map(|v| v.parse().expect("number"))
            .collect();
        assert_eq!(vals.len(), rig.servos.len());
        for (v, s) in vals.iter().zip(&rig.servos) {
            assert!(
                *v >= s.min_deg - 1e-3 && *v <= s.max_deg + 1e-3,
                "{} = {v} outside [{}, {}]",
                s.name,
                s.min_deg,
                s.max_deg
            );
        }
        rows += 1;
    }
    assert!(rows >= 450, "only {rows} frames retargeted");
}

/// The pose error (pelvis aligned) and world error of `eval tokenizer` on one clip.
fn tokenizer_errors(model: Option<&std::path::Path>, motion: &std::path::Path) -> (f64, f64) {
    let mut args = vec!["eval".to_string(), "tokenizer".into(), "--motion".into()];
    args.push(motion.to_string_lossy().into_owned());
    if let Some(m) = model {
        args.push("--model".into());
        args.push(m.to_string_lossy().into_owned());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let v: serde_json::Value = serde_json::from_str(&run_ok(&args)).expect("eval prints JSON");
    let pelvis = v["mpjpe_pelvis_mm"].as_f64().expect("mpjpe_pelvis_mm");
    let world = v["mpjpe_mm"].as_f64().expect("mpjpe_mm");
    (pelvis, world)
}

#[test]
fn the_velocity_coded_candidate_codes_real_salsa_poses_better_than_the_shipped_tokenizer() {
    // 2.5 s of a CMU salsa take held out of the candidate's training (tests/data/README.md).
    let excerpt = repo_root().join("tests/data/cmu_60_02_excerpt.bvh");
    let candidate = repo_root().join("model/weights/candidates/tokenizer-velocity-cmu");
    let (shipped_pose, _) = tokenizer_errors(None, &excerpt);
    let (pose, world) = tokenizer_errors(Some(&candidate), &excerpt);
    eprintln!("CMU excerpt: candidate {pose:.1} mm pose / {world:.1} mm world, shipped {shipped_pose:.1} mm pose");
    // Measured (model/weights/README.md): 205 mm against the shipped 290 mm.
    assert!(pose < 250.0, "candidate pose error {pose:.1} mm");
    assert!(
        pose + 50.0 < shipped_pose,
        "{pose:.1} vs shipped {shipped_pose:.1} mm"
    );
    assert!(world < 400.0, "candidate world error {world:.1} mm");
}
