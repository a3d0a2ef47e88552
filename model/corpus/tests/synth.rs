//! The procedural corpus: determinism and plausibility of music and dance.

use corpus::synth::corpus::{generate_clip, generate_corpus, CorpusSpec, GeneratedClip};
use corpus::synth::dance::ground::{CENTRE_RADIUS_M, FOOT_JOINTS};
use corpus::synth::dance::{Primitive, JOINT_LIMITS};
use corpus::synth::music::truth::BeatTruth;
use glam::Vec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use retarget::fk::forward_kinematics_motion;
use retarget::skeleton::{Joint, Skeleton};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

fn tiny_spec(seed: u64) -> CorpusSpec {
    CorpusSpec {
        minutes: 0.5,
        seed,
        sample_rate: 22_050,
        min_clip_s: 10.0,
        max_clip_s: 14.0,
    }
}

/// All files below `dir`, relative path → bytes (also the accompaniment tests').
pub(crate) fn read_tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// One clip of every genre, ~`secs` long, from `seed`.
fn clips_of_every_genre(seed: u64, secs: f32) -> Vec<GeneratedClip> {
    let skel = Skeleton::smpl_neutral();
    (0..16u8)
        .map(|g| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed + u64::from(g));
            generate_clip(&format!("g{g}"), g, secs, 22_050, &skel, &mut rng).unwrap()
        })
        .collect()
}

#[test]
fn same_seed_gives_identical_bytes_and_other_seeds_differ() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let c = tempfile::tempdir().unwrap();
    let ra = generate_corpus(a.path(), &tiny_spec(7), |_, _| {}).unwrap();
    generate_corpus(b.path(), &tiny_spec(7), |_, _| {}).unwrap();
    generate_corpus(c.path(), &tiny_spec(8), |_, _| {}).unwrap();
    let (ta, tb, tc) = (
        read_tree(a.path()),
        read_tree(b.path()),
        read_tree(c.path()),
    );
    assert!(ra.clips.len() >= 2);
    assert!(
        ra.total_s >= 30.0,
        "asked for 0.5 min, got {} s",
        ra.total_s
    );
    assert!(ta.keys().any(|k| k.ends_with(".npy")) && ta.keys().any(|k| k.ends_with(".wav")));
    assert_eq!(ta, tb, "same seed must give the same bytes");
    // Different seed: different clip names, and different content for the same index.
    let npy_a: Vec<&Vec<u8>> = ta
        .iter()
        .filter(|(k, _)| k.ends_with(".npy"))
        .map(|(_, v)| v)
        .collect();
    let npy_c: Vec<&Vec<u8>> = tc
        .iter()
        .filter(|(k, _)| k.ends_with(".npy"))
        .map(|(_, v)| v)
        .collect();
    assert_ne!(npy_a[0], npy_c[0]);
    let wav_a: Vec<&Vec<u8>> = ta
        .iter()
        .filter(|(k, _)| k.ends_with(".wav"))
        .map(|(_, v)| v)
        .collect();
    let wav_c: Vec<&Vec<u8>> = tc
        .iter()
        .filter(|(k, _)| k.ends_with(".wav"))
        .map(|(_, v)| v)
        .collect();
    assert_ne!(wav_a[0], wav_c[0]);
    // The layout the dataset reader expects, and an honest README.
    assert!(ta.contains_key("genres.json") && ta.contains_key("README.md"));
    let readme = String::from_utf8(ta["README.md"].clone()).unwrap();
    assert!(readme.contains("not human"));
    assert_eq!(
        ta.keys().filter(|k| k.starts_with("beats/")).count(),
        ra.clips.len()
    );
}

#[test]
fn joint_angles_stay_inside_the_documented_ranges() {
    for clip in clips_of_every_genre(100, 16.0) {
        let m = &clip.dance.motion;
        for t in 0..m.num_frames() {
            let pose = m.pose(t);
            for (j, lim) in JOINT_LIMITS.iter().enumerate() {
                let mut v = lim.from_mat3(&pose.local[j]);
                if j == Joint::Pelvis.index() {
                    v.y = 0.0; // the heading is free
                }
                let excess = lim.excess_deg(v);
                assert!(
                    excess < 0.5,
                    "genre {} frame {t} joint {j}: {excess}° outside",
                    clip.music.truth.genre
                );
            }
        }
    }
}

#[test]
fn lowest_foot_touches_the_floor_on_every_frame_and_stance_foot_stays_put() {
    let skel = Skeleton::smpl_neutral();
    let mut slides = Vec::new();
    for clip in clips_of_every_genre(200, 16.0) {
        let fk = forward_kinematics_motion(&skel, &clip.dance.motion);
        for (t, f) in fk.iter().enumerate() {
            let min_y = FOOT_JOINTS
                .iter()
                .map(|j| f.positions[j.index()].y)
                .fold(f32::INFINITY, f32::min);
            assert!(min_y.abs() < 0.02, "frame {t}: lowest foot at {min_y} m");
        }
        // The dancer stays on its dance floor.
        for f in &fk {
            let p = f.positions[0];
            let r = (p.x * p.x + p.z * p.z).sqrt();
            assert!(
                r < CENTRE_RADIUS_M + 0.3,
                "root wandered {r} m from the centre"
            );
        }
        // Skating: a toe joint on the floor (< 2 cm) on two consecutive frames moves
        // horizontally by how much?
        for w in fk.windows(2) {
            for j in [Joint::LeftFoot, Joint::RightFoot] {
                let (a, b) = (w[0].positions[j.index()], w[1].positions[j.index()]);
                if a.y < 0.005 && b.y < 0.005 {
                    slides.push(Vec3::new(b.x - a.x, 0.0, b.z - a.z).length());
                }
            }
        }
    }
    slides.sort_by(f32::total_cmp);
    let median = slides[slides.len() / 2];
    let p90 = slides[slides.len() * 9 / 10];
    eprintln!(
        "planted-toe slide per frame: median {median:.4} m, p90 {p90:.4} m over {} samples",
        slides.len()
    );
    assert!(median < 0.003, "median planted-foot slide {median} m/frame");
    assert!(p90 < 0.006, "p90 planted-foot slide {p90} m/frame");
}

