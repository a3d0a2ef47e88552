//! The causal online beat tracker: accuracy after a few beats, tempo changes, silence.

use music::audio::synth::{click_track, drum_track};
use music::audio::Audio;
use music::beats::{f_measure, BeatState, OnlineBeatTracker};
use music::features::{extract, extract_frames, COL_ONSET, FEATURE_FPS};

/// The tracker states of the live pipeline (the extractor's own tracker).
fn run(audio: &Audio) -> Vec<BeatState> {
    extract_frames(audio)
        .unwrap()
        .iter()
        .map(|f| f.beat)
        .collect()
}

/// The tracker fed the full-band onset alone (no bass band).
fn run_full_band(audio: &Audio) -> Vec<BeatState> {
    let onset: Vec<f32> = extract(audio)
        .unwrap()
        .iter()
        .map(|f| f[COL_ONSET])
        .collect();
    let mut tracker = OnlineBeatTracker::new(FEATURE_FPS);
    onset.iter().map(|&o| tracker.push_frame(o)).collect()
}

fn beats_of(states: &[BeatState]) -> Vec<f64> {
    states
        .iter()
        .filter(|s| s.is_beat)
        .map(|s| s.last_beat_s)
        .collect()
}

fn after(xs: &[f64], t: f64) -> Vec<f64> {
    xs.iter().copied().filter(|&x| x >= t).collect()
}

#[test]
fn online_f_measure_after_four_beats_and_tempo_on_synth_tracks() {
    let mut lines = Vec::new();
    let mut ok = true;
    for bpm in [60.0, 75.0, 90.0, 100.0, 120.0, 140.0, 160.0, 180.0, 200.0] {
        for (kind, (audio, truth)) in [
            ("drum", drum_track(bpm, 15.0, 48_000, 0.3)),
            ("click", click_track(bpm, 15.0, 44_100, 0.25)),
        ] {
            for (feed, states) in [("bands", run(&audio)), ("full", run_full_band(&audio))] {
                let start = truth[4] - 0.035;
                let f = f_measure(
                    &after(&truth, start),
                    &after(&beats_of(&states), start),
                    0.07,
                );
                let last = states.last().unwrap();
                let terr = (f64::from(last.tempo_bpm) / bpm - 1.0).abs();
                lines.push(format!(
                    "{kind} {bpm} ({feed}): F {f:.3}, tempo {:.2}, conf {:.2}",
                    last.tempo_bpm, last.confidence
                ));
                ok &= f >= 0.8 && terr < 0.02;
            }
        }
    }
    let text = lines.join("\n");
    println!("{text}");
    assert!(ok, "{text}");
}

#[test]
fn online_follows_100_to_130_bpm_within_four_beats() {
    let sr = 44_100;
    let (a, _) = drum_track(100.0, 10.0, sr, 0.0);
    let (b, truth_b) = drum_track(130.0, 10.0, sr, 0.0);
    let change_s = a.duration_s();
    let mut samples = a.samples.clone();
    samples.extend_from_slice(&b.samples);
    let states = run(&Audio {
        sample_rate: sr,
        samples,
    });
    let truth: Vec<f64> = truth_b.iter().map(|t| t + change_s).collect();
    // From the fifth beat after the change on, the tracker must be at 130 BPM and on
    // the new beats.
    let settle = truth[4] - 0.035;
    let frame = ((settle + 1.0 / 30.0) * 30.0) as usize;
    let wrong: Vec<(usize, f32)> = states[frame..]
        .iter()
        .enumerate()
        .filter(|(_, s)| (s.tempo_bpm / 130.0 - 1.0).abs() > 0.03)
        .map(|(i, s)| (frame + i, s.tempo_bpm))
        .take(5)
        .collect();
    assert!(wrong.is_empty(), "tempo not 130 after 4 beats: {wrong:?}");
    let f = f_measure(
        &after(&truth, settle),
        &after(&beats_of(&states), settle),
        0.07,
    );
    assert!(f >= 0.8, "F-measure after the change {f:.3}");
}

#[test]
fn silence_gives_no_beats_and_music_after_silence_recovers() {
    let sr = 48_000;
    let silent = Audio {
        sample_rate: sr,
        samples: vec![0.0; sr as usize * 5],
    };
    let states = run(&silent);
    assert!(states.iter().all(|s| !s.is_beat && s.confidence == 0.0));
    // music, 6 s of silence, music again
    let (m1, _) = click_track(120.0, 8.0, sr, 0.0);
    let (m2, truth2) = click_track(90.0, 10.0, sr, 0.0);
    let mut samples = m1.samples.clone();
    samples.extend(std::iter::repeat_n(0.0, sr as usize * 6));
    let restart = samples.len() as f64 / f64::from(sr);
    samples.extend_from_slice(&m2.samples);
    let states = run(&Audio {
        sample_rate: sr,
        samples,
    });
    let beats = beats_of(&states);
    let in_silence = beats
        .iter()
        .filter(|&&b| b > 8.0 + 1.5 && b < restart - 0.1)
        .count();
    assert_eq!(in_silence, 0, "beats flagged in silence: {beats:?}");
    let truth: Vec<f64> = truth2.iter().map(|t| t + restart).collect();
    let settle = truth[4] - 0.035;
    let f = f_measure(&after(&truth, settle), &after(&beats, settle), 0.07);
    assert!(f >= 0.8, "F after silence {f:.3}");
}

