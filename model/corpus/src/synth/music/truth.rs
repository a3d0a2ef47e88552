//! The ground truth every synthesised clip carries: tempo, beat and bar times, sections
//! and their energies. Written as `beats/<clip>.json` beside the audio, read back by tests,
//! the beat-tracker evaluation and the dance choreographer.

use serde::{Deserialize, Serialize};

/// Kind of a song section; energy rises from intro to chorus and falls in breaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SectionKind {
    /// Opening, sparse.
    Intro,
    /// Verse, medium energy.
    Verse,
    /// Chorus, loudest.
    Chorus,
    /// Breakdown, drums mostly out.
    Break,
    /// Closing, sparse.
    Outro,
}

impl SectionKind {
    /// Nominal energy level before a style's profile and jitter are applied (0..1).
    pub fn level(self) -> f32 {
        match self {
            SectionKind::Intro => 0.15,
            SectionKind::Verse => 0.5,
            SectionKind::Chorus => 0.95,
            SectionKind::Break => 0.25,
            SectionKind::Outro => 0.12,
        }
    }
}

/// One section of a clip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SectionTruth {
    /// What kind of section.
    pub kind: SectionKind,
    /// Index of its first bar.
    pub first_bar: usize,
    /// Number of bars.
    pub bars: usize,
    /// Start time, s.
    pub start_s: f32,
    /// End time, s (the next section's start).
    pub end_s: f32,
    /// Energy 0..1 (scales drum density, loudness and dance amplitude).
    pub energy: f32,
}

/// Ground truth of one clip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BeatTruth {
    /// Clip name (file stem).
    pub clip: String,
    /// Genre id.
    pub genre: u8,
    /// Genre name.
    pub genre_name: String,
    /// Tempo, beats per minute (constant within a clip).
    pub bpm: f32,
    /// Beats per bar (always 4 here).
    pub beats_per_bar: u32,
    /// Audio sample rate, Hz.
    pub sample_rate: u32,
    /// Clip length, s.
    pub duration_s: f32,
    /// Swing amount of the off-grid subdivisions.
    pub swing: f32,
    /// Time of the first beat (a downbeat), s.
    pub first_beat_s: f32,
    /// Every beat, s.
    pub beat_times_s: Vec<f32>,
    /// Every bar's downbeat, s.
    pub bar_starts_s: Vec<f32>,
    /// Sections in order, covering every bar.
    pub sections: Vec<SectionTruth>,
}

impl BeatTruth {
    /// Seconds per beat.
    pub fn beat_period_s(&self) -> f32 {
        60.0 / self.bpm
    }

    /// Beats elapsed since the first beat at time `t_s` (negative before it).
    pub fn beat_position(&self, t_s: f32) -> f32 {
        (t_s - self.first_beat_s) / self.beat_period_s()
    }

    /// Index of the section playing at `t_s` (the first before the music starts, the
    /// last after it ends).
    pub fn section_index_at(&self, t_s: f32) -> usize {
        self.sections
            .iter()
            .position(|s| t_s < s.end_s)
            .unwrap_or(self.sections.len().saturating_sub(1))
    }

    /// Section energy at `t_s`, ramped linearly over one beat across section boundaries
    /// so that dance amplitude changes smoothly. 0.3 when there are no sections.
    pub fn energy_at(&self, t_s: f32) -> f32 {
        if self.sections.is_empty() {
            return 0.3;
        }
        let i = self.section_index_at(t_s);
        let cur = self.sections[i].energy;
        let ramp = self.beat_period_s();
        if i > 0 {
            let start = self.sections[i].start_s;
            let k = (t_s - start) / ramp;
            if (0.0..1.0).contains(&k) {
                let prev = self.sections[i - 1].energy;
                return prev + (cur - prev) * k;
            }
        }
        cur
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth() -> BeatTruth {
        BeatTruth {
            clip: "c".into(),
            genre: 0,
            genre_name: "Popping".into(),
            bpm: 120.0,
            beats_per_bar: 4,
            sample_rate: 22050,
            duration_s: 10.0,
            swing: 0.0,
            first_beat_s: 0.5,
            beat_times_s: vec![],
            bar_starts_s: vec![],
            sections: vec![
                SectionTruth {
                    kind: SectionKind::Intro,
                    first_bar: 0,
                    bars: 2,
                    start_s: 0.5,
                    end_s: 4.5,
                    energy: 0.2,
                },
                SectionTruth {
                    kind: SectionKind::Chorus,
                    first_bar: 2,
                    bars: 2,
                    start_s: 4.5,
                    end_s: 8.5,
                    energy: 0.8,
                },
            ],
        }
    }

    #[test]
    fn energy_ramps_over_one_beat_at_a_boundary() {
        let t = truth();
        assert!((t.energy_at(1.0) - 0.2).abs() < 1e-6);
        assert!((t.energy_at(4.75) - 0.5).abs() < 1e-5);
        assert!((t.energy_at(6.0) - 0.8).abs() < 1e-6);
        assert!((t.energy_at(9.5) - 0.8).abs() < 1e-6);
        assert!((t.beat_position(1.5) - 2.0).abs() < 1e-6);
    }
}
