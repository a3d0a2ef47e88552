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

/// Where the beats of a song fall: a steady tempo (the procedural corpus), or given beat
/// times that may drift (accompaniment for a dancer, [`synthesize_music_on_grid`]).
#[derive(Clone, Copy, Debug)]
enum BeatClock<'a> {
    /// Beat `k` at `first_beat_s + k · beat_s`.
    Steady { first_beat_s: f32, beat_s: f32 },
    /// Beat `k` at `grid[k]`; 4 beats a bar; times between beats interpolated linearly.
    Grid(&'a [f32]),
}

impl BeatClock<'_> {
    /// Start of bar `bar`, s.
    fn bar_start(&self, bar: usize) -> f32 {
        match *self {
            BeatClock::Steady {
                first_beat_s,
                beat_s,
            } => first_beat_s + bar as f32 * (4.0 * beat_s),
            BeatClock::Grid(g) => grid_at(g, 4.0 * bar as f32),
        }
    }

    /// Mean beat length within bar `bar`, s.
    fn beat_s(&self, bar: usize) -> f32 {
        match *self {
            BeatClock::Steady { beat_s, .. } => beat_s,
            BeatClock::Grid(g) => {
                (grid_at(g, 4.0 * (bar + 1) as f32) - grid_at(g, 4.0 * bar as f32)) / 4.0
            }
        }
    }

    /// Time of 16th step `step` of bar `bar`, with the style's swing. On a grid the step's
    /// position in beats is mapped through the beat times, so every note follows the
    /// beat it belongs to (the grid's tempo changes never shift a note off its beat).
    fn step(&self, style: &StylePreset, bar: usize, step: usize) -> f32 {
        match *self {
            BeatClock::Steady {
                first_beat_s,
                beat_s,
            } => step_time(
                style,
                first_beat_s + bar as f32 * (4.0 * beat_s),
                beat_s,
                step,
            ),
            BeatClock::Grid(g) => {
                let beats = step_time(style, 0.0, 1.0, step);
                grid_at(g, 4.0 * bar as f32 + beats)
            }
        }
    }
}

/// Time at (fractional) beat position `b` of a beat grid: linear between beats,
/// extrapolated with the first or last interval outside it.
fn grid_at(grid: &[f32], b: f32) -> f32 {
    match grid.len() {
        0 => 0.0,
        1 => grid[0],
        n => {
            let k = (b.floor().max(0.0) as usize).min(n - 2);
            grid[k] + (b - k as f32) * (grid[k + 1] - grid[k])
        }
    }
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
    let clock = BeatClock::Steady {
        first_beat_s,
        beat_s,
    };
    render(
        clip,
        style,
        bpm,
        clock,
        n_bars,
        duration_s,
        None,
        sample_rate,
        rng,
    )
}

/// Shortest accompaniment [`synthesize_music_on_grid`] renders, in bars.
pub const MIN_GRID_BARS: usize = 1;

/// Render music in `style` whose beats fall exactly on `grid` (beat times in seconds,
/// increasing; beat 0 is a downbeat, four beats a bar): the accompaniment of a dance whose
/// own beats were found ([`crate::accompany`]). Every note is placed by its position in
/// beats mapped through the grid, so a drifting tempo carries the whole arrangement with
/// it, with pitch unchanged. The song form (sections of 4 or 8 bars) is drawn as in
/// [`synthesize_music`]; with `bar_levels` (one value in 0..1 per bar, e.g. how much the
/// dancer moves in it) each section's energy and kind follow the mean level of its bars
/// (quiet stretches become breaks, the liveliest choruses) instead of the song form's.
/// The clip is as many whole bars as the grid holds plus a 1.5 s ring-out; `bpm` is what
/// the ground truth states as the tempo (the tracked beats' mean rate). `None` when the grid holds
/// less than [`MIN_GRID_BARS`] bar or is not increasing and finite.
pub fn synthesize_music_on_grid(
    clip: &str,
    style: &StylePreset,
    bpm: f32,
    grid: &[f32],
    bar_levels: Option<&[f32]>,
    sample_rate: u32,
    rng: &mut impl Rng,
) -> Option<MusicClip> {
    let n_bars = grid.len().saturating_sub(1) / 4;
    let ok = n_bars >= MIN_GRID_BARS
        && grid[0].is_finite()
        && grid[0] >= 0.0
        && grid.windows(2).all(|w| w[1].is_finite() && w[1] > w[0]);
    if !(ok && bpm.is_finite() && bpm > 0.0) {
        return None;
    }
    let grid = &grid[..=4 * n_bars];
    let duration_s = grid[4 * n_bars] + 1.5;
    let levels = bar_levels.filter(|l| l.len() >= n_bars);
    Some(render(
        clip,
        style,
        bpm,
        BeatClock::Grid(grid),
        n_bars,
        duration_s,
        levels,
        sample_rate,
        rng,
    ))
}

