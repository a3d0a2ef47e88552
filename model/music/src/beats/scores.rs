//! How well estimated beats match annotated ones: the standard beat-tracking scores, with
//! mir_eval's definitions (Raffel et al., "mir_eval", ISMIR 2014; `mir_eval.beat`):
//! F-measure within ±70 ms, the continuity scores CMLt and AMLt (Hainsworth 2004, Klapuri
//! et al. 2006), and tempo accuracy Acc1 / Acc2 (within 4 %, Acc2 also at the octave and
//! triple/third).
//!
//! As `mir_eval.beat.evaluate` does, beats before 5 s are ignored on both sides ([`trim`]):
//! trackers settle during the first seconds.

/// Beats before this time are not scored (mir_eval's `trim_beats` default).
pub const MIN_BEAT_TIME_S: f64 = 5.0;
/// F-measure window, seconds each side.
pub const F_MEASURE_WINDOW_S: f64 = 0.07;
/// Continuity thresholds on phase and period, as fractions of the beat interval.
pub const CONTINUITY_THRESHOLD: f64 = 0.175;
/// Tempo tolerance of Acc1 / Acc2.
pub const TEMPO_TOLERANCE: f64 = 0.04;

/// The scores of one file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BeatScores {
    /// F-measure of beats matched within ±70 ms.
    pub f_measure: f64,
    /// Correct metrical level, total: the fraction of beats tracked continuously at the
    /// annotated level, in any number of runs.
    pub cmlt: f64,
    /// Allowed metrical levels, total: as CMLt, at the best of the annotated level,
    /// the off-beat, double and half tempo.
    pub amlt: f64,
    /// Whether the tempo is within 4 % of the annotated one.
    pub acc1: bool,
    /// Whether the tempo, or 2×, 3×, ½× or ⅓× of it, is within 4 %.
    pub acc2: bool,
    /// The estimated tempo: 60 / the median interval of the (trimmed) estimated beats.
    pub tempo_bpm: f64,
    /// The annotated tempo, by the same rule.
    pub reference_tempo_bpm: f64,
    /// How many annotated beats after the music's first one the tracker's tempo settled:
    /// from there on [`SETTLED_BEATS`] estimated inter-beat intervals in a row are
    /// within 4 % of the annotated local interval (`None`: it never did). Untrimmed: the
    /// start is what it measures. Not a mir_eval score.
    pub settle_beats: Option<f64>,
}

/// Consecutive estimated intervals within the tempo tolerance that count as settled.
pub const SETTLED_BEATS: usize = 8;

/// Beats at or after [`MIN_BEAT_TIME_S`].
pub fn trim(beats: &[f64]) -> Vec<f64> {
    beats
        .iter()
        .copied()
        .filter(|&b| b >= MIN_BEAT_TIME_S)
        .collect()
}

/// Every score of `estimated` against `reference` (seconds, increasing), both trimmed
/// first as `mir_eval.beat.evaluate` does; tempi too come from the trimmed beats.
pub fn score(reference: &[f64], estimated: &[f64]) -> BeatScores {
    let (r, e) = (trim(reference), trim(estimated));
    let (cmlt, amlt) = continuity(&r, &e);
    let tempo_bpm = tempo_from_beats(&e);
    let reference_tempo_bpm = tempo_from_beats(&r);
    let (acc1, acc2) = tempo_accuracy(tempo_bpm, reference_tempo_bpm);
    BeatScores {
        // mir_eval scores nothing against nothing as 0.
        f_measure: if r.is_empty() || e.is_empty() {
            0.0
        } else {
            super::f_measure(&r, &e, F_MEASURE_WINDOW_S)
        },
        cmlt,
        amlt,
        acc1,
        acc2,
        tempo_bpm,
        reference_tempo_bpm,
        settle_beats: settle_beats(reference, estimated),
    }
}

