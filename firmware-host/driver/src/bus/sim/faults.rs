//! Fault injection for the simulated bus, from a spec string such as
//! `drop=0.01,corrupt=0.001,dead=7,unplug=10s,spike=0.02:30ms,stall=3@2300,seed=42`.
//!
//! | item | meaning |
//! |---|---|
//! | `drop=P` | each status packet is lost with probability P |
//! | `corrupt=P` | each status packet has one byte flipped (a CRC error) with probability P |
//! | `dead=ID[@T]` | servo ID stops answering (and obeying) from time T (default 0); repeatable |
//! | `unplug=T[+D]` | the port vanishes at time T for D (default 1 s); repeatable |
//! | `spike=P:D` | a transaction's answers are delayed by an extra D with probability P |
//! | `stall=ID@TICKS` | an obstacle blocks servo ID at TICKS; pushing into it raises overload |
//! | `seed=N` | seed of the fault generator (runs are reproducible) |
//!
//! Times take `s` or `ms` (`10s`, `250ms`; a bare number is seconds) and count from the
//! simulator's start on its clock.

use std::fmt;

/// A parsed fault spec.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultSpec {
    /// Probability that a status packet is dropped.
    pub drop: f64,
    /// Probability that a status packet is corrupted.
    pub corrupt: f64,
    /// Servos that go dead, with the time they die.
    pub dead: Vec<(u8, f64)>,
    /// Port unplug windows: (start, duration) in seconds.
    pub unplug: Vec<(f64, f64)>,
    /// Latency spikes: probability per transaction and extra delay in seconds.
    pub spike: Option<(f64, f64)>,
    /// Obstacles: servo id and the tick position where it is blocked.
    pub stall: Vec<(u8, i32)>,
    /// Seed of the fault generator.
    pub seed: u64,
}

/// A fault spec that could not be parsed; names the offending item.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("fault spec `{spec}`: item `{item}`: {reason}")]
pub struct FaultSpecError {
    /// The whole spec.
    pub spec: String,
    /// The item that is wrong.
    pub item: String,
    /// What is wrong with it.
    pub reason: String,
}

/// Parses `10s`, `250ms`, `1.5` (seconds).
pub fn parse_duration_s(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let (num, scale) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else {
        (t, 1.0)
    };
    let v: f64 = num
        .parse()
        .map_err(|_| format!("`{t}` is not a duration (try 10s or 250ms)"))?;
    if !v.is_finite() || v < 0.0 {
        return Err(format!("`{t}` must be a non-negative duration"));
    }
    Ok(v * scale)
}

fn parse_probability(text: &str) -> Result<f64, String> {
    let p: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number"))?;
    if !(0.0..=1.0).contains(&p) {
        return Err(format!("probability {p} is outside 0..=1"));
    }
    Ok(p)
}

fn parse_id(text: &str) -> Result<u8, String> {
    let id: u32 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a servo id"))?;
    if id > u32::from(servo_protocol::MAX_SERVO_ID) {
        return Err(format!("servo id {id} is above 252"));
    }
    Ok(id as u8)
}

impl FaultSpec {
    /// No faults at all.
    pub fn none() -> Self {
        Self {
            seed: 1,
            ..Self::default()
        }
    }

    /// Whether the spec injects nothing.
    pub fn is_empty(&self) -> bool {
        self.drop == 0.0
            && self.corrupt == 0.0
            && self.dead.is_empty()
            && self.unplug.is_empty()
            && self.spike.is_none()
            && self.stall.is_empty()
    }

    /// Parses a comma-separated spec (empty string = no faults).
    pub fn parse(spec: &str) -> Result<Self, FaultSpecError> {
        let mut out = Self::none();
        for raw in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let err = |reason: String| FaultSpecError {
                spec: spec.to_string(),
                item: raw.to_string(),
                reason,
            };
            let (key, value) = raw
                .split_once('=')
                .ok_or_else(|| err("expected key=value".into()))?;
            match key.trim() {
                "drop" => out.drop = parse_probability(value).map_err(err)?,
                "corrupt" => out.corrupt = parse_probability(value).map_err(err)?,
                "dead" => {
                    let (id, at) = match value.split_once('@') {
                        Some((id, at)) => (id, parse_duration_s(at).map_err(err)?),
                        None => (value, 0.0),
                    };
                    out.dead.push((parse_id(id).map_err(err)?, at));
                }
                "unplug" => {
                    let (at, dur) = match value.split_once('+') {
                        Some((at, dur)) => (at, parse_duration_s(dur).map_err(err)?),
                        None => (value, 1.0),
                    };
                    let at = parse_duration_s(at).map_err(err)?;
                    if dur <= 0.0 {
                        return Err(err("the unplug duration must be above 0".into()));
                    }
                    out.unplug.push((at, dur));
                }
                "spike" => {
                    let (p, d) = value
                        .split_once(':')
                        .ok_or_else(|| err("expected spike=PROBABILITY:DURATION".into()))?;
                    out.spike = Some((
                        parse_probability(p).map_err(err)?,
                        parse_duration_s(d).map_err(err)?,
                    ));
                }
                "stall" => {
                    let (id, at) = value
                        .split_once('@')
                        .ok_or_else(|| err("expected stall=ID@TICKS".into()))?;
                    let ticks: i32 = at
                        .trim()
                        .parse()
                        .map_err(|_| err(format!("`{at}` is not a tick position")))?;
                    out.stall.push((parse_id(id).map_err(err)?, ticks));
                }
                "seed" => {
                    out.seed = value
                        .trim()
                        .parse()
                        .map_err(|_| err(format!("`{value}` is not an integer seed")))?
                }
                other => {
                    return Err(err(format!(
                        "unknown fault `{other}` (known: drop, corrupt, dead, unplug, spike, stall, seed)"
                    )))
                }
            }
        }
        Ok(out)
    }

    /// Whether servo `id` is dead at time `now_s`.
    pub fn is_dead(&self, id: u8, now_s: f64) -> bool {
        self.dead.iter().any(|&(d, at)| d == id && now_s >= at)
    }

    /// Whether the port is unplugged at time `now_s`.
    pub fn is_unplugged(&self, now_s: f64) -> bool {
        self.unplug
            .iter()
            .any(|&(at, dur)| now_s >= at && now_s < at + dur)
    }
}

