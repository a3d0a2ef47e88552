//! Procedural music: a clip is drums, bass, chords and a lead laid over a song form of
//! sections whose energy rises and falls, rendered to mono PCM with its ground truth.
//!
//! [`synthesize_music`] draws everything (tempo, key, progression, patterns, section
//! plan, melodies) from the caller's seeded generator, so the same seed gives the same
//! samples bit for bit. The sound is deliberately simple — additive, FM and plucked-string
//! voices with ADSR envelopes — what matters for the dance model is that beats, bars and
//! energy are audible and exactly known.

pub mod drums;
pub mod style;
pub mod truth;
pub mod voice;
pub mod wav;

use drums::DrumPattern;
use music::genres::genre_name;
use rand::Rng;
use style::{ChordTimbre, DrumFamily, Scale, StylePreset};
use truth::{BeatTruth, SectionKind, SectionTruth};
use voice::{Canvas, Noise};

/// Peak level the mix is normalised to (≈ −1 dBFS), so nothing clips.
pub const PEAK: f32 = 0.89;

/// A rendered clip: mono samples in -1..1 and what is in them.
#[derive(Clone, Debug)]
pub struct MusicClip {
    /// Mono samples, peak-normalised to [`PEAK`].
    pub samples: Vec<f32>,
    /// Samples per second.
    pub sample_rate: u32,
    /// Tempo, beats, bars and sections.
    pub truth: BeatTruth,
}

/// Plan the sections of a song of `n_bars` bars: intro, then verse / chorus (/ break)
/// cycles, then an outro; section lengths are 4 or 8 bars, the last ones trimmed to fit.
fn plan_sections(n_bars: usize, rng: &mut impl Rng) -> Vec<(SectionKind, usize)> {
    let mut plan = Vec::new();
    let intro = if n_bars >= 16 { 4 } else { 2.min(n_bars) };
    plan.push((SectionKind::Intro, intro));
    let outro = if n_bars >= 20 {
        4
    } else if n_bars >= 8 {
        2
    } else {
        0
    };
    let mut left = n_bars - intro - outro.min(n_bars - intro);
    let mut next = SectionKind::Verse;
    while left > 0 {
        let want = match next {
            SectionKind::Break => 4,
            _ => {
                if rng.random_bool(0.5) {
                    8
                } else {
                    4
                }
            }
        };
        let bars = want.min(left);
        plan.push((next, bars));
        left -= bars;
        next = match next {
            SectionKind::Verse => SectionKind::Chorus,
            SectionKind::Chorus => {
                if rng.random_bool(0.4) {
                    SectionKind::Break
                } else {
                    SectionKind::Verse
                }
            }
            _ => {
                if rng.random_bool(0.5) {
                    SectionKind::Chorus
                } else {
                    SectionKind::Verse
                }
            }
        };
    }
    if outro > 0 && n_bars > intro {
        plan.push((SectionKind::Outro, outro.min(n_bars - intro)));
    }
    plan
}

/// Chord progressions as scale-degree indices, one chord per bar.
fn progressions(scale: Scale) -> &'static [[usize; 4]] {
    match scale {
        Scale::Major => &[[0, 4, 5, 3], [0, 5, 3, 4], [1, 4, 0, 0], [0, 3, 4, 3]],
        Scale::Pentatonic => &[[0, 3, 4, 0], [0, 2, 3, 1], [4, 3, 0, 0], [0, 1, 3, 4]],
        _ => &[[0, 5, 2, 6], [0, 3, 6, 2], [0, 3, 4, 0], [0, 6, 5, 6]],
    }
}

/// MIDI note of scale degree `d` (may exceed the scale length: wraps into octaves) above `tonic`.
fn degree_note(scale: Scale, tonic: i32, d: i32) -> i32 {
    let deg = scale.degrees();
    let n = deg.len() as i32;
    let oct = d.div_euclid(n);
    tonic + 12 * oct + deg[d.rem_euclid(n) as usize]
}

