//! Accompaniment of motion without music: the kinematic beat finder on procedural dances
//! whose beats are known, the music made on the found beats, and the corpus written.

use corpus::accompany::{
    accompany_clip, accompany_corpus, find_motion_beats, AccompanyOptions, Pulse,
};
use corpus::dataset::{Dataset, Split};
use corpus::import::{import_bvh_folders, ImportOptions};
use corpus::synth::corpus::{generate_clip, GeneratedClip};
use music::beats::f_measure;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use retarget::skeleton::Skeleton;

use crate::synth::read_tree;
use std::path::Path;

/// A procedural clip of genre `g`, about `secs` long.
fn clip(g: u8, seed: u64, secs: f32) -> GeneratedClip {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    generate_clip(
        &format!("g{g}"),
        g,
        secs,
        22_050,
        &Skeleton::smpl_neutral(),
        &mut rng,
    )
    .unwrap()
}

fn truth_beats(c: &GeneratedClip) -> Vec<f64> {
    let end = c.dance.motion.duration_s();
    c.music
        .truth
        .beat_times_s
        .iter()
        .filter(|&&b| b < end)
        .map(|&b| f64::from(b))
        .collect()
}

#[test]
fn kinematic_beats_recover_the_tempo_and_beats_of_choreographed_dances() {
    let (mut tempo_ok, mut f_sum, mut n) = (0usize, 0.0f64, 0usize);
    for g in 0..16u8 {
        let c = clip(g, 40 + u64::from(g), 40.0);
        let found = find_motion_beats(&c.dance.motion).unwrap();
        let bpm = c.music.truth.bpm;
        let err = (found.tempo_bpm / bpm - 1.0).abs();
        let f = f_measure(&truth_beats(&c), &found.grid_s, 0.07);
        eprintln!(
            "genre {g:2}: truth {bpm:5.1} BPM, found {:5.1} (comb {:5.1}, periodicity {:.2}, {:?}), F(±70 ms) {f:.2}",
            found.tempo_bpm, found.clip_bpm, found.periodicity, found.pulse
        );
        tempo_ok += usize::from(err <= 0.04);
        f_sum += f;
        n += 1;
    }
    let f_mean = f_sum / n as f64;
    eprintln!("tempo within 4 %: {tempo_ok}/{n}; mean F {f_mean:.2}");
    assert!(
        tempo_ok >= 14,
        "tempo within 4 % on only {tempo_ok} of {n} clips"
    );
    assert!(f_mean >= 0.7, "mean beat F-measure {f_mean:.2}");
}

