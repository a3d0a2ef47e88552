//! Tempo and beats on synthesized click and drum tracks with known beats.

use music::audio::synth::{click_track, drum_track};
use music::beats::{beat_track, beat_track_bands, f_measure};
use music::features::{extract, extract_frames, COL_ONSET, FEATURE_FPS};

const TEMPI: [f64; 9] = [60.0, 75.0, 90.0, 100.0, 120.0, 140.0, 160.0, 180.0, 200.0];

fn onset(audio: &music::audio::Audio) -> Vec<f32> {
    extract(audio)
        .unwrap()
        .iter()
        .map(|f| f[COL_ONSET])
        .collect()
}

#[test]
fn click_and_drum_tempo_within_two_percent_and_beats_f_measure() {
    let mut report = Vec::new();
    let mut ok = true;
    for &bpm in &TEMPI {
        for (kind, (audio, truth)) in [
            ("click", click_track(bpm, 20.0, 44_100, 0.25)),
            ("drum", drum_track(bpm, 20.0, 44_100, 0.25)),
        ] {
            let track = beat_track(&onset(&audio), FEATURE_FPS);
            let err = (f64::from(track.tempo_bpm) / bpm - 1.0).abs();
            let f = f_measure(&truth, &track.beats_s, 0.07);
            let mean_offset: f64 = track
                .beats_s
                .iter()
                .map(|b| {
                    let nearest = truth
                        .iter()
                        .min_by(|x, y| (*x - b).abs().total_cmp(&(*y - b).abs()))
                        .unwrap();
                    b - nearest
                })
                .sum::<f64>()
                / track.beats_s.len().max(1) as f64;
            report.push(format!(
                "{kind} {bpm}: tempo {:.2} (err {:.2}%), F {:.3}, offset {:+.1} ms",
                track.tempo_bpm,
                100.0 * err,
                f,
                1000.0 * mean_offset
            ));
            ok &= err < 0.02 && f >= 0.9;
        }
    }
    let text = report.join("\n");
    println!("{text}");
    assert!(ok, "{text}");
}

/// The tempo octave and the beat phase on the procedural corpus's songs (16 styles,
/// 70–180 BPM, syncopated kicks, eighth and sixteenth hats, swing).
///
/// Tempo: the share of songs whose tempo — offline, and the online tracker's at the end —
/// is within 4 % of the truth, not at its double or half. Here 80 songs of 24 s: 74 %
/// offline, 76 % online (69 % and 68 % when any half-beat pulse of 0.35 of the beat's
/// strength doubled the tempo); on the 184 clips of two corpus folders, 79 % and 75 % (71 %
/// and 61 %). The misses are mostly songs under 85 BPM, tracked at their double, where the
/// tempo prior (centred on 120 BPM) leans.
///
/// Phase: among the songs at the right tempo, the share whose offline beats have F ≥ 0.8
/// on the true beats, with the bass-band phase check ([`beat_track_bands`]) and without:
/// 55 of 59 (93 %) against 47 (80 %).
#[test]
fn procedural_songs_are_tracked_at_their_own_tempo_and_phase() {
    use corpus::synth::music::{style, synthesize_music};
    use rand::SeedableRng;
    let (mut offline_ok, mut online_ok, mut n) = (0, 0, 0);
    let (mut at_tempo, mut phase_full, mut phase_banded) = (0, 0, 0);
    let mut report = Vec::new();
    for genre in 0..16u8 {
        for seed in 0..5u64 {
            let mut rng =
                rand_chacha::ChaCha8Rng::seed_from_u64(1000 + 16 * seed + u64::from(genre));
            let preset = style::style(genre).unwrap();
            let clip = synthesize_music("t", preset, 24.0, 22_050, &mut rng);
            let bpm = f64::from(clip.truth.bpm);
            let truth: Vec<f64> = clip
                .truth
                .beat_times_s
                .iter()
                .map(|&b| f64::from(b))
                .collect();
            let audio = music::audio::Audio {
                sample_rate: clip.sample_rate,
                samples: clip.samples,
            };
            let frames = extract_frames(&audio).unwrap();
            let onset: Vec<f32> = frames.iter().map(|f| f.values[COL_ONSET]).collect();
            let bass: Vec<f32> = frames.iter().map(|f| f.bass_onset).collect();
            let full = beat_track(&onset, FEATURE_FPS);
            let banded = beat_track_bands(&onset, &bass, FEATURE_FPS);
            let off = f64::from(banded.tempo_bpm);
            let on = f64::from(frames.last().unwrap().beat.tempo_bpm);
            let within = |t: f64| (t / bpm - 1.0).abs() < 0.04;
            offline_ok += usize::from(within(off));
            online_ok += usize::from(within(on));
            let f_full = f_measure(&truth, &full.beats_s, 0.07);
            let f_banded = f_measure(&truth, &banded.beats_s, 0.07);
            if within(off) {
                at_tempo += 1;
                phase_full += usize::from(f_full >= 0.8);
                phase_banded += usize::from(f_banded >= 0.8);
            }
            n += 1;
            report.push(format!(
                "genre {genre} {bpm:.1} BPM: offline {off:.1} (F {f_full:.2} full band, \
                 {f_banded:.2} with the bass), online {on:.1}"
            ));
        }
    }
    let text = report.join("\n");
    println!(
        "{text}\noffline {offline_ok}/{n}, online {online_ok}/{n}; on the beat at the right \
         tempo: {phase_banded}/{at_tempo} with the bass band, {phase_full} without"
    );
    assert!(
        offline_ok * 100 >= 72 * n,
        "offline {offline_ok}/{n}\n{text}"
    );
    assert!(online_ok * 100 >= 72 * n, "online {online_ok}/{n}\n{text}");
    assert!(
        phase_banded * 100 >= 88 * at_tempo && phase_banded > phase_full,
        "on the beat {phase_banded}/{at_tempo} ({phase_full} full band)\n{text}"
    );
}
