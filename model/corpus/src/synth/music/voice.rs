//! Sound sources: ADSR envelopes, drum hits and pitched voices, each rendered additively
//! into a mono buffer at a sample offset.
//!
//! Everything here is deterministic: noise comes from a xorshift generator seeded by the
//! caller, never from a global source.

use super::style::{BassTimbre, ChordTimbre, LeadTimbre};
use std::f32::consts::TAU;

/// A linear attack / exponential-ish decay / sustain / linear release envelope (seconds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adsr {
    /// Attack time, s.
    pub attack_s: f32,
    /// Decay time to the sustain level, s.
    pub decay_s: f32,
    /// Sustain level, 0..1.
    pub sustain: f32,
    /// Release time after the note ends, s.
    pub release_s: f32,
}

impl Adsr {
    /// Envelope value `t_s` seconds after note-on for a note held `hold_s` seconds.
    pub fn value(&self, t_s: f32, hold_s: f32) -> f32 {
        let held = |t: f32| {
            if t < self.attack_s {
                t / self.attack_s.max(1e-5)
            } else if t < self.attack_s + self.decay_s {
                let k = (t - self.attack_s) / self.decay_s.max(1e-5);
                1.0 - (1.0 - self.sustain) * k
            } else {
                self.sustain
            }
        };
        if t_s < 0.0 {
            0.0
        } else if t_s < hold_s {
            held(t_s)
        } else {
            let r = (t_s - hold_s) / self.release_s.max(1e-5);
            if r >= 1.0 {
                0.0
            } else {
                held(hold_s) * (1.0 - r)
            }
        }
    }

    /// Total audible length of a note held `hold_s` seconds.
    pub fn length_s(&self, hold_s: f32) -> f32 {
        hold_s + self.release_s
    }
}

/// A small deterministic white-noise source (xorshift32), values in -1..1.
#[derive(Clone, Debug)]
pub struct Noise(u32);

impl Noise {
    /// A noise source from a seed (0 is mapped to a fixed non-zero state).
    pub fn new(seed: u32) -> Noise {
        Noise(if seed == 0 { 0x9E37_79B9 } else { seed })
    }

    /// The next sample in -1..1.
    pub fn sample(&mut self) -> f32 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        (x as f32 / u32::MAX as f32) * 2.0 - 1.0
    }
}

/// Frequency in Hz of a MIDI note number.
pub fn midi_hz(note: i32) -> f32 {
    440.0 * 2f32.powf((note as f32 - 69.0) / 12.0)
}

/// A buffer being rendered: samples plus the rate they are at.
pub struct Canvas {
    /// Mono samples.
    pub samples: Vec<f32>,
    /// Samples per second.
    pub sample_rate: u32,
}

impl Canvas {
    /// A silent canvas of `len` samples.
    pub fn new(len: usize, sample_rate: u32) -> Canvas {
        Canvas {
            samples: vec![0.0; len],
            sample_rate,
        }
    }

    /// Add `f(t_s_since_start)` for `len_s` seconds starting at `start_s`.
    fn add(&mut self, start_s: f32, len_s: f32, mut f: impl FnMut(f32) -> f32) {
        let sr = self.sample_rate as f32;
        let first = (start_s * sr).round().max(0.0) as usize;
        let count = (len_s * sr).ceil().max(0.0) as usize;
        let end = (first + count).min(self.samples.len());
        let dt = 1.0 / sr;
        for (k, s) in self.samples[first.min(end)..end].iter_mut().enumerate() {
            *s += f(k as f32 * dt);
        }
    }

    /// Kick drum: a sine whose pitch falls from ~150 Hz to ~50 Hz, with a click.
    pub fn kick(&mut self, t_s: f32, gain: f32, tone: f32) {
        let mut phase = 0.0f32;
        let dt = 1.0 / self.sample_rate as f32;
        let (hi, lo) = (120.0 + 60.0 * tone, 45.0 + 10.0 * tone);
        self.add(t_s, 0.45, |t| {
            let f = lo + (hi - lo) * (-t * 30.0).exp();
            phase += TAU * f * dt;
            let env = (-t * 9.0).exp() * (t * 2000.0).min(1.0);
            gain * env * phase.sin()
        });
    }

