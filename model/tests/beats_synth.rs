//! Tempo and beats on synthesized click and drum tracks with known beats.

use model::audio::synth::{click_track, drum_track};
use model::beats::{beat_track, f_measure};
use model::features::{extract, COL_ONSET, FEATURE_FPS};

const TEMPI: [f64; 9] = [60.0, 75.0, 90.0, 100.0, 120.0, 140.0, 160.0, 180.0, 200.0];

fn onset(audio: &model::audio::Audio) -> Vec<f32> {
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

/// The tempo octave on the procedural corpus's songs (16 styles, 70–180 BPM, syncopated
/// kicks, eighth and sixteenth hats, swing): the share of songs whose tempo — offline,
/// and the online tracker's at the end — is within 4 % of the truth, not at its double
/// or half. Here 80 songs of 24 s: 74 % offline, 76 % online (69 % and 68 % when any
/// half-beat pulse of 0.35 of the beat's strength doubled the tempo); on the 184 clips of
/// two corpus folders, 79 % and 75 % (71 % and 61 %). The misses are mostly songs under
/// 85 BPM, tracked at their double, where the tempo prior (centred on 120 BPM) leans.
#[test]
fn procedural_songs_are_tracked_at_their_own_tempo_octave() {
    use model::features::extract_frames;
    use model::synth::music::{style, synthesize_music};
    use rand::SeedableRng;
    let (mut offline_ok, mut online_ok, mut n) = (0, 0, 0);
    let mut report = Vec::new();
    for genre in 0..16u8 {
        for seed in 0..5u64 {
            let mut rng =
                rand_chacha::ChaCha8Rng::seed_from_u64(1000 + 16 * seed + u64::from(genre));
            let preset = style::style(genre).unwrap();
            let clip = synthesize_music("t", preset, 24.0, 22_050, &mut rng);
            let bpm = f64::from(clip.truth.bpm);
            let audio = model::audio::Audio {
                sample_rate: clip.sample_rate,
                samples: clip.samples,
            };
            let off = f64::from(beat_track(&onset(&audio), FEATURE_FPS).tempo_bpm);
            let on = f64::from(
                extract_frames(&audio)
                    .unwrap()
                    .last()
                    .unwrap()
                    .beat
                    .tempo_bpm,
            );
            let within = |t: f64| (t / bpm - 1.0).abs() < 0.04;
            offline_ok += usize::from(within(off));
            online_ok += usize::from(within(on));
            n += 1;
            report.push(format!(
                "genre {genre} {bpm:.1} BPM: offline {off:.1}, online {on:.1}"
            ));
        }
    }
    let text = report.join("\n");
    println!("{text}\noffline {offline_ok}/{n}, online {online_ok}/{n}");
    assert!(
        offline_ok * 100 >= 72 * n,
        "offline {offline_ok}/{n}\n{text}"
    );
    assert!(online_ok * 100 >= 72 * n, "online {online_ok}/{n}\n{text}");
}
