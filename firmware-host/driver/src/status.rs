//! The status line of a running show (indicatif): progress through the track, tempo, a
//! beat flash, per-servo tracking error and faults so far.
//!
//! ```text
//! ⠹ [#########>--------------]  12.3/30.0 s  96.0 BPM ●  err max 4.1° mean 1.2°  faults 0  running
//! ```
//!
//! Tracking error is |last command − last present position| per servo, so it includes
//! the servos' own lag behind a moving command (a few degrees while dancing is normal).
//! The line is drawn on stderr only when stderr is a terminal, and not at all when
//! hidden (e.g. with `-v`, where tracing logs take the terminal).

use crate::output::LoopPhase;
use crate::show::ShowProgress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// "err max 4.1° mean 1.2°" (or "err -" before any reading), for status lines.
pub fn tracking_error_text(stats: &crate::show::StatsSnapshot) -> String {
    match stats.tracking_max_mean() {
        Some((max, mean)) => format!("err max {max:.1}° mean {mean:.1}°"),
        None => "err -".to_string(),
    }
}

/// A beat lights the flash for this long, seconds.
const FLASH_S: f64 = 0.12;

/// The status line (see the module docs).
pub struct StatusLine {
    bar: ProgressBar,
    duration_s: f64,
    tempo_bpm: f32,
    beats_s: Vec<f64>,
}

impl StatusLine {
    /// A line for a track of `duration_s` seconds with its tempo and beat times
    /// (sorted); `hidden` draws nothing.
    pub fn new(duration_s: f64, tempo_bpm: f32, beats_s: Vec<f64>, hidden: bool) -> Self {
        let target = if hidden {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr_with_hz(10)
        };
        let bar = ProgressBar::with_draw_target(Some(millis(duration_s)), target);
        let style = ProgressStyle::with_template("{spinner} [{bar:24}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("#>-");
        bar.set_style(style);
        Self {
            bar,
            duration_s,
            tempo_bpm,
            beats_s,
        }
    }

    /// Whether a beat fell within the flash time before `t_s`.
    pub fn beat_flash(&self, t_s: f64) -> bool {
        let i = self.beats_s.partition_point(|&b| b <= t_s);
        i > 0 && t_s - self.beats_s[i - 1] < FLASH_S
    }

    /// The text after the bar for `p`.
    pub fn message(&self, p: &ShowProgress) -> String {
        let t = p.clock_s.clamp(0.0, self.duration_s.max(0.0));
        let flash = if self.beat_flash(p.clock_s) {
            "●"
        } else {
            "○"
        };
        let err = tracking_error_text(&p.stats);
        format!(
            "{t:6.1}/{:.1} s  {:.1} BPM {flash}  {err}  faults {}  {}",
            self.duration_s,
            self.tempo_bpm,
            p.stats.faults(),
            phase_name(p.phase)
        )
    }

    /// Redraws for `p`.
    pub fn update(&self, p: &ShowProgress) {
        self.bar
            .set_position(millis(p.clock_s.clamp(0.0, self.duration_s)));
        self.bar.set_message(self.message(p));
        self.bar.tick();
    }

    /// Removes the line.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

fn millis(s: f64) -> u64 {
    (s.max(0.0) * 1000.0) as u64
}

/// Short lower-case name of a loop phase.
pub fn phase_name(p: LoopPhase) -> &'static str {
    match p {
        LoopPhase::SoftStart => "soft start",
        LoopPhase::Running => "running",
        LoopPhase::Hold => "hold (no targets)",
        LoopPhase::WatchdogRest => "watchdog: resting",
        LoopPhase::SoftStop => "soft stop",
        LoopPhase::Reconnecting => "reconnecting",
        LoopPhase::Done => "done",
        LoopPhase::Paused => "paused",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::show::StatsSnapshot;

    #[test]
    fn the_flash_follows_the_beats_and_the_message_has_the_figures() {
        let s = StatusLine::new(10.0, 120.0, vec![0.5, 1.0, 1.5], true);
        assert!(!s.beat_flash(0.4));
        assert!(s.beat_flash(0.55));
        assert!(!s.beat_flash(0.7));
        assert!(s.beat_flash(1.0));
        let p = ShowProgress {
            clock_s: 1.05,
            frames_sent: 40,
            sent_until_s: 2.0,
            frames_buffered: 3,
            phase: LoopPhase::Running,
            stats: StatsSnapshot {
                tracking_err_deg: vec![1.0, 3.0],
                writes: 1,
                reads: 1,
                failed_calls: 0,
                servo_errors: 2,
                hw_faulted: 0,
            },
        };
        let m = s.message(&p);
        for part in [
            "1.1/10.0 s",
            "120.0 BPM ●",
            "max 3.0°",
            "mean 2.0°",
            "faults 2",
            "running",
        ] {
            assert!(m.contains(part), "{m:?} lacks {part:?}");
        }
    }
}