#[test]
fn a_drifting_dance_is_followed() {
    // A dance choreographed at one tempo, then time-stretched by a slow drift (±6 %):
    // the grid must follow the drift, not the mean tempo.
    let c = clip(5, 7, 40.0);
    let m = &c.dance.motion;
    let n = m.num_frames();
    // Output frame t shows source time s(t) = t + A·sin(2πt/N)·N/(2π) frames: the local
    // rate 1 + A·cos(2πt/N) drifts by ±A.
    let a = 0.06f64;
    let warp = |t: f64| {
        t + a * (n as f64 / std::f64::consts::TAU) * (std::f64::consts::TAU * t / n as f64).sin()
    };
    let mut data = Vec::with_capacity(m.data().len());
    let mut t = 0.0f64;
    while warp(t) < (n - 1) as f64 {
        let s = warp(t);
        let k = s.floor() as usize;
        let f = (s - k as f64) as f32;
        let (x, y) = (m.frame(k), m.frame((k + 1).min(n - 1)));
        data.extend(x.iter().zip(y).map(|(p, q)| p + (q - p) * f));
        t += 1.0;
    }
    let warped = retarget::Motion::new(30.0, data).unwrap();
    // Truth beats in warped time: invert the warp by bisection.
    let inverse = |s: f64| {
        let (mut lo, mut hi) = (0.0f64, 2.0 * n as f64);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if warp(mid) < s {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    };
    let beats: Vec<f64> = truth_beats(&c)
        .into_iter()
        .map(|b| inverse(b * 30.0) / 30.0)
        .filter(|&b| b < f64::from(warped.duration_s()))
        .collect();
    let found = find_motion_beats(&warped).unwrap();
    let f = f_measure(&beats, &found.grid_s, 0.07);
    eprintln!(
        "drifting: {:.1} BPM median, range {:.1}–{:.1}, F {f:.2}",
        found.tempo_bpm, found.bpm_range.0, found.bpm_range.1
    );
    assert!(f >= 0.8, "F {f:.2} on a drifting dance");
    assert!(
        found.bpm_range.1 / found.bpm_range.0 > 1.06,
        "{:?}",
        found.bpm_range
    );
}

#[test]
fn the_music_is_made_on_the_motion_beats() {
    let c = clip(12, 3, 30.0);
    let opts = AccompanyOptions::new(1);
    let acc = accompany_clip("x", &c.dance.motion, &opts).unwrap();
    let truth = &acc.music.truth;
    // Every beat of the grid inside the clip is a beat of the music, to float precision.
    let grid = &acc.beats.grid_s;
    assert!(grid.len() >= 8);
    for (i, &g) in grid.iter().enumerate() {
        assert!(
            (f64::from(truth.beat_times_s[i]) - g).abs() < 1e-4,
            "beat {i}: music {} vs motion {g}",
            truth.beat_times_s[i]
        );
    }
    // The music covers the motion, and its bars are whole.
    assert!(truth.duration_s >= c.dance.motion.duration_s());
    assert_eq!(
        truth.beat_times_s.len(),
        4 * (truth.bar_starts_s.len() - 1) + 1
    );
    assert_eq!(acc.record.pulse, Pulse::Clear);
    // The beats are audible where they were put: the project's beat tracker on the
    // rendered audio finds them (±70 ms).
    let audio = music::audio::Audio {
        samples: acc.music.samples.clone(),
        sample_rate: acc.music.sample_rate,
    };
    let frames = music::features::extract_frames(&audio).unwrap();
    let heard = music::features::beat_track_frames(&frames);
    let f = f_measure(grid, &heard.beats_s, 0.07);
    eprintln!(
        "tracked in the audio: {:.1} BPM (grid {:.1}), F {f:.2}",
        heard.tempo_bpm, acc.record.tempo_bpm
    );
    assert!(f >= 0.8, "audible beats F {f:.2}");
}

/// Writes procedural dances as BVH under `src/<subject>/` and imports them.
fn imported_corpus(root: &Path) -> std::path::PathBuf {
    let src = root.join("src");
    for (subject, genres) in [("60", [5u8, 13, 0]), ("61", [12, 2, 8])] {
        std::fs::create_dir_all(src.join(subject)).unwrap();
        for (t, &g) in genres.iter().enumerate() {
            let c = clip(g, 100 + u64::from(g), 12.0);
            let text = retarget::bvh::bvh_string(&c.dance.motion, &Skeleton::smpl_neutral());
            std::fs::write(
                src.join(subject)
                    .join(format!("{subject}_{:02}.bvh", t + 1)),
                text,
            )
            .unwrap();
        }
    }
    let out = root.join("imported");
    let opts = ImportOptions {
        source: "procedural test".into(),
        licence: "test licence".into(),
        fps_override: None,
    };
    import_bvh_folders(&[src], &out, &opts).unwrap();
    out
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_corpus_keeps_split_and_provenance_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let from = imported_corpus(dir.path());
    let a = dir.path().join("a");
    let report = accompany_corpus(&from, &a, &AccompanyOptions::new(5), |_, _| {}).unwrap();
    assert_eq!(report.clips.len(), 6);
    // Same seed, same bytes; another seed, other music but the same motion.
    let b = dir.path().join("b");
    accompany_corpus(&from, &b, &AccompanyOptions::new(5), |_, _| {}).unwrap();
    let (ta, tb) = (read_tree(&a), read_tree(&b));
    let differing: Vec<&String> = ta.keys().filter(|k| ta.get(*k) != tb.get(*k)).collect();
    assert!(differing.is_empty(), "{differing:?}");
    let c = dir.path().join("c");
    accompany_corpus(&from, &c, &AccompanyOptions::new(6), |_, _| {}).unwrap();
    let tc = read_tree(&c);
    let input = read_tree(&from);
    for (k, bytes) in &ta {
        if k.starts_with("motion") {
            assert_eq!(Some(bytes), input.get(k), "{k}: motion changed");
            assert_eq!(Some(bytes), tc.get(k), "{k}");
        }
    }
    assert!(ta
        .keys()
        .any(|k| k.starts_with("music") && ta.get(k) != tc.get(k)));
    // The import's split, unchanged, and honoured by the dataset.
    assert_eq!(
        json(&a.join("splits.json")),
        json(&from.join("splits.json"))
    );
    let ds = Dataset::open(&a, &Default::default()).unwrap();
    let splits = json(&from.join("splits.json"));
    for split in Split::ALL {
        for clip in ds.clips(split) {
            assert_eq!(splits[&clip.name], split.name(), "{}", clip.name);
            assert!(
                clip.music.as_ref().is_some_and(|m| m.is_file()),
                "{}",
                clip.name
            );
            assert!(clip.genre.is_some(), "{}: no genre", clip.name);
        }
    }
    // Provenance kept, how the music was made added.
    let (mi, ma) = (
        json(&from.join("corpus.json")),
        json(&a.join("corpus.json")),
    );
    assert_eq!(ma["licence"], mi["licence"]);
    assert_eq!(ma["source"], mi["source"]);
    assert_eq!(ma["accompaniment"]["seed"], 5);
    for (ci, ca) in mi["clips"]
        .as_array()
        .unwrap()
        .iter()
        .zip(ma["clips"].as_array().unwrap())
    {
        assert_eq!(ci["source_file"], ca["source_file"]);
        assert_eq!(ci["split"], ca["split"]);
        let acc = &ca["accompaniment"];
        assert!(acc["tempo_bpm"].as_f64().unwrap() > 60.0, "{acc}");
        assert!(acc["beats"].as_u64().unwrap() >= 8, "{acc}");
        assert!(acc["style"].is_string() && acc["seed"] == 5, "{acc}");
        let name = ca["name"].as_str().unwrap();
        let truth = json(&a.join("beats").join(format!("{name}.json")));
        assert_eq!(truth["genre_name"], acc["style"]);
        assert_eq!(json(&a.join("genres.json"))[name], acc["style"]);
    }
    assert!(std::fs::read_to_string(a.join("README.md"))
        .unwrap()
        .contains("test licence"));
    // A style per subject labels that subject's clips, and only those.
    let d = dir.path().join("d");
    let mut opts = AccompanyOptions::new(5);
    opts.subject_styles.insert("61".into(), 10);
    accompany_corpus(&from, &d, &opts, |_, _| {}).unwrap();
    let genres = json(&d.join("genres.json"));
    for (clip, g) in genres.as_object().unwrap() {
        if clip.starts_with("61_") {
            assert_eq!(g, "Dai", "{clip}");
        } else {
            assert_eq!(g, &json(&a.join("genres.json"))[clip], "{clip}");
        }
    }
}

/// A T×147 f32 `.npy` of `data` (any values, any length), written by hand.
fn write_raw_npy(path: &Path, data: &[f32]) {
    let header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, 147), }}",
        data.len() / 147
    );
    let pad = 64 - (10 + header.len() + 1) % 64;
    let h = format!("{header}{}\n", " ".repeat(pad));
    let mut npy = b"\x93NUMPY\x01\x00".to_vec();
    npy.extend_from_slice(&(h.len() as u16).to_le_bytes());
    npy.extend_from_slice(h.as_bytes());
    for x in data {
        npy.extend_from_slice(&x.to_le_bytes());
    }
    std::fs::write(path, npy).unwrap();
}