/// Time of 16th step `step` of the bar starting at `bar_s`, with the style's swing.
fn step_time(style: &StylePreset, bar_s: f32, beat_s: f32, step: usize) -> f32 {
    let sixteenth = beat_s / 4.0;
    let mut t = bar_s + step as f32 * sixteenth;
    if style.swing_eighths {
        if step % 4 == 2 {
            t += style.swing * 2.0 * sixteenth;
        }
    } else if step % 2 == 1 {
        t += style.swing * sixteenth;
    }
    t
}

fn bits(mask: u16) -> impl Iterator<Item = usize> {
    (0..16).filter(move |i| mask & (1 << i) != 0)
}

/// Render one clip named `clip` in `style`, about `target_s` seconds long (the exact
/// length follows from whole bars plus a ring-out), at `sample_rate` Hz.
pub fn synthesize_music(
    clip: &str,
    style: &StylePreset,
    target_s: f32,
    sample_rate: u32,
    rng: &mut impl Rng,
) -> MusicClip {
    let bpm = rng.random_range(style.bpm.0..=style.bpm.1);
    // Round to 0.1 BPM so the JSON states it exactly.
    let bpm = (bpm * 10.0).round() / 10.0;
    let beat_s = 60.0 / bpm;
    let bar_s = 4.0 * beat_s;
    let first_beat_s = rng.random_range(0.0..0.6f32);
    let tail_s = 1.5;
    let n_bars = (((target_s - first_beat_s - tail_s) / bar_s).floor() as usize).max(4);
    let duration_s = first_beat_s + n_bars as f32 * bar_s + tail_s;
    let len = (duration_s * sample_rate as f32).ceil() as usize;

    // Song form and energies.
    let plan = plan_sections(n_bars, rng);
    let mut sections = Vec::with_capacity(plan.len());
    let mut bar = 0usize;
    let mut choruses = 0;
    for (kind, bars) in plan {
        let mut level = kind.level() + rng.random_range(-0.08..0.08f32);
        if kind == SectionKind::Chorus {
            level += 0.04 * choruses as f32;
            choruses += 1;
        }
        let energy = (style.energy.base + style.energy.range * level).clamp(0.05, 1.0);
        sections.push(SectionTruth {
            kind,
            first_bar: bar,
            bars,
            start_s: first_beat_s + bar as f32 * bar_s,
            end_s: first_beat_s + (bar + bars) as f32 * bar_s,
            energy,
        });
        bar += bars;
    }

    let beat_times_s: Vec<f32> = (0..=n_bars * 4)
        .map(|k| first_beat_s + k as f32 * beat_s)
        .collect();
    let bar_starts_s: Vec<f32> = (0..=n_bars)
        .map(|b| first_beat_s + b as f32 * bar_s)
        .collect();

    // Harmony.
    let tonic = rng.random_range(38..=45); // D2..A2 for the bass
    let progs = progressions(style.scale);
    let verse_prog = progs[rng.random_range(0..progs.len())];
    let chorus_prog = progs[rng.random_range(0..progs.len())];
    let pats = drums::patterns(style.drums);

    let mut canvas = Canvas::new(len, sample_rate);
    let mut noise = Noise::new(rng.random());
    let mut lead_noise = Noise::new(rng.random());
    let folk = style.drums == DrumFamily::Folk;
    let swing_ride = style.drums == DrumFamily::Swing;

    for sec in &sections {
        let e = sec.energy;
        let pattern: DrumPattern = pats[rng.random_range(0..pats.len())];
        let prog = if sec.kind == SectionKind::Chorus {
            chorus_prog
        } else {
            verse_prog
        };
        let drum_gain = 0.55 + 0.45 * e;
        let tone_gain = 0.5 + 0.5 * e;
        let lead_on = matches!(sec.kind, SectionKind::Verse | SectionKind::Chorus) && e > 0.4;
        // A two-bar motif per section, repeated: 16 8th-note slots of scale degrees.
        let motif: Vec<Option<i32>> = {
            let mut d = rng.random_range(7..12i32);
            (0..16)
                .map(|_| {
                    d = (d + rng.random_range(-2..=2i32)).clamp(5, 16);
                    (rng.random_range(0.0..1.0f32) > 0.3).then_some(d)
                })
                .collect()
        };
        if folk && matches!(sec.kind, SectionKind::Chorus | SectionKind::Intro) {
            canvas.gong(sec.start_s, 0.5 * drum_gain);
        }
        for b in 0..sec.bars {
            let bar_index = sec.first_bar + b;
            let t_bar = first_beat_s + bar_index as f32 * bar_s;
            let last_bar = b + 1 == sec.bars;
            let mut pat = drums::thin(pattern, e);
            if sec.kind == SectionKind::Break {
                pat.kick &= 1;
                pat.snare = 0;
            }
            if last_bar && e > 0.45 && sec.kind != SectionKind::Outro {
                pat = drums::with_fill(pat);
            }
            for s in bits(pat.kick) {
                let t = step_time(style, t_bar, beat_s, s);
                let accent = if s % 4 == 0 { 1.0 } else { 0.8 };
                if folk {
                    canvas.tom(t, 0.9 * drum_gain * accent, 70.0);
                } else {
                    canvas.kick(t, drum_gain * accent * velocity(rng), 0.5);
                }
            }
            for s in bits(pat.snare) {
                let t = step_time(style, t_bar, beat_s, s);
                let ghost = if s % 4 == 0 { 1.0 } else { 0.45 };
                if folk {
                    canvas.tom(t, 0.5 * drum_gain * ghost, 180.0);
                } else if style.drums == DrumFamily::Pop || style.drums == DrumFamily::FourOnFloor {
                    canvas.clap(t, 0.6 * drum_gain * ghost * velocity(rng), &mut noise);
                } else {
                    canvas.snare(t, 0.6 * drum_gain * ghost * velocity(rng), &mut noise);
                }
            }
            for s in bits(pat.hat) {
                let jitter = rng.random_range(-0.003..0.003f32);
                let t = step_time(style, t_bar, beat_s, s) + jitter;
                let accent = if s % 4 == 0 { 1.0 } else { 0.7 };
                if folk {
                    canvas.woodblock(t, 0.35 * drum_gain * accent, 900.0);
                } else if swing_ride {
                    canvas.ride(t, 0.35 * drum_gain * accent, &mut noise);
                } else {
                    canvas.hat(
                        t,
                        0.3 * drum_gain * accent * velocity(rng),
                        false,
                        &mut noise,
                    );
                }
            }
            for s in bits(pat.open_hat) {
                let t = step_time(style, t_bar, beat_s, s);
                canvas.hat(t, 0.25 * drum_gain, true, &mut noise);
            }

            // Bass: the chord root on the kick steps (always on the downbeat), an
            // octave or fifth now and then.
            let chord_deg = prog[bar_index % 4] as i32;
            let root = degree_note(style.scale, tonic, chord_deg);
            if sec.kind != SectionKind::Break {
                let mut bass_steps: Vec<usize> = bits(pattern.kick | 1).collect();
                if e < 0.35 {
                    bass_steps.retain(|s| s % 8 == 0);
                }
                for (k, &s) in bass_steps.iter().enumerate() {
                    let next = bass_steps.get(k + 1).copied().unwrap_or(16);
                    let hold = (next - s) as f32 * beat_s / 4.0 * 0.9;
                    let note = match rng.random_range(0..6) {
                        0 => root + 12,
                        1 => root + 7,
                        _ => root,
                    };
                    let t = step_time(style, t_bar, beat_s, s);
                    canvas.bass(
                        t,
                        hold.min(beat_s),
                        note,
                        0.55 * tone_gain,
                        style.bass,
                        &mut noise,
                    );
                }
            }

            // Chords: a triad (scale degrees d, d+2, d+4) an octave and a half up.
            let chord: Vec<i32> = (0..3)
                .map(|k| degree_note(style.scale, tonic + 12, chord_deg + 2 * k) + 12)
                .collect();
            let chord_gain = 0.22 * tone_gain;
            let hits: Vec<(usize, f32)> = match style.chords {
                ChordTimbre::Pad | ChordTimbre::Organ => vec![(0, bar_s * 0.95)],
                ChordTimbre::EPiano => vec![
                    (0, bar_s * 0.45),
                    (if e > 0.6 { 6 } else { 8 }, bar_s * 0.45),
                ],
                ChordTimbre::Stab => bits(OFFBEAT_STABS).map(|s| (s, beat_s * 0.25)).collect(),
                ChordTimbre::Zither => Vec::new(),
            };
            for (s, hold) in hits {
                let t = step_time(style, t_bar, beat_s, s);
                for &n in &chord {
                    canvas.chord_tone(t, hold, n, chord_gain, style.chords, &mut noise);
                }
            }
            if style.chords == ChordTimbre::Zither {
                // Arpeggiated 8ths over the chord.
                for k in 0..8usize {
                    let n = chord[k % 3] + if k >= 3 && k % 3 == 0 { 12 } else { 0 };
                    let t = step_time(style, t_bar, beat_s, 2 * k);
                    canvas.chord_tone(
                        t,
                        beat_s * 0.5,
                        n,
                        chord_gain * 0.8,
                        ChordTimbre::Zither,
                        &mut noise,
                    );
                }
            }

            if lead_on {
                let lead_tonic = tonic + 24;
                for slot in 0..8usize {
                    if let Some(d) = motif[(b % 2) * 8 + slot] {
                        let t = step_time(style, t_bar, beat_s, 2 * slot);
                        let note = degree_note(style.scale, lead_tonic, d - 7);
                        canvas.lead(
                            t,
                            beat_s * 0.45,
                            note,
                            0.2 * tone_gain,
                            style.lead,
                            &mut lead_noise,
                        );
                    }
                }
            }
        }
    }
    // Final downbeat: kick and chord ring out in the tail.
    let t_end = first_beat_s + n_bars as f32 * bar_s;
    if folk {
        canvas.gong(t_end, 0.4);
        canvas.tom(t_end, 0.6, 70.0);
    } else {
        canvas.kick(t_end, 0.7, 0.5);
    }
    canvas.bass(t_end, beat_s, tonic, 0.4, style.bass, &mut noise);

    let mut samples = canvas.samples;
    let peak = samples.iter().fold(0.0f32, |m, s| m.max(s.abs()));
    if peak > 0.0 {
        let g = PEAK / peak;
        for s in &mut samples {
            *s *= g;
        }
    }

    MusicClip {
        samples,
        sample_rate,
        truth: BeatTruth {
            clip: clip.to_string(),
            genre: style.genre,
            genre_name: genre_name(style.genre).unwrap_or("unknown").to_string(),
            bpm,
            beats_per_bar: 4,
            sample_rate,
            duration_s,
            swing: style.swing,
            first_beat_s,
            beat_times_s,
            bar_starts_s,
            sections,
        },
    }
}

