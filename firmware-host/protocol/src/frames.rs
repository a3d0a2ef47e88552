//! Hobby servo controller frames, encoded without heap allocation (`core` + `heapless`
//! only, so this module would compile for a microcontroller too).
//!
//! - Pololu Maestro, compact protocol (Maestro user's guide, "Serial Servo Commands"):
//!   Set Target `0x84, channel, target & 0x7F, (target >> 7) & 0x7F`, target in ¼ µs;
//!   Set Multiple Targets `0x9F, count, first channel, (lo, hi)…` for a block of
//!   consecutive channels (Mini Maestro 12/18/24 only).
//! - Lynxmotion SSC-32: ASCII command group `#<ch>P<µs>#<ch>P<µs>…T<ms>\r`.

use core::fmt::Write as _;
use heapless::{String, Vec};

/// Highest target the Maestro's 14-bit field can carry (¼ µs).
pub const MAESTRO_MAX_TARGET_QUS: u16 = 0x3FFF;
/// Highest Maestro channel number.
pub const MAESTRO_MAX_CHANNEL: u8 = 23;
/// Highest SSC-32 channel number.
pub const SSC32_MAX_CHANNEL: u8 = 31;

/// Why a frame could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameEncodeError {
    /// The output buffer is full.
    BufferTooSmall,
    /// A channel number the controller does not have.
    BadChannel(u8),
    /// A target the protocol cannot express.
    BadTarget(u16),
}

impl core::fmt::Display for FrameEncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FrameEncodeError::BufferTooSmall => write!(f, "frame does not fit its buffer"),
            FrameEncodeError::BadChannel(c) => write!(f, "no such channel {c}"),
            FrameEncodeError::BadTarget(t) => write!(f, "target {t} out of range"),
        }
    }
}

/// Microseconds to the Maestro's quarter-microsecond units (rounded, saturating).
pub fn us_to_quarter_us(us: f32) -> u16 {
    // `f32::round` is not in `core`: add ½ and truncate (the value is positive here).
    let q = us * 4.0 + 0.5;
    if q.is_nan() || q <= 0.0 {
        0
    } else if q >= f32::from(MAESTRO_MAX_TARGET_QUS) {
        MAESTRO_MAX_TARGET_QUS
    } else {
        q as u16
    }
}

fn push_all<const N: usize>(out: &mut Vec<u8, N>, bytes: &[u8]) -> Result<(), FrameEncodeError> {
    out.extend_from_slice(bytes)
        .map_err(|_| FrameEncodeError::BufferTooSmall)
}

fn check_maestro(channel: u8, target: u16) -> Result<(), FrameEncodeError> {
    if channel > MAESTRO_MAX_CHANNEL {
        return Err(FrameEncodeError::BadChannel(channel));
    }
    if target > MAESTRO_MAX_TARGET_QUS {
        return Err(FrameEncodeError::BadTarget(target));
    }
    Ok(())
}

/// Appends a compact-protocol Set Target (0x84) for one channel.
pub fn maestro_set_target<const N: usize>(
    channel: u8,
    target_qus: u16,
    out: &mut Vec<u8, N>,
) -> Result<(), FrameEncodeError> {
    check_maestro(channel, target_qus)?;
    push_all(
        out,
        &[
            0x84,
            channel,
            (target_qus & 0x7F) as u8,
            ((target_qus >> 7) & 0x7F) as u8,
        ],
    )
}

/// Appends a compact-protocol Set Multiple Targets (0x9F) for channels
/// `first_channel, first_channel + 1, …`.
pub fn maestro_set_multiple_targets<const N: usize>(
    first_channel: u8,
    targets_qus: &[u16],
    out: &mut Vec<u8, N>,
) -> Result<(), FrameEncodeError> {
    let count =
        u8::try_from(targets_qus.len()).map_err(|_| FrameEncodeError::BadChannel(u8::MAX))?;
    for (i, &t) in targets_qus.iter().enumerate() {
        check_maestro(first_channel.saturating_add(i as u8), t)?;
    }
    push_all(out, &[0x9F, count, first_channel])?;
    for &t in targets_qus {
        push_all(out, &[(t & 0x7F) as u8, ((t >> 7) & 0x7F) as u8])?;
    }
    Ok(())
}

/// Encodes targets for arbitrary `(channel, target)` pairs in as few commands as possible:
/// runs of consecutive channels become one 0x9F, lone channels a 0x84. `out` is cleared.
/// With `multi = false` every channel gets its own 0x84 (Micro Maestro 6 has no 0x9F).
pub fn maestro_targets<const N: usize>(
    targets: &[(u8, u16)],
    multi: bool,
    out: &mut Vec<u8, N>,
) -> Result<(), FrameEncodeError> {
    out.clear();
    let mut i = 0;
    while i < targets.len() {
        let mut j = i + 1;
        if multi {
            while j < targets.len() && targets[j].0 == targets[j - 1].0.wrapping_add(1) {
                j += 1;
            }
        }
        if j - i == 1 {
            maestro_set_target(targets[i].0, targets[i].1, out)?;
        } else {
            let mut run: Vec<u16, 24> = Vec::new();
            for &(_, t) in &targets[i..j] {
                run.push(t)
                    .map_err(|_| FrameEncodeError::BadChannel(targets[i].0))?;
            }
            maestro_set_multiple_targets(targets[i].0, &run, out)?;
        }
        i = j;
    }
    Ok(())
}