/// The section kind that fits a section at motion level `level` (0..1), `first` or
/// `last` in the song.
fn kind_for_level(level: f32, first: bool, last: bool) -> SectionKind {
    if level < 0.3 {
        if first {
            SectionKind::Intro
        } else if last {
            SectionKind::Outro
        } else {
            SectionKind::Break
        }
    } else if level < 0.7 {
        SectionKind::Verse
    } else {
        SectionKind::Chorus
    }
}

/// Everything after the timing is fixed: song form, harmony, drums, bass, chords, lead.
#[allow(clippy::too_many_arguments)]
fn render(
    clip: &str,
    style: &StylePreset,
    bpm: f32,
    clock: BeatClock<'_>,
    n_bars: usize,
    duration_s: f32,
    bar_levels: Option<&[f32]>,
    sample_rate: u32,
    rng: &mut impl Rng,
) -> MusicClip {
    let len = (duration_s * sample_rate as f32).ceil() as usize;

    // Song form and energies.
    let plan = plan_sections(n_bars, rng);
    let n_sections = plan.len();
    let mut sections = Vec::with_capacity(plan.len());
    let mut bar = 0usize;
    let mut choruses = 0;
    for (i, (kind, bars)) in plan.into_iter().enumerate() {
        let jitter = rng.random_range(-0.08..0.08f32);
        let (kind, mut level) = match bar_levels {
            Some(levels) => {
                let l = levels[bar..bar + bars].iter().sum::<f32>() / bars as f32;
                (kind_for_level(l, i == 0, i + 1 == n_sections), l)
            }
            None => (kind, kind.level() + jitter),
        };
        if kind == SectionKind::Chorus && bar_levels.is_none() {
            level += 0.04 * choruses as f32;
            choruses += 1;
        }
        let energy = (style.energy.base + style.energy.range * level).clamp(0.05, 1.0);
        sections.push(SectionTruth {
            kind,
            first_bar: bar,
            bars,
            start_s: clock.bar_start(bar),
            end_s: clock.bar_start(bar + bars),
            energy,
        });
        bar += bars;
    }

    let beat_times_s: Vec<f32> = match clock {
        BeatClock::Steady {
            first_beat_s,
            beat_s,
        } => (0..=n_bars * 4)
            .map(|k| first_beat_s + k as f32 * beat_s)
            .collect(),
        BeatClock::Grid(g) => g[..=n_bars * 4].to_vec(),
    };
    let bar_starts_s: Vec<f32> = (0..=n_bars).map(|b| clock.bar_start(b)).collect();
    let first_beat_s = beat_times_s[0];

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
            let beat_s = clock.beat_s(bar_index);
            let bar_s = 4.0 * beat_s;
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
                let t = clock.step(style, bar_index, s);
                let accent = if s % 4 == 0 { 1.0 } else { 0.8 };
                if folk {
                    canvas.tom(t, 0.9 * drum_gain * accent, 70.0);
                } else {
                    canvas.kick(t, drum_gain * accent * velocity(rng), 0.5);
                }
            }
            for s in bits(pat.snare) {
                let t = clock.step(style, bar_index, s);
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
                let t = clock.step(style, bar_index, s) + jitter;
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
                let t = clock.step(style, bar_index, s);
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
                    let t = clock.step(style, bar_index, s);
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
                let t = clock.step(style, bar_index, s);
                for &n in &chord {
                    canvas.chord_tone(t, hold, n, chord_gain, style.chords, &mut noise);
                }
            }
            if style.chords == ChordTimbre::Zither {
                // Arpeggiated 8ths over the chord.
                for k in 0..8usize {
                    let n = chord[k % 3] + if k >= 3 && k % 3 == 0 { 12 } else { 0 };
                    let t = clock.step(style, bar_index, 2 * k);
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
                        let t = clock.step(style, bar_index, 2 * slot);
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
    let t_end = clock.bar_start(n_bars);
    let beat_s = clock.beat_s(n_bars.saturating_sub(1));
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
