//! External frame features (MuQ-like `.npy`) resampled to 30 fps, and `.npy` output.

use music::features::{load_external, write_features_npy, FeatureError, FEATURE_DIM};
use npyz::WriterBuilder;

fn write_npy_f64(path: &std::path::Path, t: usize, d: usize, f: impl Fn(usize, usize) -> f64) {
    let file = std::fs::File::create(path).unwrap();
    let mut w = npyz::WriteOptions::<f64>::new()
        .default_dtype()
        .shape(&[t as u64, d as u64])
        .writer(file)
        .begin_nd()
        .unwrap();
    for i in 0..t {
        for j in 0..d {
            w.push(&f(i, j)).unwrap();
        }
    }
    w.finish().unwrap();
}

#[test]
fn muq_like_25hz_1024_dim_resamples_linearly_to_30fps() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("muq.npy");
    // 10 s at 25 Hz, value = time in seconds + column index.
    write_npy_f64(&path, 250, 1024, |i, j| i as f64 / 25.0 + j as f64);
    let m = load_external(&path, 25.0).unwrap();
    assert_eq!(m.dim, 1024);
    assert_eq!(m.num_frames(), 300);
    for t in [0usize, 1, 7, 150, 298] {
        let want = t as f32 / 30.0;
        assert!(
            (m.frame(t)[0] - want).abs() < 1e-4,
            "frame {t}: {}",
            m.frame(t)[0]
        );
        assert!((m.frame(t)[5] - want - 5.0).abs() < 1e-4);
    }
}

#[test]
fn bad_external_files_are_named_errors() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.npy");
    std::fs::write(&junk, b"not numpy").unwrap();
    let err = load_external(&junk, 25.0).unwrap_err();
    assert!(matches!(err, FeatureError::Format { .. }));
    assert!(err.to_string().contains("junk.npy"), "{err}");
    let missing = dir.path().join("missing.npy");
    assert!(matches!(
        load_external(&missing, 25.0),
        Err(FeatureError::Io { .. })
    ));
    let ok = dir.path().join("ok.npy");
    write_npy_f64(&ok, 3, 2, |_, _| 1.0);
    assert!(load_external(&ok, 0.0).is_err());
}

#[test]
fn features_npy_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.npy");
    let frames: Vec<[f32; FEATURE_DIM]> = (0..4)
        .map(|t| std::array::from_fn(|d| (t * 100 + d) as f32))
        .collect();
    write_features_npy(&path, &frames).unwrap();
    let m = load_external(&path, 30.0).unwrap();
    assert_eq!((m.num_frames(), m.dim), (4, FEATURE_DIM));
    assert_eq!(m.frame(3)[34], 334.0);
}
