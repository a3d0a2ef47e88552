//! Byte stuffing: inside the instruction and parameters, every `FF FF FD` is followed by an
//! extra `FD`, so the header pattern `FF FF FD 00` can never appear mid-packet.

/// The sink refused a byte (its buffer is full).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BufferFull;

/// Tracks the last two bytes written so stuffing can be applied one byte at a time.
#[derive(Debug, Clone, Copy, Default)]
pub struct Stuffer {
    prev: [u8; 2],
}

impl Stuffer {
    /// A stuffer at the start of a packet body.
    pub fn new() -> Self {
        Self { prev: [0, 0] }
    }

    /// Emits `byte` through `emit`, plus the stuffing `FD` when it completes `FF FF FD`.
    /// Returns how many bytes were emitted (1 or 2), or [`BufferFull`] if `emit` refused one.
    pub fn push<F: FnMut(u8) -> Result<(), BufferFull>>(
        &mut self,
        byte: u8,
        mut emit: F,
    ) -> Result<usize, BufferFull> {
        emit(byte)?;
        let completes = self.prev == [0xFF, 0xFF] && byte == 0xFD;
        if completes {
            emit(0xFD)?;
            // After the stuffing byte the pattern restarts from scratch.
            self.prev = [0xFD, 0xFD];
            Ok(2)
        } else {
            self.prev = [self.prev[1], byte];
            Ok(1)
        }
    }
}

/// The stuffed length of `data`.
pub fn stuffed_len(data: &[u8]) -> usize {
    let mut s = Stuffer::new();
    data.iter()
        .map(|&b| s.push(b, |_| Ok(())).unwrap_or(1))
        .sum()
}

/// Writes the stuffed form of `data` into `out`; returns the length, or `None` if `out` is
/// too small.
pub fn stuff(data: &[u8], out: &mut [u8]) -> Option<usize> {
    let mut s = Stuffer::new();
    let mut n = 0;
    for &b in data {
        s.push(b, |x| {
            let slot = out.get_mut(n).ok_or(BufferFull)?;
            *slot = x;
            n += 1;
            Ok(())
        })
        .ok()?;
    }
    Some(n)
}

/// Removes stuffing in place (drops the `FD` after every `FF FF FD`); returns the new length.
pub fn unstuff_in_place(data: &mut [u8]) -> usize {
    let mut w = 0;
    let mut r = 0;
    while r < data.len() {
        let b = data[r];
        data[w] = b;
        w += 1;
        r += 1;
        if w >= 3 && data[w - 3..w] == [0xFF, 0xFF, 0xFD] && r < data.len() && data[r] == 0xFD {
            r += 1; // skip the stuffing byte
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_pattern_gets_an_extra_fd() {
        let mut out = [0u8; 16];
        let n = stuff(&[0x01, 0xFF, 0xFF, 0xFD, 0x02], &mut out).unwrap();
        assert_eq!(&out[..n], &[0x01, 0xFF, 0xFF, 0xFD, 0xFD, 0x02]);
        assert_eq!(stuffed_len(&[0x01, 0xFF, 0xFF, 0xFD, 0x02]), 6);
    }

    #[test]
    fn near_misses_are_left_alone() {
        let data = [0xFF, 0xFD, 0xFF, 0xFF, 0xFC, 0xFF, 0xFF];
        let mut out = [0u8; 16];
        let n = stuff(&data, &mut out).unwrap();
        assert_eq!(&out[..n], &data);
    }

    #[test]
    fn repeated_patterns_roundtrip() {
        let data = [0xFF, 0xFF, 0xFD, 0xFF, 0xFF, 0xFD, 0xFD, 0xFF, 0xFF, 0xFD];
        let mut out = [0u8; 32];
        let n = stuff(&data, &mut out).unwrap();
        assert_eq!(n, data.len() + 3);
        let m = unstuff_in_place(&mut out[..n]);
        assert_eq!(&out[..m], &data);
    }

    #[test]
    fn stuff_reports_a_too_small_buffer() {
        let mut out = [0u8; 4];
        assert_eq!(stuff(&[0xFF, 0xFF, 0xFD, 0x00], &mut out), None);
    }
}