/// A random hit velocity in 0.9..1.1 (humanised dynamics).
fn velocity(rng: &mut impl Rng) -> f32 {
    rng.random_range(0.9..1.1f32)
}

/// Stab chords on the off-beat 8ths.
const OFFBEAT_STABS: u16 = (1 << 2) | (1 << 6) | (1 << 10) | (1 << 14);

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn section_plan_covers_every_bar() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for n in [4usize, 7, 8, 12, 19, 20, 33, 67] {
            let plan = plan_sections(n, &mut rng);
            assert_eq!(plan.iter().map(|p| p.1).sum::<usize>(), n, "n={n}");
            assert!(plan.iter().all(|p| p.1 > 0));
        }
    }

    #[test]
    fn clip_is_normalised_and_truth_consistent() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let clip = synthesize_music("x", &style::STYLES[5], 20.0, 22050, &mut rng);
        let peak = clip.samples.iter().fold(0.0f32, |m, s| m.max(s.abs()));
        assert!((peak - PEAK).abs() < 1e-4);
        let t = &clip.truth;
        assert!((t.duration_s - 20.0).abs() < 60.0 / t.bpm * 4.0 + 1.6);
        assert_eq!(t.beat_times_s.len(), (t.bar_starts_s.len() - 1) * 4 + 1);
        let last = t.sections.last().map(|s| s.end_s).unwrap_or(0.0);
        assert!((last - t.bar_starts_s[t.bar_starts_s.len() - 1]).abs() < 1e-3);
        assert!(t.bpm >= 118.0 && t.bpm <= 128.0);
    }
}
