//! Deterministic synthetic test signals with known beats: click tracks and a simple
//! drum pattern. Used by the tests and benchmarks (no data files needed), and handy for
//! checking a live setup.

use super::Audio;

/// A small deterministic noise source (xorshift), so signals are reproducible.
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }
}

/// Beat times `offset_s + k · 60 / bpm` that fall before `duration_s`.
pub fn beat_times(bpm: f64, duration_s: f64, offset_s: f64) -> Vec<f64> {
    let period = 60.0 / bpm;
    (0..)
        .map(|k| offset_s + k as f64 * period)
        .take_while(|&t| t < duration_s)
        .collect()
}

fn add_at(buf: &mut [f32], sr: u32, t_s: f64, sound: &[f32]) {
    let start = (t_s * f64::from(sr)).round() as usize;
    for (dst, s) in buf.iter_mut().skip(start).zip(sound) {
        *dst += s;
    }
}

/// A 20 ms click: a 2 kHz tone with a 4 ms exponential decay plus a little noise.
fn click(sr: u32, noise: &mut Noise) -> Vec<f32> {
    let n = (0.02 * f64::from(sr)) as usize;
    (0..n)
        .map(|i| {
            let t = i as f32 / sr as f32;
            let env = (-t / 0.004).exp();
            0.6 * env * ((2.0 * std::f32::consts::PI * 2000.0 * t).sin() + 0.3 * noise.next())
        })
        .collect()
}

/// A click on every beat at `bpm` for `duration_s` seconds, starting at `offset_s`;
/// returns the audio and the beat times.
pub fn click_track(bpm: f64, duration_s: f64, sr: u32, offset_s: f64) -> (Audio, Vec<f64>) {
    let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
    let mut samples = vec![0.0f32; (duration_s * f64::from(sr)) as usize];
    let beats = beat_times(bpm, duration_s, offset_s);
    for &b in &beats {
        let c = click(sr, &mut noise);
        add_at(&mut samples, sr, b, &c);
    }
    (
        Audio {
            sample_rate: sr,
            samples,
        },
        beats,
    )
}

fn kick(sr: u32) -> Vec<f32> {
    let n = (0.25 * f64::from(sr)) as usize;
    let mut phase = 0.0f32;
    (0..n)
        .map(|i| {
            let t = i as f32 / sr as f32;
            let f = 50.0 + 100.0 * (-t / 0.03).exp();
            phase += 2.0 * std::f32::consts::PI * f / sr as f32;
            0.8 * (-t / 0.12).exp() * phase.sin()
        })
        .collect()
}

fn snare(sr: u32, noise: &mut Noise) -> Vec<f32> {
    let n = (0.2 * f64::from(sr)) as usize;
    (0..n)
        .map(|i| {
            let t = i as f32 / sr as f32;
            let tone = (2.0 * std::f32::consts::PI * 190.0 * t).sin();
            0.3 * (-t / 0.06).exp() * (0.6 * noise.next() + 0.4 * tone)
        })
        .collect()
}

fn hat(sr: u32, noise: &mut Noise) -> Vec<f32> {
    let n = (0.04 * f64::from(sr)) as usize;
    let mut prev = 0.0f32;
    (0..n)
        .map(|i| {
            let t = i as f32 / sr as f32;
            let w = noise.next();
            let hp = w - prev; // crude high-pass
            prev = w;
            0.35 * (-t / 0.01).exp() * hp
        })
        .collect()
}

/// A four-on-the-floor drum pattern at `bpm`: kick and closed hi-hat on every beat,
/// snare on 2 and 4 (no subdivisions, so the tempo is unambiguous), over a quiet sustained
/// A-minor chord. Returns the audio and the beat times (first beat at `offset_s`).
pub fn drum_track(bpm: f64, duration_s: f64, sr: u32, offset_s: f64) -> (Audio, Vec<f64>) {
    let mut noise = Noise(0x2545_f491_4f6c_dd1d);
    let n = (duration_s * f64::from(sr)) as usize;
    let mut samples: Vec<f32> = (0..n)
        .map(|i| {
            let t = i as f32 / sr as f32;
            [220.0f32, 261.63, 329.63]
                .iter()
                .map(|f| 0.03 * (2.0 * std::f32::consts::PI * f * t).sin())
                .sum()
        })
        .collect();
    let beats = beat_times(bpm, duration_s, offset_s);
    let k = kick(sr);
    for (i, &b) in beats.iter().enumerate() {
        add_at(&mut samples, sr, b, &k);
        if i % 2 == 1 {
            let s = snare(sr, &mut noise);
            add_at(&mut samples, sr, b, &s);
        }
        let h = hat(sr, &mut noise);
        add_at(&mut samples, sr, b, &h);
    }
    (
        Audio {
            sample_rate: sr,
            samples,
        },
        beats,
    )
}
