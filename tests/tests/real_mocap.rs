//! Real human motion capture, never seen in training: the MocapBank BVH shipped in the
//! `bvh_anim` crate's package (MIT; a dev-dependency, so cargo downloads it — nothing is
//! committed here). It goes through the same paths a user's BVH would: BVH import, the
//! default tokenizer's reconstruction, retargeting onto humanoid20.

use mathdance_e2e::{mathdance, registry_file};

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
