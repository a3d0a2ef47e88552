//! The trackers' tempo octave (offline and online) and sub-frame beat times, on
//! synthetic drums: eighth-note hats between a kick and a snare are a subdivision, not
//! the beat (the accent check of `beat_track_bands`, and the online tracker's); a
//! backbeat (snare on 2 and 4 over a kick on every beat) is not halved; beats fall
//! between feature frames, so the tempo read off the tracked beats (median inter-beat
//! interval, as mir_eval reads it) is not rounded to a whole number of frames.

use music::audio::synth::drum_track;
use music::audio::Audio;
use music::beats::scores::tempo_from_beats;
use music::beats::{beat_track, f_measure};
use music::features::{beat_track_frames, extract_frames, COL_ONSET, FEATURE_FPS};

const SR: u32 = 22_050;

/// A deterministic noise source (xorshift), so the audio is the same on every run.
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }
}

fn add(buf: &mut [f32], t_s: f64, sound: impl Iterator<Item = f32>) {
    let start = (t_s * f64::from(SR)).round() as usize;
    for (x, s) in buf.iter_mut().skip(start).zip(sound) {
        *x += s;
    }
}

/// A rock beat at `bpm`: kick on 1 and 3, snare on 2 and 4, and a closed hi-hat on every
/// eighth note, as loud on the "and" as on the beat. Returns the audio and the beats.
fn rock_beat(bpm: f64, duration_s: f64, offset_s: f64) -> (Audio, Vec<f64>) {
    rock_beat_with(bpm, duration_s, offset_s, (f64::INFINITY, 1.0))
}

/// [`rock_beat`] whose hats on the "and" are `gain` times as loud from `from_s` on
/// (`(from_s, gain)`): the accents on the beats weaken within the song.
fn rock_beat_with(
    bpm: f64,
    duration_s: f64,
    offset_s: f64,
    (from_s, gain): (f64, f32),
) -> (Audio, Vec<f64>) {
    let n = (duration_s * f64::from(SR)) as usize;
    let mut buf = vec![0.0f32; n];
    let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
    let period = 60.0 / bpm;
    let beats: Vec<f64> = (0..)
        .map(|k| offset_s + k as f64 * period)
        .take_while(|&t| t < duration_s - 0.2)
        .collect();
    let sr = SR as f32;
    for (i, &b) in beats.iter().enumerate() {
        if i % 2 == 0 {
            // Kick: a sine falling from 110 to 50 Hz, 150 ms.
            let kick = (0..(0.15 * sr) as usize).map(|j| {
                let t = j as f32 / sr;
                let f = 50.0 + 60.0 * (-t / 0.03).exp();
                0.9 * (-t / 0.05).exp() * (2.0 * std::f32::consts::PI * f * t).sin()
            });
            add(&mut buf, b, kick);
        } else {
            // Snare: noise and a 190 Hz body, 120 ms.
            let body: Vec<f32> = (0..(0.12 * sr) as usize)
                .map(|j| {
                    let t = j as f32 / sr;
                    (-t / 0.04).exp()
                        * (0.5 * noise.next()
                            + 0.3 * (2.0 * std::f32::consts::PI * 190.0 * t).sin())
                })
                .collect();
            add(&mut buf, b, body.into_iter());
        }
        for half in [0.0, 0.5] {
            let level = if half > 0.0 && b >= from_s { gain } else { 1.0 };
            // Closed hat: high-passed noise, 40 ms.
            let mut prev = 0.0f32;
            let hat: Vec<f32> = (0..(0.04 * sr) as usize)
                .map(|j| {
                    let w = noise.next();
                    let hp = w - prev;
                    prev = w;
                    0.5 * level * (-(j as f32 / sr) / 0.012).exp() * hp
                })
                .collect();
            add(&mut buf, b + half * period, hat.into_iter());
        }
    }
    (
        Audio {
            sample_rate: SR,
            samples: buf,
        },
        beats,
    )
}

fn onset_of(audio: &Audio) -> Vec<f32> {
    extract_frames(audio)
        .unwrap()
        .iter()
        .map(|f| f.values[COL_ONSET])
        .collect()
}