    /// Snare: a 180 Hz body plus a noise burst.
    pub fn snare(&mut self, t_s: f32, gain: f32, noise: &mut Noise) {
        let mut lp = 0.0f32;
        self.add(t_s, 0.25, |t| {
            let n = noise.sample();
            lp += 0.5 * (n - lp);
            let body = (TAU * 185.0 * t).sin() * (-t * 35.0).exp();
            let rattle = (n - 0.5 * lp) * (-t * 18.0).exp();
            gain * (0.5 * body + 0.7 * rattle)
        });
    }

    /// Clap: three quick noise bursts then a tail.
    pub fn clap(&mut self, t_s: f32, gain: f32, noise: &mut Noise) {
        self.add(t_s, 0.22, |t| {
            let burst = if t < 0.03 {
                (-((t % 0.01) * 300.0)).exp()
            } else {
                (-(t - 0.03) * 22.0).exp()
            };
            gain * 0.8 * noise.sample() * burst
        });
    }

    /// Hi-hat: high-passed noise; `open` lengthens the decay.
    pub fn hat(&mut self, t_s: f32, gain: f32, open: bool, noise: &mut Noise) {
        let mut prev = 0.0f32;
        let decay = if open { 9.0 } else { 55.0 };
        let len = if open { 0.35 } else { 0.08 };
        self.add(t_s, len, |t| {
            let n = noise.sample();
            let hp = n - prev;
            prev = n;
            gain * 0.5 * hp * (-t * decay).exp()
        });
    }

    /// Ride cymbal: inharmonic partials plus a little noise.
    pub fn ride(&mut self, t_s: f32, gain: f32, noise: &mut Noise) {
        self.add(t_s, 0.6, |t| {
            let partials = (TAU * 3120.0 * t).sin() + 0.7 * (TAU * 4410.0 * t).sin();
            gain * 0.25 * (partials + 0.6 * noise.sample()) * (-t * 6.0).exp()
        });
    }

    /// Tom or frame drum at `hz`, pitch falling slightly.
    pub fn tom(&mut self, t_s: f32, gain: f32, hz: f32) {
        let mut phase = 0.0f32;
        let dt = 1.0 / self.sample_rate as f32;
        self.add(t_s, 0.5, |t| {
            phase += TAU * hz * (1.0 + 0.5 * (-t * 25.0).exp()) * dt;
            gain * phase.sin() * (-t * 7.0).exp()
        });
    }

    /// Woodblock: a short resonant ping.
    pub fn woodblock(&mut self, t_s: f32, gain: f32, hz: f32) {
        self.add(t_s, 0.08, |t| {
            gain * 0.7 * (TAU * hz * t).sin() * (-t * 60.0).exp()
        });
    }

    /// Gong / cymbal swell for section starts in folk styles.
    pub fn gong(&mut self, t_s: f32, gain: f32) {
        self.add(t_s, 2.5, |t| {
            let p = (TAU * 110.0 * t).sin()
                + 0.6 * (TAU * 163.0 * t).sin()
                + 0.4 * (TAU * 231.0 * t).sin()
                + 0.3 * (TAU * 297.0 * t).sin();
            gain * 0.25 * p * (-t * 1.6).exp() * (t * 40.0).min(1.0)
        });
    }

