//! Reading the output loop's telemetry CSV and scoring it against a beat grid.

use std::path::Path;

/// A telemetry log: `t_s`, then `cmd:<servo>`, `pos:<servo>` per servo.
#[derive(Debug, Clone)]
pub struct Telemetry {
    /// Servo names, rig order.
    pub names: Vec<String>,
    /// Tick times, seconds.
    pub t_s: Vec<f64>,
    /// Commands, `ticks × servos`, degrees.
    pub cmd: Vec<f32>,
    /// Present positions, `ticks × servos` (NaN where not read).
    pub pos: Vec<f32>,
}

impl Telemetry {
    /// Parses a telemetry CSV (panics on a malformed file: tests only).
    pub fn load(path: &Path) -> Telemetry {
        let text = std::fs::read_to_string(path).expect("telemetry CSV");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        assert_eq!(header[0], "t_s");
        let names: Vec<String> = header[1..]
            .chunks(2)
            .map(|c| {
                let n = c[0].strip_prefix("cmd:").expect("cmd: column");
                assert_eq!(c[1], format!("pos:{n}"));
                n.to_string()
            })
            .collect();
        let (mut t_s, mut cmd, mut pos) = (Vec::new(), Vec::new(), Vec::new());
        for line in lines {
            let v: Vec<&str> = line.split(',').collect();
            assert_eq!(v.len(), header.len(), "row {line}");
            t_s.push(v[0].parse().expect("t_s"));
            for c in v[1..].chunks(2) {
                cmd.push(c[0].parse().expect("cmd"));
                pos.push(if c[1].is_empty() {
                    f32::NAN
                } else {
                    c[1].parse().expect("pos")
                });
            }
        }
        Telemetry {
            names,
            t_s,
            cmd,
            pos,
        }
    }

    /// Servo count.
    pub fn servos(&self) -> usize {
        self.names.len()
    }

    /// Ticks.
    pub fn ticks(&self) -> usize {
        self.t_s.len()
    }

    /// Present positions of servo `i` over the run.
    pub fn pos_of(&self, i: usize) -> Vec<f32> {
        let n = self.servos();
        (0..self.ticks()).map(|k| self.pos[k * n + i]).collect()
    }

    /// Present positions linearly resampled at `fps` from `t0_s` to the last tick,
    /// `frames × servos` (ticks without a read are skipped).
    pub fn pos_resampled(&self, fps: f64, t0_s: f64) -> Vec<f32> {
        let n = self.servos();
        let rows: Vec<usize> = (0..self.ticks())
            .filter(|&k| self.pos[k * n..(k + 1) * n].iter().all(|p| p.is_finite()))
            .collect();
        let mut out = Vec::new();
        let Some(&last) = rows.last() else {
            return out;
        };
        let mut j = 0;
        let mut t = t0_s;
        while t <= self.t_s[last] {
            while j + 1 < rows.len() && self.t_s[rows[j + 1]] <= t {
                j += 1;
            }
            let a = rows[j];
            let b = rows[(j + 1).min(rows.len() - 1)];
            let (ta, tb) = (self.t_s[a], self.t_s[b]);
            let w = if tb > ta {
                ((t - ta) / (tb - ta)).clamp(0.0, 1.0) as f32
            } else {
                0.0
            };
            for i in 0..n {
                let (pa, pb) = (self.pos[a * n + i], self.pos[b * n + i]);
                out.push(pa + (pb - pa) * w);
            }
            t += 1.0 / fps;
        }
        out
    }
}

/// BAS of the servos' present positions (resampled to 30 fps from t = 0) on `beats_s`,
/// and on the same grid shifted by half a beat.
pub fn bas_on_and_off_beat(tel: &Telemetry, beats_s: &[f64], beat_period_s: f64) -> (f64, f64) {
    let data = tel.pos_resampled(30.0, 0.0);
    let n = tel.servos();
    let on = evaluation::metrics::bas_from_channels(&data, n, 30.0, beats_s).expect("BAS on beat");
    let shifted: Vec<f64> = beats_s.iter().map(|b| b + 0.5 * beat_period_s).collect();
    let off =
        evaluation::metrics::bas_from_channels(&data, n, 30.0, &shifted).expect("BAS off beat");
    (on, off)
}