/// See [`BeatScores::settle_beats`]: annotated beats from the first one until the start
/// of the first run of [`SETTLED_BEATS`] estimated intervals, each within
/// [`TEMPO_TOLERANCE`] of the annotated interval around it (fractional: beats counted at
/// the local annotated interval).
pub fn settle_beats(reference: &[f64], estimated: &[f64]) -> Option<f64> {
    if reference.len() < 2 || estimated.len() < SETTLED_BEATS + 1 {
        return None;
    }
    // The annotated interval around time t: that of the reference beats bracketing it
    // (the first or last interval outside them).
    let ref_ibi = |t: f64| {
        let k = reference
            .partition_point(|&r| r <= t)
            .clamp(1, reference.len() - 1);
        reference[k] - reference[k - 1]
    };
    let ok: Vec<bool> = estimated
        .windows(2)
        .map(|w| {
            let d = w[1] - w[0];
            let r = ref_ibi(0.5 * (w[0] + w[1]));
            r > 0.0 && (d / r - 1.0).abs() <= TEMPO_TOLERANCE
        })
        .collect();
    let first = ok
        .windows(SETTLED_BEATS)
        .position(|w| w.iter().all(|&x| x))?;
    let settled_s = estimated[first];
    let r0 = reference[0];
    if settled_s <= r0 {
        return Some(0.0);
    }
    // Whole annotated beats passed, plus the fraction of the current interval.
    let k = reference.partition_point(|&r| r <= settled_s);
    let whole = (k - 1) as f64;
    let frac = if k < reference.len() {
        (settled_s - reference[k - 1]) / (reference[k] - reference[k - 1])
    } else {
        (settled_s - reference[k - 1]) / ref_ibi(settled_s)
    };
    Some(whole + frac)
}

/// 60 / the median inter-beat interval (0 with fewer than two beats).
pub fn tempo_from_beats(beats: &[f64]) -> f64 {
    let mut ibi: Vec<f64> = beats.windows(2).map(|w| w[1] - w[0]).collect();
    if ibi.is_empty() {
        return 0.0;
    }
    ibi.sort_by(f64::total_cmp);
    let n = ibi.len();
    let median = if n % 2 == 1 {
        ibi[n / 2]
    } else {
        0.5 * (ibi[n / 2 - 1] + ibi[n / 2])
    };
    if median > 0.0 {
        60.0 / median
    } else {
        0.0
    }
}

/// Acc1 (within [`TEMPO_TOLERANCE`]) and Acc2 (also at ×2, ×3, ×½, ×⅓).
pub fn tempo_accuracy(estimated_bpm: f64, reference_bpm: f64) -> (bool, bool) {
    if reference_bpm <= 0.0 || estimated_bpm <= 0.0 {
        return (false, false);
    }
    let near = |factor: f64| {
        (estimated_bpm - factor * reference_bpm).abs() <= TEMPO_TOLERANCE * factor * reference_bpm
    };
    let acc1 = near(1.0);
    let acc2 = acc1 || [2.0, 3.0, 0.5, 1.0 / 3.0].iter().any(|&f| near(f));
    (acc1, acc2)
}

/// (CMLt, AMLt) as `mir_eval.beat.continuity` computes them.
pub fn continuity(reference: &[f64], estimated: &[f64]) -> (f64, f64) {
    if reference.len() < 2 || estimated.len() < 2 {
        return (0.0, 0.0);
    }
    let variations = metrical_variations(reference);
    let totals: Vec<f64> = variations
        .iter()
        .map(|v| continuity_total(v, estimated))
        .collect();
    let best = totals.iter().copied().fold(0.0, f64::max);
    (totals[0], best)
}

/// The annotation at the allowed metrical levels, mir_eval's order: as annotated, the
/// off-beat, double tempo, half tempo (odd beats), half tempo (even beats).
fn metrical_variations(reference: &[f64]) -> [Vec<f64>; 5] {
    // The annotation at twice the rate: each beat and the midpoint after it.
    let mut double = Vec::with_capacity(2 * reference.len());
    for w in reference.windows(2) {
        double.push(w[0]);
        double.push(0.5 * (w[0] + w[1]));
    }
    if let Some(&last) = reference.last() {
        double.push(last);
    }
    [
        reference.to_vec(),
        double.iter().skip(1).step_by(2).copied().collect(),
        double.clone(),
        reference.iter().step_by(2).copied().collect(),
        reference.iter().skip(1).step_by(2).copied().collect(),
    ]
}

