//! The 16 music style presets, one per genre of [`music::genres::GENRES`].
//!
//! A preset is a recipe, not a recording: a tempo range, a drum-pattern family, how much
//! swing, which bass / chord / lead timbres, which scale, and how loud its sections get.
//! Every clip draws its concrete tempo, patterns and progression from the preset with the
//! clip's random generator.

/// Which table of drum patterns a style draws from (see `drums.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrumFamily {
    /// Kick on every beat, off-beat open hats (house, some K-pop).
    FourOnFloor,
    /// Boom-bap hip-hop: syncopated kick, backbeat snare, 8th hats.
    BoomBap,
    /// Breakbeat: busy syncopated kick and snare.
    Breakbeat,
    /// Funk: 16th hats, ghost snares (popping, locking).
    Funk,
    /// Half-time: snare on beat 3, rolling hats (krump, urban).
    HalfTime,
    /// Pop backbeat with claps (choreography, street jazz).
    Pop,
    /// Jazz ride pattern, brushed snare on 2 and 4.
    Swing,
    /// Folk frame drums and woodblocks (Chinese classical, Dai, Miao, Korean, Uighur).
    Folk,
}

/// Bass voice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BassTimbre {
    /// Pure sine sub-bass.
    Sub,
    /// Low-passed sawtooth with a filter envelope.
    Saw,
    /// Two-operator FM bass.
    Fm,
    /// Plucked string (Karplus–Strong).
    Pluck,
}

/// Chord (harmony) voice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChordTimbre {
    /// Additive soft pad, slow attack.
    Pad,
    /// FM electric piano.
    EPiano,
    /// Drawbar-like additive organ.
    Organ,
    /// Short bright stabs.
    Stab,
    /// Plucked zither-like strings (Karplus–Strong).
    Zither,
}

/// Lead (melody) voice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LeadTimbre {
    /// Square-ish synth lead.
    Synth,
    /// Breathy sine flute.
    Flute,
    /// Bowed-string-like sawtooth with vibrato (erhu, haegeum).
    Bowed,
    /// Plucked (pipa, dutar).
    Plucked,
}

/// Scale the progression and melody use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    /// Ionian major.
    Major,
    /// Natural minor.
    Minor,
    /// Dorian minor (funk, jazz).
    Dorian,
    /// Major pentatonic (Chinese, Dai, Miao, Korean).
    Pentatonic,
    /// Harmonic minor (Uighur).
    HarmonicMinor,
}

impl Scale {
    /// Semitone offsets of the scale degrees above the tonic.
    pub fn degrees(self) -> &'static [i32] {
        match self {
            Scale::Major => &[0, 2, 4, 5, 7, 9, 11],
            Scale::Minor => &[0, 2, 3, 5, 7, 8, 10],
            Scale::Dorian => &[0, 2, 3, 5, 7, 9, 10],
            Scale::Pentatonic => &[0, 2, 4, 7, 9],
            Scale::HarmonicMinor => &[0, 2, 3, 5, 7, 8, 11],
        }
    }
}

/// How loud a style's sections are: section energy = `base + range · level`, where the
/// level comes from the section kind (intro low … chorus high) plus jitter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyProfile {
    /// Energy of the quietest section.
    pub base: f32,
    /// Span from quietest to loudest.
    pub range: f32,
}

/// One style preset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StylePreset {
    /// Genre id (index into [`music::genres::GENRES`]).
    pub genre: u8,
    /// Tempo range in beats per minute (inclusive), within 70–180.
    pub bpm: (f32, f32),
    /// Drum pattern family.
    pub drums: DrumFamily,
    /// Swing: how late the off-grid subdivisions fall, as a fraction of one subdivision
    /// (0 = straight, 0.33 ≈ triplet feel).
    pub swing: f32,
    /// Swing the 8th notes (jazz) instead of the 16th notes.
    pub swing_eighths: bool,
    /// Bass voice.
    pub bass: BassTimbre,
    /// Chord voice.
    pub chords: ChordTimbre,
    /// Lead voice.
    pub lead: LeadTimbre,
    /// Scale.
    pub scale: Scale,
    /// Section loudness.
    pub energy: EnergyProfile,
}

// A positional builder keeps the 16-row preset table readable.
#[allow(clippy::too_many_arguments)]
const fn preset(
    genre: u8,
    bpm: (f32, f32),
    drums: DrumFamily,
    swing: f32,
    swing_eighths: bool,
    bass: BassTimbre,
    chords: ChordTimbre,
    lead: LeadTimbre,
    scale: Scale,
    energy: (f32, f32),
) -> StylePreset {
    StylePreset {
        genre,
        bpm,
        drums,
        swing,
        swing_eighths,
        bass,
        chords,
        lead,
        scale,
        energy: EnergyProfile {
            base: energy.0,
            range: energy.1,
        },
    }
}

use BassTimbre as B;
use ChordTimbre as C;
use DrumFamily as D;
use LeadTimbre as L;