impl fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts: Vec<String> = Vec::new();
        if self.drop > 0.0 {
            parts.push(format!("drop={}", self.drop));
        }
        if self.corrupt > 0.0 {
            parts.push(format!("corrupt={}", self.corrupt));
        }
        for (id, at) in &self.dead {
            parts.push(format!("dead={id}@{at}s"));
        }
        for (at, dur) in &self.unplug {
            parts.push(format!("unplug={at}s+{dur}s"));
        }
        if let Some((p, d)) = self.spike {
            parts.push(format!("spike={p}:{d}s"));
        }
        for (id, t) in &self.stall {
            parts.push(format!("stall={id}@{t}"));
        }
        parts.push(format!("seed={}", self.seed));
        write!(f, "{}", parts.join(","))
    }
}

/// A small deterministic generator (SplitMix64) for fault decisions.
#[derive(Debug, Clone)]
pub struct FaultRng(u64);

impl FaultRng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// A uniform number in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.next_f64() < p
    }

    /// A uniform integer in `0..n` (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_f64() * n as f64) as usize).min(n.saturating_sub(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_example_parses() {
        let f =
            FaultSpec::parse("drop=0.01,corrupt=0.001,dead=7,unplug=10s,spike=0.02:30ms").unwrap();
        assert_eq!(f.drop, 0.01);
        assert_eq!(f.corrupt, 0.001);
        assert_eq!(f.dead, vec![(7, 0.0)]);
        assert_eq!(f.unplug, vec![(10.0, 1.0)]);
        assert_eq!(f.spike, Some((0.02, 0.03)));
        assert!(f.is_unplugged(10.5) && !f.is_unplugged(11.0) && !f.is_unplugged(9.9));
        assert!(f.is_dead(7, 0.0) && !f.is_dead(6, 100.0));
    }

    #[test]
    fn times_ids_and_stalls_parse() {
        let f = FaultSpec::parse("dead=3@2.5s, unplug=500ms+250ms, stall=4@2300, seed=9").unwrap();
        assert_eq!(f.dead, vec![(3, 2.5)]);
        assert_eq!(f.unplug, vec![(0.5, 0.25)]);
        assert_eq!(f.stall, vec![(4, 2300)]);
        assert_eq!(f.seed, 9);
        assert!(FaultSpec::parse("").unwrap().is_empty());
        // Display round-trips.
        assert_eq!(FaultSpec::parse(&f.to_string()).unwrap(), f);
    }

    #[test]
    fn bad_items_are_named_in_the_error() {
        let e = FaultSpec::parse("drop=0.01,drop=2").unwrap_err();
        assert_eq!(e.item, "drop=2");
        assert!(e.to_string().contains("outside 0..=1"), "{e}");
        assert!(FaultSpec::parse("explode=1")
            .unwrap_err()
            .to_string()
            .contains("unknown fault `explode`"));
        assert!(FaultSpec::parse("dead=300")
            .unwrap_err()
            .reason
            .contains("above 252"));
        assert!(FaultSpec::parse("unplug=soon").is_err());
        assert!(FaultSpec::parse("spike=0.1").is_err());
        assert!(FaultSpec::parse("drop")
            .unwrap_err()
            .reason
            .contains("key=value"));
    }

    #[test]
    fn rng_is_deterministic_and_roughly_uniform() {
        let mut a = FaultRng::new(5);
        let mut b = FaultRng::new(5);
        let xs: Vec<f64> = (0..1000).map(|_| a.next_f64()).collect();
        assert!(xs
            .iter()
            .zip((0..1000).map(|_| b.next_f64()))
            .all(|(x, y)| *x == y));
        let mean = xs.iter().sum::<f64>() / 1000.0;
        assert!((mean - 0.5).abs() < 0.05);
    }
}