#[test]
fn eighth_note_hats_between_kick_and_snare_are_a_subdivision_not_the_beat() {
    let mut report = Vec::new();
    let mut ok = true;
    for bpm in [70.0, 80.0, 90.0, 100.0] {
        let (audio, truth) = rock_beat(bpm, 30.0, 0.3);
        let frames = extract_frames(&audio).unwrap();
        let track = beat_track_frames(&frames);
        // The full band alone (no accent check), for the report.
        let full = beat_track(&onset_of(&audio), FEATURE_FPS);
        let f = f_measure(&truth, &track.beats_s, 0.07);
        let err = (f64::from(track.tempo_bpm) / bpm - 1.0).abs();
        report.push(format!(
            "{bpm} BPM: {:.1} BPM, F {f:.3} (full band alone {:.1} BPM)",
            track.tempo_bpm, full.tempo_bpm
        ));
        ok &= err < 0.02 && f >= 0.9;
    }
    let text = report.join("\n");
    println!("{text}");
    assert!(ok, "{text}");
}

#[test]
fn a_backbeat_is_not_halved_by_the_accent_check() {
    let mut report = Vec::new();
    let mut ok = true;
    for bpm in [90.0, 120.0, 140.0] {
        let (audio, truth) = drum_track(bpm, 20.0, SR, 0.25);
        let track = beat_track_frames(&extract_frames(&audio).unwrap());
        let f = f_measure(&truth, &track.beats_s, 0.07);
        let err = (f64::from(track.tempo_bpm) / bpm - 1.0).abs();
        report.push(format!("{bpm} BPM: {:.1} BPM, F {f:.3}", track.tempo_bpm));
        ok &= err < 0.02 && f >= 0.9;
    }
    let text = report.join("\n");
    println!("{text}");
    assert!(ok, "{text}");
}

#[test]
fn beat_intervals_are_not_whole_frames() {
    // An onset envelope of broad pulses (a raised cosine 8 frames wide, as a strummed or
    // legato onset smears over several frames) at 131 BPM: 13.74 frames a beat at 30 fps.
    // Whole-frame beats give a median interval of 14 frames (128.6 BPM, 1.9 % slow) or 13
    // (138.5 BPM, 5.7 % fast).
    let mut report = Vec::new();
    let mut ok = true;
    for bpm in [97.0f64, 131.0, 163.0] {
        let period = 60.0 * f64::from(FEATURE_FPS) / bpm;
        let onset: Vec<f32> = (0..900)
            .map(|t| {
                let phase = (t as f64 / period).fract();
                let d = phase.min(1.0 - phase) * period; // frames from the nearest beat
                if d < 4.0 {
                    (0.5 + 0.5 * (std::f64::consts::PI * d / 4.0).cos()) as f32
                } else {
                    0.0
                }
            })
            .collect();
        let beats = music::beats::track_beats(&onset, FEATURE_FPS, bpm as f32);
        let median = tempo_from_beats(&beats);
        report.push(format!("{bpm} BPM: median interval {median:.2} BPM"));
        ok &= (median / bpm - 1.0).abs() < 0.01;
    }
    let text = report.join("\n");
    println!("{text}");
    assert!(ok, "{text}");
}

/// An onset envelope (30 fps) with a peak at every beat of `beats_s`: `strong` at the
/// beats where `is_strong(i)`, `weak` elsewhere, three frames wide.
fn envelope(beats_s: &[f64], frames: usize, is_strong: impl Fn(usize) -> bool) -> Vec<f32> {
    let mut env = vec![0.05f32; frames];
    for (i, &b) in beats_s.iter().enumerate() {
        let f = (b * f64::from(FEATURE_FPS) - 1.0 + music::beats::ONSET_LAG_FRAMES).round();
        let v = if is_strong(i) { 1.0 } else { 0.4 };
        for d in -1i64..=1 {
            if let Some(x) = env.get_mut((f as i64 + d).max(0) as usize) {
                *x = x.max(v);
            }
        }
    }
    env
}

