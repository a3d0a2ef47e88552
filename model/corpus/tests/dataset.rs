//! Dataset readers, skip-bad semantics, windows, splits and normalisation statistics.

use corpus::dataset::{
    windows, Clip, DataError, Dataset, DatasetOptions, Layout, NormStats, Split, STD_FLOOR,
};
use corpus::synth::corpus::{generate_corpus, CorpusSpec};
use music::genres::GENRES;
use retarget::motion::{Motion, FRAME_DIMS};
use retarget::motion_io::write_npy;
use std::path::Path;

fn tiny_corpus(dir: &Path) -> usize {
    let spec = CorpusSpec {
        minutes: 0.4,
        seed: 11,
        sample_rate: 22_050,
        min_clip_s: 8.0,
        max_clip_s: 9.0,
    };
    generate_corpus(dir, &spec, |_, _| {}).unwrap().clips.len()
}

fn motion(frames: usize, x: f32) -> Motion {
    let mut m = Motion::rest(30.0, frames, glam::Vec3::new(x, 0.9, 0.0)).unwrap();
    // A little movement so statistics are not all floored.
    let data: Vec<f32> = m
        .data()
        .iter()
        .enumerate()
        .map(|(i, v)| {
            if i % FRAME_DIMS == 0 {
                v + (i / FRAME_DIMS) as f32 * 0.01
            } else {
                *v
            }
        })
        .collect();
    m = Motion::new(30.0, data).unwrap();
    m
}

#[test]
fn reads_the_generated_corpus_with_music_and_genres() {
    let dir = tempfile::tempdir().unwrap();
    let n = tiny_corpus(dir.path());
    let ds = Dataset::open(dir.path(), &DatasetOptions::default()).unwrap();
    assert_eq!(ds.layout(), Layout::FineDance);
    assert_eq!(ds.len(), n);
    assert!(ds.skipped().is_empty());
    let genres: std::collections::BTreeMap<String, String> =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("genres.json")).unwrap())
            .unwrap();
    for c in ds.all_clips() {
        let music = c.music.as_ref().expect("music found");
        assert!(music.ends_with(format!("{}.wav", c.name)));
        let g = c.genre.expect("genre labelled");
        assert_eq!(GENRES[usize::from(g)], genres[&c.name]);
        assert!(c.motion.num_frames() >= 8 * 30 - 1);
        assert_eq!(
            Split::of(&c.name),
            Split::ALL
                .into_iter()
                .find(|s| ds.clips(*s).iter().any(|x| x.name == c.name))
                .unwrap()
        );
    }
}

#[test]
fn a_corrupt_file_stops_the_open_naming_it_or_is_skipped_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let n = tiny_corpus(dir.path());
    let bad = dir.path().join("motion").join("zz_broken.npy");
    std::fs::write(&bad, b"\x93NUMPY this is not an array").unwrap();
    let err = Dataset::open(dir.path(), &DatasetOptions { skip_bad: false }).unwrap_err();
    assert!(matches!(err, DataError::Motion(_)));
    assert!(err.to_string().contains("zz_broken.npy"), "{err}");
    let ds = Dataset::open(dir.path(), &DatasetOptions { skip_bad: true }).unwrap();
    assert_eq!(ds.len(), n);
    assert_eq!(ds.skipped().len(), 1);
    assert_eq!(ds.skipped()[0].path, bad);
}

#[test]
fn a_folder_of_motion_files_is_read_recursively_without_music() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("sub")).unwrap();
    write_npy(&dir.path().join("a.npy"), &motion(40, 0.0)).unwrap();
    write_npy(&dir.path().join("sub").join("b.npy"), &motion(50, 1.0)).unwrap();
    std::fs::write(dir.path().join("notes.txt"), "ignored").unwrap();
    let ds = Dataset::open(dir.path(), &DatasetOptions::default()).unwrap();
    assert_eq!(ds.layout(), Layout::MotionFolder);
    let names: Vec<&str> = ds.all_clips().map(|c| c.name.as_str()).collect();
    assert_eq!(names.len(), 2);
    assert!(names.contains(&"a") && names.contains(&"sub/b"));
    assert!(ds
        .all_clips()
        .all(|c| c.music.is_none() && c.genre.is_none()));
    let empty = tempfile::tempdir().unwrap();
    let err = Dataset::open(empty.path(), &DatasetOptions::default()).unwrap_err();
    assert!(matches!(err, DataError::Empty { .. }), "{err}");
}

