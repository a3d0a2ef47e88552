//! Drum patterns: one bar of 16 sixteenth-note steps per instrument, as bit masks
//! (bit `i` set = a hit on step `i`; steps 0, 4, 8, 12 are the four beats).

use super::style::DrumFamily;

/// One bar of drums.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DrumPattern {
    /// Kick (or, for folk styles, the big frame drum).
    pub kick: u16,
    /// Snare / clap (folk: the high drum).
    pub snare: u16,
    /// Closed hat (folk: woodblock; swing: ride).
    pub hat: u16,
    /// Open hat (folk: small cymbal).
    pub open_hat: u16,
}

/// Bit mask from a list of steps.
const fn steps(list: &[u8]) -> u16 {
    let mut m = 0u16;
    let mut i = 0;
    while i < list.len() {
        m |= 1 << list[i];
        i += 1;
    }
    m
}

const ALL16: u16 = 0xFFFF;
const EIGHTHS: u16 = steps(&[0, 2, 4, 6, 8, 10, 12, 14]);
const OFFBEATS: u16 = steps(&[2, 6, 10, 14]);
const BACKBEAT: u16 = steps(&[4, 12]);

const fn p(kick: u16, snare: u16, hat: u16, open_hat: u16) -> DrumPattern {
    DrumPattern {
        kick,
        snare,
        hat,
        open_hat,
    }
}

const FOUR_ON_FLOOR: [DrumPattern; 3] = [
    p(steps(&[0, 4, 8, 12]), BACKBEAT, ALL16 & !OFFBEATS, OFFBEATS),
    p(steps(&[0, 4, 8, 12]), BACKBEAT, EIGHTHS, OFFBEATS),
    p(
        steps(&[0, 4, 8, 12, 14]),
        steps(&[4, 12, 15]),
        ALL16,
        OFFBEATS,
    ),
];
const BOOM_BAP: [DrumPattern; 3] = [
    p(steps(&[0, 7, 10]), BACKBEAT, EIGHTHS, 0),
    p(steps(&[0, 3, 8, 10]), BACKBEAT, EIGHTHS, steps(&[14])),
    p(steps(&[0, 6, 8, 11]), steps(&[4, 12, 15]), ALL16, 0),
];
const BREAKBEAT: [DrumPattern; 3] = [
    p(
        steps(&[0, 2, 10, 11]),
        steps(&[4, 7, 9, 12, 15]),
        EIGHTHS,
        0,
    ),
    p(
        steps(&[0, 6, 8, 10]),
        steps(&[4, 12, 14]),
        ALL16,
        steps(&[10]),
    ),
    p(
        steps(&[0, 3, 8, 11]),
        steps(&[4, 12]),
        EIGHTHS,
        steps(&[6, 14]),
    ),
];
const FUNK: [DrumPattern; 3] = [
    p(
        steps(&[0, 3, 8, 10]),
        steps(&[4, 7, 9, 12]),
        ALL16,
        steps(&[14]),
    ),
    p(steps(&[0, 6, 8, 11]), steps(&[4, 12, 15]), ALL16, 0),
    p(
        steps(&[0, 2, 8, 10, 11]),
        steps(&[4, 12]),
        EIGHTHS,
        steps(&[6]),
    ),
];
const HALF_TIME: [DrumPattern; 3] = [
    p(steps(&[0, 11]), steps(&[8]), ALL16, 0),
    p(steps(&[0, 3, 10]), steps(&[8]), EIGHTHS, steps(&[14])),
    p(steps(&[0, 6, 11, 14]), steps(&[8]), ALL16, 0),
];
const POP: [DrumPattern; 3] = [
    p(steps(&[0, 8]), BACKBEAT, EIGHTHS, 0),
    p(steps(&[0, 6, 8]), BACKBEAT, EIGHTHS, steps(&[14])),
    p(steps(&[0, 8, 10]), steps(&[4, 12, 13]), ALL16, 0),
];
const SWING: [DrumPattern; 3] = [
    p(steps(&[0, 8]), BACKBEAT, steps(&[0, 4, 6, 8, 12, 14]), 0),
    p(steps(&[0]), BACKBEAT, steps(&[0, 4, 6, 8, 12, 14]), 0),
    p(
        steps(&[0, 10]),
        steps(&[4, 12, 14]),
        steps(&[0, 4, 6, 8, 12, 14]),
        0,
    ),
];
const FOLK: [DrumPattern; 3] = [
    p(steps(&[0, 8]), steps(&[4, 12]), EIGHTHS, 0),
    p(
        steps(&[0, 6, 8]),
        steps(&[4, 10, 12]),
        steps(&[0, 4, 8, 12]),
        0,
    ),
    p(steps(&[0, 3, 8, 11]), steps(&[4, 6, 12, 14]), EIGHTHS, 0),
];

/// The patterns a family chooses from (one is drawn per section).
pub fn patterns(family: DrumFamily) -> &'static [DrumPattern] {
    match family {
        DrumFamily::FourOnFloor => &FOUR_ON_FLOOR,
        DrumFamily::BoomBap => &BOOM_BAP,
        DrumFamily::Breakbeat => &BREAKBEAT,
        DrumFamily::Funk => &FUNK,
        DrumFamily::HalfTime => &HALF_TIME,
        DrumFamily::Pop => &POP,
        DrumFamily::Swing => &SWING,
        DrumFamily::Folk => &FOLK,
    }
}

/// Thin a pattern for low energy: below 0.35 only the kick on the downbeat and the
/// backbeat survive and hats fall to quarter notes; below 0.6 the 16th hats fall to 8ths.
pub fn thin(pat: DrumPattern, energy: f32) -> DrumPattern {
    if energy < 0.35 {
        DrumPattern {
            kick: pat.kick & steps(&[0, 8]),
            snare: pat.snare & BACKBEAT | (pat.snare & steps(&[8])),
            hat: pat.hat & steps(&[0, 4, 8, 12]),
            open_hat: 0,
        }
    } else if energy < 0.6 {
        DrumPattern {
            hat: pat.hat & EIGHTHS,
            ..pat
        }
    } else {
        pat
    }
}

/// A one-beat snare fill on the last beat of a bar (steps 12..15).
pub fn with_fill(pat: DrumPattern) -> DrumPattern {
    DrumPattern {
        snare: pat.snare | steps(&[12, 13, 14, 15]),
        kick: pat.kick & !steps(&[13, 14, 15]),
        ..pat
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pattern_marks_the_downbeat_with_a_kick() {
        for fam in [
            DrumFamily::FourOnFloor,
            DrumFamily::BoomBap,
            DrumFamily::Breakbeat,
            DrumFamily::Funk,
            DrumFamily::HalfTime,
            DrumFamily::Pop,
            DrumFamily::Swing,
            DrumFamily::Folk,
        ] {
            for pat in patterns(fam) {
                assert_eq!(pat.kick & 1, 1, "{fam:?}");
                assert_eq!(thin(*pat, 0.1).kick & 1, 1);
            }
        }
    }
}