/// Encodes an SSC-32 command group `#<ch>P<µs>…[T<ms>]\r` into `out` (cleared first).
pub fn ssc32_group_move<const N: usize>(
    targets: &[(u8, u16)],
    time_ms: Option<u16>,
    out: &mut String<N>,
) -> Result<(), FrameEncodeError> {
    out.clear();
    for &(ch, us) in targets {
        if ch > SSC32_MAX_CHANNEL {
            return Err(FrameEncodeError::BadChannel(ch));
        }
        write!(out, "#{ch}P{us}").map_err(|_| FrameEncodeError::BufferTooSmall)?;
    }
    if let Some(t) = time_ms {
        write!(out, "T{t}").map_err(|_| FrameEncodeError::BufferTooSmall)?;
    }
    out.push('\r').map_err(|_| FrameEncodeError::BufferTooSmall)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maestro_set_target_matches_the_guide() {
        // Guide: servo 0 to 1500 µs = 6000 ¼µs → 0x84, 0x00, 0x70, 0x2E.
        let mut v: Vec<u8, 8> = Vec::new();
        maestro_set_target(0, us_to_quarter_us(1500.0), &mut v).unwrap();
        assert_eq!(&v[..], &[0x84, 0x00, 0x70, 0x2E]);
        // Guide: servo 2 to 1500 µs → 0x84, 0x02, 0x70, 0x2E.
        v.clear();
        maestro_set_target(2, 6000, &mut v).unwrap();
        assert_eq!(&v[..], &[0x84, 0x02, 0x70, 0x2E]);
    }

    #[test]
    fn maestro_set_multiple_targets_matches_the_guide() {
        // Guide: channel 3 to 0 (off), channel 4 to 6000 → 0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E.
        let mut v: Vec<u8, 16> = Vec::new();
        maestro_set_multiple_targets(3, &[0, 6000], &mut v).unwrap();
        assert_eq!(&v[..], &[0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E]);
        maestro_targets(&[(3, 0), (4, 6000)], true, &mut v).unwrap();
        assert_eq!(&v[..], &[0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E]);
    }

    #[test]
    fn maestro_targets_splits_runs_and_singles() {
        let mut v: Vec<u8, 64> = Vec::new();
        maestro_targets(&[(0, 4000), (1, 8000), (5, 6000)], true, &mut v).unwrap();
        assert_eq!(
            &v[..],
            &[0x9F, 2, 0, 0x20, 0x1F, 0x40, 0x3E, 0x84, 5, 0x70, 0x2E]
        );
        maestro_targets(&[(0, 4000), (1, 8000)], false, &mut v).unwrap();
        assert_eq!(&v[..], &[0x84, 0, 0x20, 0x1F, 0x84, 1, 0x40, 0x3E]);
    }

    #[test]
    fn maestro_rejects_bad_channels_and_targets() {
        let mut v: Vec<u8, 16> = Vec::new();
        assert_eq!(
            maestro_set_target(24, 6000, &mut v),
            Err(FrameEncodeError::BadChannel(24))
        );
        assert_eq!(
            maestro_set_target(0, 0x4000, &mut v),
            Err(FrameEncodeError::BadTarget(0x4000))
        );
        assert_eq!(us_to_quarter_us(-5.0), 0);
        assert_eq!(us_to_quarter_us(1e9), MAESTRO_MAX_TARGET_QUS);
    }

    #[test]
    fn ssc32_group_move_matches_the_manual() {
        // Manual: "#5 P1600 #10 P750 T2500 <cr>" (spaces are optional and ignored).
        let mut s: String<64> = String::new();
        ssc32_group_move(&[(5, 1600), (10, 750)], Some(2500), &mut s).unwrap();
        assert_eq!(s.as_str(), "#5P1600#10P750T2500\r");
        // Manual: "#3P1600T1000<cr>".
        ssc32_group_move(&[(3, 1600)], Some(1000), &mut s).unwrap();
        assert_eq!(s.as_bytes(), b"#3P1600T1000\r");
        ssc32_group_move(&[(0, 1500)], None, &mut s).unwrap();
        assert_eq!(s.as_str(), "#0P1500\r");
    }

    #[test]
    fn ssc32_rejects_channel_32_and_overflow() {
        let mut s: String<64> = String::new();
        assert_eq!(
            ssc32_group_move(&[(32, 1500)], None, &mut s),
            Err(FrameEncodeError::BadChannel(32))
        );
        let mut tiny: String<8> = String::new();
        assert_eq!(
            ssc32_group_move(&[(1, 1500), (2, 1500)], None, &mut tiny),
            Err(FrameEncodeError::BufferTooSmall)
        );
    }
}