    /// A bass note held `hold_s` seconds.
    pub fn bass(
        &mut self,
        t_s: f32,
        hold_s: f32,
        note: i32,
        gain: f32,
        timbre: BassTimbre,
        noise: &mut Noise,
    ) {
        let hz = midi_hz(note);
        match timbre {
            BassTimbre::Sub => {
                let env = Adsr {
                    attack_s: 0.005,
                    decay_s: 0.2,
                    sustain: 0.7,
                    release_s: 0.06,
                };
                self.add(t_s, env.length_s(hold_s), |t| {
                    let x = (TAU * hz * t).sin();
                    gain * env.value(t, hold_s) * (x + 0.15 * (2.0 * TAU * hz * t).sin())
                });
            }
            BassTimbre::Saw => {
                let env = Adsr {
                    attack_s: 0.004,
                    decay_s: 0.15,
                    sustain: 0.6,
                    release_s: 0.05,
                };
                let mut lp = 0.0f32;
                self.add(t_s, env.length_s(hold_s), |t| {
                    let saw = 2.0 * (hz * t).fract() - 1.0;
                    let cutoff = 0.03 + 0.25 * (-t * 12.0).exp();
                    lp += cutoff * (saw - lp);
                    gain * env.value(t, hold_s) * 1.4 * lp
                });
            }
            BassTimbre::Fm => {
                let env = Adsr {
                    attack_s: 0.003,
                    decay_s: 0.25,
                    sustain: 0.5,
                    release_s: 0.05,
                };
                self.add(t_s, env.length_s(hold_s), |t| {
                    let index = 2.5 * (-t * 10.0).exp() + 0.4;
                    let m = (TAU * hz * t).sin();
                    gain * env.value(t, hold_s) * (TAU * hz * t + index * m).sin()
                });
            }
            BassTimbre::Pluck => {
                self.pluck(t_s, hold_s + 0.2, hz, gain * 1.2, 0.996, noise);
            }
        }
    }

    /// Karplus–Strong plucked string: `damping` close to 1 rings longer.
    pub fn pluck(
        &mut self,
        t_s: f32,
        len_s: f32,
        hz: f32,
        gain: f32,
        damping: f32,
        noise: &mut Noise,
    ) {
        let period = ((self.sample_rate as f32 / hz).round() as usize).max(2);
        let mut line: Vec<f32> = (0..period).map(|_| noise.sample()).collect();
        let mut i = 0usize;
        let fade = 0.05f32;
        self.add(t_s, len_s, |t| {
            let next = (i + 1) % period;
            let out = line[i];
            line[i] = damping * 0.5 * (line[i] + line[next]);
            i = next;
            let tail = ((len_s - t) / fade).clamp(0.0, 1.0);
            gain * 0.6 * out * tail
        });
    }

    /// One chord tone held `hold_s` seconds.
    pub fn chord_tone(
        &mut self,
        t_s: f32,
        hold_s: f32,
        note: i32,
        gain: f32,
        timbre: ChordTimbre,
        noise: &mut Noise,
    ) {
        let hz = midi_hz(note);
        match timbre {
            ChordTimbre::Pad => {
                let env = Adsr {
                    attack_s: 0.25,
                    decay_s: 0.4,
                    sustain: 0.8,
                    release_s: 0.4,
                };
                self.add(t_s, env.length_s(hold_s), |t| {
                    let detune = 1.004;
                    let x = (TAU * hz * t).sin()
                        + 0.5 * (TAU * 2.0 * hz * t).sin()
                        + 0.25 * (TAU * 3.0 * hz * t).sin()
                        + 0.6 * (TAU * hz * detune * t).sin();
                    gain * 0.4 * env.value(t, hold_s) * x
                });
            }
            ChordTimbre::EPiano => {
                let env = Adsr {
                    attack_s: 0.003,
                    decay_s: 0.8,
                    sustain: 0.25,
                    release_s: 0.2,
                };
                self.add(t_s, env.length_s(hold_s), |t| {
                    let index = 1.8 * (-t * 6.0).exp();
                    let m = (TAU * hz * t).sin();
                    gain * 0.7 * env.value(t, hold_s) * (TAU * hz * t + index * m).sin()
                });
            }
            ChordTimbre::Organ => {
                let env = Adsr {
                    attack_s: 0.01,
                    decay_s: 0.05,
                    sustain: 0.9,
                    release_s: 0.06,
                };
                self.add(t_s, env.length_s(hold_s), |t| {
                    let x = (TAU * hz * t).sin()
                        + 0.7 * (TAU * 2.0 * hz * t).sin()
                        + 0.45 * (TAU * 4.0 * hz * t).sin()
                        + 0.3 * (TAU * 0.5 * hz * t).sin();
                    gain * 0.35 * env.value(t, hold_s) * x
                });
            }
            ChordTimbre::Stab => {
                let env = Adsr {
                    attack_s: 0.002,
                    decay_s: 0.12,
                    sustain: 0.0,
                    release_s: 0.05,
                };
                self.add(t_s, env.length_s(hold_s.min(0.2)), |t| {
                    let saw = 2.0 * (hz * t).fract() - 1.0;
                    let saw2 = 2.0 * (hz * 1.007 * t).fract() - 1.0;
                    gain * 0.45 * env.value(t, hold_s.min(0.2)) * (saw + saw2)
                });
            }
            ChordTimbre::Zither => {
                self.pluck(t_s, hold_s.max(0.4) + 0.3, hz, gain, 0.998, noise);
            }
        }
    }