/// One error line (the error and its causes).
fn line(e: &dyn std::error::Error) -> String {
    retarget::error::one_line(e)
}

fn no_leftovers(dir: &Path) {
    let stray: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".mathdance-accompany")
        })
        .collect();
    assert!(stray.is_empty(), "temporary folder left behind");
}

#[test]
fn bad_input_is_one_error_naming_the_file_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let opts = AccompanyOptions::new(0);
    let out = dir.path().join("out");
    // No motion folder.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = accompany_corpus(&empty, &out, &opts, |_, _| {}).unwrap_err();
    assert!(line(&e).contains("motion"), "{}", line(&e));
    assert!(!out.exists());
    // A zero-length clip.
    let from = imported_corpus(dir.path());
    let zero = from.join("motion").join("60_60_01.npy");
    let good = std::fs::read(&zero).unwrap();
    write_raw_npy(&zero, &[]);
    let e = accompany_corpus(&from, &out, &opts, |_, _| {}).unwrap_err();
    assert!(line(&e).contains("60_60_01.npy"), "{}", line(&e));
    assert!(!out.exists());
    no_leftovers(dir.path());
    // A clip too short to hold a tempo is kept, without music, and says why.
    let short = retarget::Motion::rest(30.0, 40, glam::Vec3::ZERO).unwrap();
    retarget::motion_io::write_npy(&zero, &short).unwrap();
    let r = accompany_corpus(&from, &out, &opts, |_, _| {}).unwrap();
    assert!(r.unaccompanied["60_60_01"].1.contains("too short"), "{r:?}");
    assert_eq!(r.clips.len(), 5);
    assert!(out.join("motion/60_60_01.npy").is_file());
    assert!(!out.join("music/60_60_01.wav").exists());
    let manifest = json(&out.join("corpus.json"));
    let entry = manifest["clips"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "60_60_01")
        .unwrap();
    assert!(entry["unaccompanied"]
        .as_str()
        .unwrap()
        .contains("too short"));
    std::fs::remove_dir_all(&out).unwrap();
    // A NaN in the motion is an error naming the file.
    let mut data = short.data().to_vec();
    data.extend(std::iter::repeat_n(0.0, 147 * 100));
    data[147 * 50 + 3] = f32::NAN;
    std::fs::write(&zero, b"").unwrap();
    write_raw_npy(&zero, &data);
    let e = accompany_corpus(&from, &out, &opts, |_, _| {}).unwrap_err();
    assert!(line(&e).contains("60_60_01.npy"), "{}", line(&e));
    assert!(!out.exists());
    no_leftovers(dir.path());
    std::fs::write(&zero, good).unwrap();
    // A clip missing from the split.
    let splits = from.join("splits.json");
    let text = std::fs::read_to_string(&splits).unwrap();
    std::fs::write(&splits, text.replace("\"60_60_01\"", "\"renamed\"")).unwrap();
    let e = accompany_corpus(&from, &out, &opts, |_, _| {}).unwrap_err();
    assert!(line(&e).contains("splits.json"), "{}", line(&e));
    std::fs::write(&splits, text).unwrap();
    // A style for a subject the corpus does not hold is refused, naming the manifest.
    let mut typo = AccompanyOptions::new(0);
    typo.subject_styles.insert("6O".into(), 14);
    let e = accompany_corpus(&from, &out, &typo, |_, _| {}).unwrap_err();
    assert!(
        line(&e).contains("corpus.json") && line(&e).contains("6O"),
        "{}",
        line(&e)
    );
    // An existing output is refused.
    std::fs::create_dir_all(&out).unwrap();
    let e = accompany_corpus(&from, &out, &opts, |_, _| {}).unwrap_err();
    assert!(line(&e).contains("already exists"), "{}", line(&e));
}