#[test]
fn half_time_steps_on_the_stronger_half_of_the_beats_whichever_comes_first() {
    use music::beats::stronger_half;
    let period = 60.0 / 180.0;
    let beats: Vec<f64> = (0..40).map(|k| 0.5 + k as f64 * period).collect();
    let frames = (16.0 * f64::from(FEATURE_FPS)) as usize;
    // The accented beats are the odd ones: the half starting at the second beat.
    let onset = envelope(&beats, frames, |i| i % 2 == 1);
    let half = stronger_half(&onset, None, &beats, FEATURE_FPS);
    assert_eq!(half.len(), 20);
    assert_eq!(half[0], beats[1]);
    // The full band even, the bass band decides (the kick on the odd beats).
    let flat = envelope(&beats, frames, |_| true);
    let bass = envelope(&beats, frames, |i| i % 2 == 1);
    assert_eq!(
        stronger_half(&flat, Some(&bass), &beats, FEATURE_FPS)[0],
        beats[1]
    );
    // The even ones accented: the half starting at the first beat.
    let onset = envelope(&beats, frames, |i| i % 2 == 0);
    assert_eq!(
        stronger_half(&onset, None, &beats, FEATURE_FPS)[0],
        beats[0]
    );
}

/// The online tracker over `audio`, scored from `from_s` on: the tempo it ends on and the
/// F-measure (±70 ms) of the beats it flags from then against the `truth` from then.
fn online_from(audio: &Audio, truth: &[f64], from_s: f64) -> (f32, f64) {
    let frames = extract_frames(audio).unwrap();
    let beats: Vec<f64> = frames
        .iter()
        .filter(|f| f.beat.is_beat && f.beat.last_beat_s >= from_s)
        .map(|f| f.beat.last_beat_s)
        .collect();
    let truth: Vec<f64> = truth
        .iter()
        .copied()
        .filter(|&t| t >= from_s - 0.035)
        .collect();
    let tempo = frames.last().map_or(0.0, |f| f.beat.tempo_bpm);
    (tempo, f_measure(&truth, &beats, 0.07))
}

#[test]
fn the_online_tracker_takes_a_subdivision_at_its_beat_and_keeps_a_backbeat() {
    // The same accent check as offline, on the beats heard so far: eighth-note hats are
    // halved to the kick-and-snare beat; a backbeat over a kick on every beat is not.
    let mut report = Vec::new();
    let mut ok = true;
    let cases = [70.0, 80.0, 90.0, 100.0]
        .map(|bpm| ("eighths", bpm, rock_beat(bpm, 30.0, 0.3)))
        .into_iter()
        .chain([90.0, 120.0, 140.0].map(|bpm| ("backbeat", bpm, drum_track(bpm, 20.0, SR, 0.25))));
    for (kind, bpm, (audio, truth)) in cases {
        let (tempo, f) = online_from(&audio, &truth, 10.0);
        let err = (f64::from(tempo) / bpm - 1.0).abs();
        report.push(format!("{kind} {bpm} BPM: {tempo:.1} BPM, F {f:.3}"));
        ok &= err < 0.02 && f >= 0.9;
    }
    let text = report.join("\n");
    println!("{text}");
    assert!(ok, "{text}");
}

/// Loudness of the hats on the "and" in the second half of the weakening-accent case.
const GAIN: f32 = 2.0;

#[test]
fn the_online_tracker_keeps_the_beat_when_the_accents_weaken() {
    // Kick and snare on the beats, hats on the eighths; halfway through, the hats on the
    // "and" grow louder, so the beats stand out less than the accent check asks of a
    // new level. The tracker, already at the beat, stays there (its hysteresis).
    let mut report = Vec::new();
    let mut ok = true;
    for bpm in [80.0, 90.0, 100.0] {
        let (audio, truth) = rock_beat_with(bpm, 40.0, 0.3, (15.0, GAIN));
        let (tempo, f) = online_from(&audio, &truth, 20.0);
        let err = (f64::from(tempo) / bpm - 1.0).abs();
        report.push(format!("{bpm} BPM: {tempo:.1} BPM, F {f:.3}"));
        ok &= err < 0.02 && f >= 0.9;
    }
    let text = report.join("\n");
    println!("{text}");
    assert!(ok, "{text}");
}