/// BAS-like score: mean over `beats` (frames) of exp(−d²/2σ²), d = distance to the
/// nearest kinetic-speed minimum, σ = 3 frames.
fn beat_score(minima: &[f32], beats: &[f32]) -> f32 {
    let s2 = 2.0 * 3.0f32 * 3.0;
    let total: f32 = beats
        .iter()
        .map(|b| {
            let d = minima
                .iter()
                .map(|m| (m - b).abs())
                .fold(f32::INFINITY, f32::min);
            (-d * d / s2).exp()
        })
        .sum();
    total / beats.len().max(1) as f32
}

fn speed_minima(skel: &Skeleton, clip: &GeneratedClip) -> Vec<f32> {
    let fk = forward_kinematics_motion(skel, &clip.dance.motion);
    let speed: Vec<f32> = fk
        .windows(2)
        .map(|w| {
            (0..24)
                .map(|j| (w[1].positions[j] - w[0].positions[j]).length())
                .sum::<f32>()
                / 24.0
        })
        .collect();
    // speed[i] is between frames i and i+1: centre it at i + 0.5.
    (1..speed.len() - 1)
        .filter(|&i| speed[i] < speed[i - 1] && speed[i] <= speed[i + 1])
        .map(|i| i as f32 + 0.5)
        .collect()
}

fn beat_frames(truth: &BeatTruth, shift_beats: f32) -> Vec<f32> {
    let period = truth.beat_period_s();
    truth.beat_times_s[..truth.beat_times_s.len() - 1]
        .iter()
        .map(|b| (b + shift_beats * period) * 30.0)
        .collect()
}

#[test]
fn speed_minima_land_on_the_beats() {
    let skel = Skeleton::smpl_neutral();
    let (mut on, mut off) = (0.0, 0.0);
    let clips = clips_of_every_genre(300, 20.0);
    for clip in &clips {
        let minima = speed_minima(&skel, clip);
        let a = beat_score(&minima, &beat_frames(&clip.music.truth, 0.0));
        let b = beat_score(&minima, &beat_frames(&clip.music.truth, 0.5));
        eprintln!(
            "genre {:2} bpm {:5.1}: on-beat {a:.3}, half-beat-shifted {b:.3}",
            clip.music.truth.genre, clip.music.truth.bpm
        );
        on += a;
        off += b;
    }
    let n = clips.len() as f32;
    let (on, off) = (on / n, off / n);
    eprintln!("mean on-beat {on:.3}, shifted {off:.3}");
    assert!(on > 0.5, "on-beat score {on}");
    assert!(on > 1.5 * off, "on-beat {on} vs half-beat-shifted {off}");
}

#[test]
fn all_sixteen_styles_and_at_least_thirty_primitives_are_danced() {
    let clips = clips_of_every_genre(400, 30.0);
    let genres: BTreeSet<u8> = clips.iter().map(|c| c.music.truth.genre).collect();
    assert_eq!(genres.len(), 16);
    let used: BTreeSet<Primitive> = clips
        .iter()
        .flat_map(|c| {
            c.dance
                .phrases
                .iter()
                .flat_map(|p| p.layers.iter().map(|l| l.primitive))
        })
        .collect();
    eprintln!("{} of {} primitives used", used.len(), Primitive::ALL.len());
    assert!(used.len() >= 30, "only {} primitives used", used.len());
    let bpms: BTreeSet<u32> = clips
        .iter()
        .map(|c| c.music.truth.bpm.round() as u32)
        .collect();
    assert!(bpms.len() >= 10, "tempos too uniform: {bpms:?}");
}

#[test]
fn music_is_normalised_and_beats_are_audible() {
    let skel = Skeleton::smpl_neutral();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let clip = generate_clip("m", 5, 20.0, 22_050, &skel, &mut rng).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.wav");
    corpus::synth::music::wav::write_wav(&path, &clip.music.samples, 22_050).unwrap();
    let mut r = hound::WavReader::open(&path).unwrap();
    assert_eq!(r.spec().channels, 1);
    let s: Vec<i16> = r.samples::<i16>().map(Result::unwrap).collect();
    let peak = s.iter().map(|x| i32::from(*x).abs()).max().unwrap();
    assert!(peak > 26_000 && peak < 32_000, "peak {peak}");
    // Energy right after each beat of a loud section beats the energy just before it.
    let truth = &clip.music.truth;
    let rms = |a: f32, b: f32| {
        let (i, j) = ((a * 22_050.0) as usize, (b * 22_050.0) as usize);
        let w = &clip.music.samples[i.min(j)..j.min(clip.music.samples.len())];
        (w.iter().map(|x| x * x).sum::<f32>() / w.len().max(1) as f32).sqrt()
    };
    let (mut after, mut before) = (0.0, 0.0);
    for &b in &truth.beat_times_s[1..truth.beat_times_s.len() - 1] {
        if truth.energy_at(b) > 0.4 {
            after += rms(b, b + 0.05);
            before += rms(b - 0.06, b - 0.01);
        }
    }
    assert!(after > 1.3 * before, "after {after} before {before}");
}