/// A fast pulse as onset frames: a one-frame spike at every beat of `period` frames
/// from frame 5; `strong(k)` tells whether beat `k` is the accented one (more onset and
/// more bass). Returns the states and the spikes' frame indices.
fn fast_pulse(
    period: f64,
    frames: usize,
    strong: impl Fn(usize) -> bool,
) -> (Vec<BeatState>, Vec<(usize, bool)>) {
    let mut tracker = OnlineBeatTracker::new(FEATURE_FPS);
    let mut spikes = Vec::new();
    let mut k = 0;
    let states = (0..frames)
        .map(|i| {
            let at = (5.0 + k as f64 * period).round() as usize;
            let (full, bass) = if i == at {
                let s = strong(k);
                spikes.push((i, s));
                k += 1;
                if s {
                    (1.3, 1.3)
                } else {
                    (1.0, 0.6)
                }
            } else {
                (0.02, 0.01)
            };
            tracker.push_frame_bands(full, bass)
        })
        .collect();
    (states, spikes)
}

/// The frame of `beat_s` on the onset clock (the inverse of `frame_time_s`).
fn frame_of(beat_s: f64) -> f64 {
    let fps = f64::from(FEATURE_FPS);
    let lag_s = music::beats::frame_time_s(100.0, FEATURE_FPS) - 100.0 / fps;
    (beat_s - lag_s) * fps
}

#[test]
fn the_accent_beat_is_the_stronger_half_of_a_fast_pulse_and_follows_it_when_it_moves() {
    // 170 BPM (10.6 frames a beat): every other beat a little louder, too little for
    // the tracker to halve the tempo; after 20 s the accent moves to the other half.
    // (Accents predicted up to two beats ahead: none counted past the move or the end.)
    let period = 30.0 * 60.0 / 170.0;
    let switch = 600;
    let (states, spikes) = fast_pulse(period, 1200, |k| {
        let moved = (5.0 + k as f64 * period) >= switch as f64;
        (k % 2 == 0) != moved
    });
    let at_strong = |lo: usize, hi: usize| {
        let (mut on, mut all) = (0, 0);
        for s in states[lo..hi].iter().filter(|s| s.is_beat) {
            assert!(
                (s.tempo_bpm / 170.0 - 1.0).abs() < 0.04,
                "tracked {} BPM",
                s.tempo_bpm
            );
            let f = frame_of(s.accent_beat_s);
            let nearest = spikes
                .iter()
                .min_by(|a, b| (a.0 as f64 - f).abs().total_cmp(&(b.0 as f64 - f).abs()))
                .unwrap();
            assert!((nearest.0 as f64 - f).abs() < 2.0, "accent at frame {f}");
            all += 1;
            on += usize::from(nearest.1);
        }
        (on, all)
    };
    let (on, all) = at_strong(200, switch - 25);
    assert!(
        all > 20 && on == all,
        "{on} of {all} accents on the louder beats"
    );
    // Within 10 s of the move (the halves are scored over the last 16 beats, and the
    // side changes once the other has been the better on average for a while), and
    // from then on.
    let (on, all) = at_strong(switch + 300, 1200 - 25);
    assert!(
        all > 20 && on == all,
        "{on} of {all} accents on the louder beats after the move"
    );
}

#[test]
fn an_even_pulse_keeps_its_accent_half() {
    // Halves within a few per cent of each other (no accent): the accent stays on one
    // half rather than flipping with every beat's small differences.
    let period = 30.0 * 60.0 / 170.0;
    let (states, _) = fast_pulse(period, 1200, |k| (k * 7919) % 3 == 0);
    let accents: Vec<f64> = states[200..]
        .iter()
        .filter(|s| s.is_beat)
        .map(|s| frame_of(s.accent_beat_s))
        .collect();
    assert!(accents.len() > 40);
    let parity = |f: f64| (((f - accents[0]) / period).round() as i64).rem_euclid(2);
    let flips = accents
        .windows(2)
        .filter(|w| parity(w[0]) != parity(w[1]))
        .count();
    assert!(flips <= 2, "the accent half flipped {flips} times");
}