/// The fraction of beats of `estimated` that are continuously correct against one
/// metrical variation `reference` (mir_eval's "total" accuracy, its denominator the
/// larger of the two counts).
fn continuity_total(reference: &[f64], estimated: &[f64]) -> f64 {
    if reference.len() < 2 {
        return 0.0;
    }
    let n = reference.len().max(estimated.len());
    let mut used = vec![false; reference.len()];
    let mut successes = 0usize;
    for (m, &e) in estimated.iter().enumerate() {
        let (nearest, min_diff) = reference
            .iter()
            .enumerate()
            .map(|(i, &r)| (i, (e - r).abs()))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        if used[nearest] {
            continue;
        }
        let (ref_interval, est_interval) = if m == 0 || nearest == 0 {
            // First beat or first annotation: look forward (backward at the end).
            let ri = if nearest + 1 < reference.len() {
                reference[nearest + 1] - reference[nearest]
            } else {
                reference[nearest] - reference[nearest - 1]
            };
            let ei = if m + 1 < estimated.len() {
                estimated[m + 1] - estimated[m]
            } else {
                estimated[m] - estimated[m - 1]
            };
            (ri, ei)
        } else {
            (
                reference[nearest] - reference[nearest - 1],
                estimated[m] - estimated[m - 1],
            )
        };
        if ref_interval == 0.0 {
            continue;
        }
        let phase = (min_diff / ref_interval).abs();
        let period = (1.0 - est_interval / ref_interval).abs();
        if phase < CONTINUITY_THRESHOLD && period < CONTINUITY_THRESHOLD {
            used[nearest] = true;
            successes += 1;
        }
    }
    successes as f64 / n as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 120 BPM grid from 1 s to 30 s, the reference of the cases below.
    fn grid() -> Vec<f64> {
        (0..59).map(|k| 1.0 + 0.5 * f64::from(k)).collect()
    }

    // Expected values: mir_eval 0.8.2's `mir_eval.beat.evaluate` on the same beats, run
    // outside the project (its default 5 s trim).
    #[test]
    fn the_tempo_settles_where_eight_intervals_in_a_row_match_the_annotation() {
        // 120 BPM from 1.0 s; the tracker is at 100 BPM for its first 5 beats, then right.
        let reference: Vec<f64> = (0..40).map(|k| 1.0 + 0.5 * f64::from(k)).collect();
        let mut est: Vec<f64> = (0..5).map(|k| 1.2 + 0.6 * f64::from(k)).collect();
        let start = *est.last().unwrap();
        est.extend((1..30).map(|k| start + 0.5 * f64::from(k)));
        let s = settle_beats(&reference, &est).unwrap();
        // Settled from the last wrong beat at 3.6 s: 5.2 annotated beats after 1.0 s.
        assert!((s - 5.2).abs() < 1e-9, "{s}");
        // Right from the start: 0.
        assert_eq!(settle_beats(&reference, &reference), Some(0.0));
        // At double tempo all along: never (this is the annotated level's tempo).
        let double: Vec<f64> = (0..80).map(|k| 1.0 + 0.25 * f64::from(k)).collect();
        assert_eq!(settle_beats(&reference, &double), None);
        // Too few beats: never.
        assert_eq!(settle_beats(&reference, &reference[..5]), None);
    }

    #[test]
    fn scores_match_mir_eval_on_reference_cases() {
        let r = grid();
        let cases: [(&str, Vec<f64>, f64, f64, f64); 7] = [
            ("identical", r.clone(), 1.0, 1.0, 1.0),
            (
                "shift 35 ms",
                r.iter().map(|b| b + 0.035).collect(),
                1.0,
                1.0,
                1.0,
            ),
            (
                "half a beat late",
                r.iter().map(|b| b + 0.25).collect(),
                0.0,
                0.0,
                0.9804,
            ),
            (
                "half tempo",
                r.iter().step_by(2).copied().collect(),
                0.6753,
                0.0,
                1.0,
            ),
            (
                "double tempo",
                (0..118).map(|k| 1.0 + 0.25 * f64::from(k)).collect(),
                0.6667,
                0.0,
                0.9902,
            ),
            (
                "3 % fast",
                (0..60).map(|k| 1.0 + f64::from(k) * 60.0 / 123.6).collect(),
                0.1961,
                0.2353,
                0.4706,
            ),
            ("empty", vec![], 0.0, 0.0, 0.0),
        ];
        for (name, e, f, cmlt, amlt) in cases {
            let s = score(&r, &e);
            assert!((s.f_measure - f).abs() < 1e-3, "{name}: F {}", s.f_measure);
            assert!((s.cmlt - cmlt).abs() < 1e-3, "{name}: CMLt {}", s.cmlt);
            assert!((s.amlt - amlt).abs() < 1e-3, "{name}: AMLt {}", s.amlt);
        }
    }

    #[test]
    fn tempo_accuracy_allows_octaves_only_in_acc2() {
        assert_eq!(tempo_accuracy(123.0, 120.0), (true, true));
        assert_eq!(tempo_accuracy(126.0, 120.0), (false, false));
        assert_eq!(tempo_accuracy(240.0, 120.0), (false, true));
        assert_eq!(tempo_accuracy(40.5, 120.0), (false, true));
        assert_eq!(tempo_accuracy(0.0, 120.0), (false, false));
        assert!((tempo_from_beats(&grid()) - 120.0).abs() < 1e-9);
    }
}