#[test]
fn finedance_label_files_are_understood() {
    let dir = tempfile::tempdir().unwrap();
    let motion_dir = dir.path().join("motion");
    std::fs::create_dir_all(&motion_dir).unwrap();
    std::fs::create_dir_all(dir.path().join("label_json")).unwrap();
    for name in ["001", "002", "003"] {
        write_npy(&motion_dir.join(format!("{name}.npy")), &motion(30, 0.0)).unwrap();
    }
    std::fs::write(
        dir.path().join("label.json"),
        r#"{"001": "Hiphop", "002": 5, "003": "Tango"}"#,
    )
    .unwrap();
    std::fs::write(
        dir.path().join("label_json").join("003.json"),
        r#"{"name": "song", "style1": "Classic"}"#,
    )
    .unwrap();
    let ds = Dataset::open(dir.path(), &DatasetOptions::default()).unwrap();
    let g = |n: &str| ds.all_clips().find(|c| c.name == n).unwrap().genre;
    assert_eq!(g("001"), Some(2));
    assert_eq!(g("002"), Some(5));
    assert_eq!(g("003"), Some(9));
    std::fs::write(dir.path().join("label.json"), "{ not json").unwrap();
    let err = Dataset::open(dir.path(), &DatasetOptions::default()).unwrap_err();
    assert!(err.to_string().contains("label.json"), "{err}");
    assert!(Dataset::open(dir.path(), &DatasetOptions { skip_bad: true }).is_ok());
}

#[test]
fn windows_cover_each_clip_at_the_stride() {
    let clips: Vec<Clip> = [359usize, 360, 361, 390, 1000]
        .iter()
        .enumerate()
        .map(|(i, &t)| Clip {
            name: format!("c{i}"),
            motion: motion(t, 0.0),
            music: None,
            genre: None,
        })
        .collect();
    let w = windows(&clips, 360, 30);
    let per_clip = |i: usize| w.iter().filter(|x| x.0 == i).count();
    assert_eq!(per_clip(0), 0);
    assert_eq!(per_clip(1), 1);
    assert_eq!(per_clip(2), 1);
    assert_eq!(per_clip(3), 2);
    assert_eq!(per_clip(4), (1000 - 360) / 30 + 1);
    assert!(w
        .iter()
        .all(|&(c, s)| s + 360 <= clips[c].motion.num_frames() && s % 30 == 0));
    assert_eq!(clips[4].window(630, 360).len(), 360 * FRAME_DIMS);
}

#[test]
fn splits_are_deterministic_by_name() {
    let make = |names: &[&str]| {
        let clips = names
            .iter()
            .map(|n| Clip {
                name: n.to_string(),
                motion: motion(10, 0.0),
                music: None,
                genre: None,
            })
            .collect();
        Dataset::from_clips(Path::new("."), Layout::MotionFolder, clips, Vec::new())
    };
    let names: Vec<String> = (0..200).map(|i| format!("clip{i}")).collect();
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let a = make(&refs);
    let mut rev = refs.clone();
    rev.reverse();
    let b = make(&rev[..150]);
    for s in Split::ALL {
        for c in b.clips(s) {
            assert!(
                a.clips(s).iter().any(|x| x.name == c.name),
                "{} moved split",
                c.name
            );
        }
    }
    assert!(!a.clips(Split::Val).is_empty() && !a.clips(Split::Test).is_empty());
    assert!(a.clips(Split::Train).len() > 160);
}