    /// A lead (melody) note held `hold_s` seconds.
    pub fn lead(
        &mut self,
        t_s: f32,
        hold_s: f32,
        note: i32,
        gain: f32,
        timbre: LeadTimbre,
        noise: &mut Noise,
    ) {
        let hz = midi_hz(note);
        let dt = 1.0 / self.sample_rate as f32;
        match timbre {
            LeadTimbre::Synth => {
                let env = Adsr {
                    attack_s: 0.01,
                    decay_s: 0.1,
                    sustain: 0.7,
                    release_s: 0.08,
                };
                let mut lp = 0.0f32;
                self.add(t_s, env.length_s(hold_s), |t| {
                    let sq = if (hz * t).fract() < 0.5 { 1.0 } else { -1.0 };
                    lp += 0.2 * (sq - lp);
                    gain * 0.5 * env.value(t, hold_s) * lp
                });
            }
            LeadTimbre::Flute => {
                let env = Adsr {
                    attack_s: 0.06,
                    decay_s: 0.1,
                    sustain: 0.85,
                    release_s: 0.1,
                };
                let mut phase = 0.0f32;
                self.add(t_s, env.length_s(hold_s), |t| {
                    let vib = 1.0 + 0.006 * (TAU * 5.0 * t).sin() * (t * 3.0).min(1.0);
                    phase += TAU * hz * vib * dt;
                    let breath = 0.08 * noise.sample();
                    gain * 0.7
                        * env.value(t, hold_s)
                        * (phase.sin() + 0.1 * (2.0 * phase).sin() + breath)
                });
            }
            LeadTimbre::Bowed => {
                let env = Adsr {
                    attack_s: 0.08,
                    decay_s: 0.2,
                    sustain: 0.8,
                    release_s: 0.12,
                };
                let mut phase = 0.0f32;
                let mut lp = 0.0f32;
                self.add(t_s, env.length_s(hold_s), |t| {
                    let vib = 1.0 + 0.012 * (TAU * 5.5 * t).sin() * (t * 2.0).min(1.0);
                    phase += hz * vib * dt;
                    let saw = 2.0 * phase.fract() - 1.0;
                    lp += 0.25 * (saw - lp);
                    gain * 0.6 * env.value(t, hold_s) * lp
                });
            }
            LeadTimbre::Plucked => {
                self.pluck(t_s, hold_s + 0.25, hz, gain, 0.995, noise);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adsr_rises_sustains_and_releases_to_zero() {
        let e = Adsr {
            attack_s: 0.1,
            decay_s: 0.1,
            sustain: 0.5,
            release_s: 0.2,
        };
        assert!((e.value(0.05, 1.0) - 0.5).abs() < 1e-6);
        assert!((e.value(0.1, 1.0) - 1.0).abs() < 1e-6);
        assert!((e.value(0.5, 1.0) - 0.5).abs() < 1e-6);
        assert!((e.value(1.1, 1.0) - 0.25).abs() < 1e-6);
        assert_eq!(e.value(1.3, 1.0), 0.0);
        assert_eq!(e.value(-0.1, 1.0), 0.0);
    }

    #[test]
    fn midi_69_is_440_hz() {
        assert!((midi_hz(69) - 440.0).abs() < 1e-3);
        assert!((midi_hz(57) - 220.0).abs() < 1e-3);
    }
}