/// The 16 presets, indexed by genre id.
pub const STYLES: [StylePreset; 16] = [
    // Popping: funk, 95–115 BPM, tight 16ths.
    preset(
        0,
        (95.0, 115.0),
        D::Funk,
        0.08,
        false,
        B::Fm,
        C::Stab,
        L::Synth,
        Scale::Dorian,
        (0.35, 0.6),
    ),
    // Locking: 70s funk, faster, swung 16ths.
    preset(
        1,
        (105.0, 125.0),
        D::Funk,
        0.2,
        false,
        B::Saw,
        C::Organ,
        L::Synth,
        Scale::Dorian,
        (0.4, 0.6),
    ),
    // Hip-hop: boom-bap, lazy swing.
    preset(
        2,
        (85.0, 100.0),
        D::BoomBap,
        0.25,
        false,
        B::Sub,
        C::EPiano,
        L::Synth,
        Scale::Minor,
        (0.35, 0.6),
    ),
    // Jazz: swung 8ths.
    preset(
        3,
        (110.0, 160.0),
        D::Swing,
        0.33,
        true,
        B::Pluck,
        C::EPiano,
        L::Flute,
        Scale::Dorian,
        (0.25, 0.55),
    ),
    // Breaking: breakbeats.
    preset(
        4,
        (105.0, 130.0),
        D::Breakbeat,
        0.1,
        false,
        B::Saw,
        C::Stab,
        L::Synth,
        Scale::Minor,
        (0.45, 0.55),
    ),
    // House: four on the floor.
    preset(
        5,
        (118.0, 128.0),
        D::FourOnFloor,
        0.05,
        false,
        B::Saw,
        C::Stab,
        L::Synth,
        Scale::Minor,
        (0.4, 0.6),
    ),
    // Krump: slow, heavy half-time.
    preset(
        6,
        (70.0, 90.0),
        D::HalfTime,
        0.0,
        false,
        B::Sub,
        C::Pad,
        L::Synth,
        Scale::Minor,
        (0.55, 0.45),
    ),
    // Urban: half-time / trap feel.
    preset(
        7,
        (70.0, 100.0),
        D::HalfTime,
        0.12,
        false,
        B::Sub,
        C::Pad,
        L::Synth,
        Scale::Minor,
        (0.35, 0.6),
    ),
    // Street Jazz: pop backbeat, a little swing.
    preset(
        8,
        (95.0, 120.0),
        D::Pop,
        0.15,
        false,
        B::Fm,
        C::EPiano,
        L::Synth,
        Scale::Dorian,
        (0.35, 0.6),
    ),
    // Chinese classical: slow pentatonic, bowed lead, zither chords.
    preset(
        9,
        (70.0, 95.0),
        D::Folk,
        0.0,
        false,
        B::Pluck,
        C::Zither,
        L::Bowed,
        Scale::Pentatonic,
        (0.15, 0.5),
    ),
    // Dai: gentle flowing pentatonic, flute.
    preset(
        10,
        (75.0, 100.0),
        D::Folk,
        0.05,
        false,
        B::Sub,
        C::Zither,
        L::Flute,
        Scale::Pentatonic,
        (0.15, 0.5),
    ),
    // Korean: triplet-swung folk.
    preset(
        11,
        (80.0, 110.0),
        D::Folk,
        0.33,
        true,
        B::Pluck,
        C::Zither,
        L::Bowed,
        Scale::Pentatonic,
        (0.2, 0.55),
    ),
    // Choreography: pop / contemporary.
    preset(
        12,
        (90.0, 130.0),
        D::Pop,
        0.0,
        false,
        B::Saw,
        C::Pad,
        L::Synth,
        Scale::Major,
        (0.3, 0.6),
    ),
    // Kpop: bright, fast, four on the floor or pop.
    preset(
        13,
        (110.0, 140.0),
        D::FourOnFloor,
        0.0,
        false,
        B::Fm,
        C::Stab,
        L::Synth,
        Scale::Major,
        (0.4, 0.6),
    ),
    // Uighur: fast dap rhythms, harmonic minor, plucked dutar.
    preset(
        14,
        (120.0, 180.0),
        D::Folk,
        0.1,
        false,
        B::Pluck,
        C::Organ,
        L::Plucked,
        Scale::HarmonicMinor,
        (0.35, 0.6),
    ),
    // Miao: lively pentatonic with flute.
    preset(
        15,
        (100.0, 140.0),
        D::Folk,
        0.0,
        false,
        B::Sub,
        C::Zither,
        L::Flute,
        Scale::Pentatonic,
        (0.3, 0.55),
    ),
];

/// The preset of a genre id, or `None` when the id is out of range.
pub fn style(genre: u8) -> Option<&'static StylePreset> {
    STYLES.get(usize::from(genre))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_indexed_by_genre_and_tempos_in_range() {
        for (i, s) in STYLES.iter().enumerate() {
            assert_eq!(usize::from(s.genre), i);
            assert!(s.bpm.0 >= 70.0 && s.bpm.1 <= 180.0 && s.bpm.0 <= s.bpm.1);
            assert!(s.energy.base + s.energy.range <= 1.0 + 1e-6);
        }
    }
}