#[test]
fn norm_stats_round_trip_and_reject_bad_files() {
    let clips = vec![
        Clip {
            name: "a".into(),
            motion: motion(20, 0.0),
            music: None,
            genre: None,
        },
        Clip {
            name: "b".into(),
            motion: motion(20, 2.0),
            music: None,
            genre: None,
        },
    ];
    let st = NormStats::from_clips(&clips).unwrap();
    assert_eq!(st.mean.len(), FRAME_DIMS);
    assert!(st.std.iter().all(|s| *s >= STD_FLOOR));
    // Root x: half the frames around 0.1, half around 2.1 → std ≈ 1.
    assert!((st.mean[0] - 1.095).abs() < 1e-3, "{}", st.mean[0]);
    assert!((st.std[0] - 1.0).abs() < 0.01, "{}", st.std[0]);
    let mut f = clips[1].motion.frame(3).to_vec();
    let orig = f.clone();
    st.normalize(&mut f);
    st.denormalize(&mut f);
    assert!(f.iter().zip(&orig).all(|(a, b)| (a - b).abs() < 1e-5));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("norm.json");
    st.save(&path).unwrap();
    assert_eq!(NormStats::load(&path).unwrap(), st);
    std::fs::write(&path, r#"{"mean": [0.0], "std": [1.0]}"#).unwrap();
    let err = NormStats::load(&path).unwrap_err();
    assert!(
        err.to_string().contains("norm.json") && err.to_string().contains("147"),
        "{err}"
    );
    assert!(NormStats::from_clips(&[]).is_err());
}

/// A raw little-endian f32 `.npy` of shape (rows, cols).
fn write_raw_npy(path: &Path, rows: usize, cols: usize, data: &[f32]) {
    let mut header =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for x in data {
        out.extend_from_slice(&x.to_le_bytes());
    }
    std::fs::write(path, out).unwrap();
}

#[test]
fn real_finedance_315_wide_motion_is_read_as_147() {
    let dir = tempfile::tempdir().unwrap();
    let motion_dir = dir.path().join("motion");
    std::fs::create_dir_all(&motion_dir).unwrap();
    std::fs::create_dir_all(dir.path().join("music_wav")).unwrap();
    // 12 frames: translation then 52 identity 6D rotations.
    let mut row = vec![0.1f32, 0.9, -0.2];
    for _ in 0..52 {
        row.extend_from_slice(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    }
    let data: Vec<f32> = (0..12).flat_map(|_| row.clone()).collect();
    write_raw_npy(&motion_dir.join("007.npy"), 12, 315, &data);
    std::fs::write(dir.path().join("music_wav").join("007.wav"), b"RIFF").unwrap();
    let ds = Dataset::open(dir.path(), &DatasetOptions::default()).unwrap();
    let c = ds.all_clips().next().unwrap();
    assert_eq!(c.motion.num_frames(), 12);
    assert_eq!(c.motion.frame(0).len(), FRAME_DIMS);
    assert!((c.motion.frame(5)[1] - 0.9).abs() < 1e-6);
    assert!(c.music.as_ref().unwrap().ends_with("music_wav/007.wav"));
}

#[test]
fn a_folder_of_bvh_files_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let skel = retarget::skeleton::Skeleton::smpl_neutral();
    retarget::bvh::write_bvh(&dir.path().join("take1.bvh"), &motion(45, 0.0), &skel).unwrap();
    std::fs::write(dir.path().join("broken.bvh"), "HIERARCHY\nROOT Hips\n{\n").unwrap();
    let err = Dataset::open(dir.path(), &DatasetOptions::default()).unwrap_err();
    assert!(err.to_string().contains("broken.bvh"), "{err}");
    let ds = Dataset::open(dir.path(), &DatasetOptions { skip_bad: true }).unwrap();
    assert_eq!(ds.len(), 1);
    assert_eq!(ds.all_clips().next().unwrap().name, "take1");
    assert_eq!(ds.all_clips().next().unwrap().motion.num_frames(), 45);
}
