//! Instruction and status packets: allocation-free encoding into a `heapless::Vec`, decoding
//! of a complete frame, and a streaming [`PacketParser`] that resynchronises on garbage.

use super::crc;
use super::stuffing::{unstuff_in_place, BufferFull, Stuffer};
use super::{instruction, HEADER};
use heapless::Vec;

/// Bytes before the instruction field: header (4), id (1), length (2).
pub const PREFIX_LEN: usize = 7;

/// Why a packet could not be encoded or decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The output buffer is too small for the (stuffed) packet.
    BufferTooSmall,
    /// The frame does not start with `FF FF FD 00`.
    BadHeader,
    /// The length field is impossible (below 3, or beyond the buffer).
    BadLength {
        /// The length field as received.
        length: u16,
    },
    /// The CRC at the end of the frame does not match its contents.
    Crc {
        /// Packet id from the (possibly corrupted) header.
        id: u8,
        /// CRC carried by the frame.
        received: u16,
        /// CRC computed over the frame.
        computed: u16,
    },
    /// The frame ends before its length field says it should.
    Truncated,
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FrameError::BufferTooSmall => write!(f, "packet does not fit its buffer"),
            FrameError::BadHeader => write!(f, "packet does not start with FF FF FD 00"),
            FrameError::BadLength { length } => write!(f, "impossible packet length {length}"),
            FrameError::Crc {
                id,
                received,
                computed,
            } => write!(
                f,
                "CRC mismatch in packet for id {id}: received {received:04X}, computed {computed:04X}"
            ),
            FrameError::Truncated => write!(f, "packet is truncated"),
        }
    }
}

/// Encodes a packet `id | instruction | body` with stuffing and CRC into `out` (cleared
/// first). `body` is the parameters of an instruction packet, or `error + parameters` of a
/// status packet.
pub fn encode<const N: usize>(
    id: u8,
    instr: u8,
    body: &[&[u8]],
    out: &mut Vec<u8, N>,
) -> Result<(), FrameError> {
    out.clear();
    out.extend_from_slice(&HEADER)
        .map_err(|_| FrameError::BufferTooSmall)?;
    out.extend_from_slice(&[id, 0, 0])
        .map_err(|_| FrameError::BufferTooSmall)?;
    let mut stuffer = Stuffer::new();
    let mut stuffed = 0usize;
    for &b in core::iter::once(&instr).chain(body.iter().flat_map(|part| part.iter())) {
        stuffed += stuffer
            .push(b, |x| out.push(x).map_err(|_| BufferFull))
            .map_err(|_| FrameError::BufferTooSmall)?;
    }
    let length = u16::try_from(stuffed + 2).map_err(|_| FrameError::BufferTooSmall)?;
    out[5..7].copy_from_slice(&length.to_le_bytes());
    let c = crc::crc16(out);
    out.extend_from_slice(&c.to_le_bytes())
        .map_err(|_| FrameError::BufferTooSmall)?;
    Ok(())
}

/// Encodes an instruction packet.
pub fn encode_instruction<const N: usize>(
    id: u8,
    instr: u8,
    params: &[u8],
    out: &mut Vec<u8, N>,
) -> Result<(), FrameError> {
    encode(id, instr, &[params], out)
}

/// Encodes a status packet with the given error field and parameters.
pub fn encode_status<const N: usize>(
    id: u8,
    error: u8,
    params: &[u8],
    out: &mut Vec<u8, N>,
) -> Result<(), FrameError> {
    encode(id, instruction::STATUS, &[&[error], params], out)
}

/// A decoded packet (stuffing removed). For a status packet, `params[0]` is the error field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet<const N: usize> {
    /// Packet id (servo id, or [`super::BROADCAST_ID`]).
    pub id: u8,
    /// Instruction code ([`instruction::STATUS`] for a status packet).
    pub instruction: u8,
    /// Parameters after the instruction field, unstuffed.
    pub params: Vec<u8, N>,
}

impl<const N: usize> Packet<N> {
    /// Whether this is a status packet.
    pub fn is_status(&self) -> bool {
        self.instruction == instruction::STATUS
    }

    /// The error field of a status packet (0 when absent).
    pub fn error(&self) -> u8 {
        if self.is_status() {
            self.params.first().copied().unwrap_or(0)
        } else {
            0
        }
    }

    /// The data of a status packet (parameters after the error field), or all parameters of
    /// an instruction packet.
    pub fn data(&self) -> &[u8] {
        if self.is_status() && !self.params.is_empty() {
            &self.params[1..]
        } else {
            &self.params
        }
    }
}

/// Decodes one complete frame (exactly one packet, no leading garbage).
pub fn decode<const N: usize>(frame: &[u8]) -> Result<Packet<N>, FrameError> {
    if frame.len() < PREFIX_LEN || frame[..4] != HEADER {
        return Err(FrameError::BadHeader);
    }
    let length = u16::from_le_bytes([frame[5], frame[6]]);
    if length < 3 {
        return Err(FrameError::BadLength { length });
    }
    let total = PREFIX_LEN + length as usize;
    if frame.len() < total {
        return Err(FrameError::Truncated);
    }
    let frame = &frame[..total];
    let received = u16::from_le_bytes([frame[total - 2], frame[total - 1]]);
    let computed = crc::crc16(&frame[..total - 2]);
    if received != computed {
        return Err(FrameError::Crc {
            id: frame[4],
            received,
            computed,
        });
    }
    let mut params: Vec<u8, N> = Vec::new();
    params
        .extend_from_slice(&frame[PREFIX_LEN + 1..total - 2])
        .map_err(|_| FrameError::BufferTooSmall)?;
    let n = unstuff_in_place(&mut params);
    params.truncate(n);
    Ok(Packet {
        id: frame[4],
        instruction: frame[PREFIX_LEN],
        params,
    })
}

/// Position of the first `FF FF FD 00` in `buf`, or of a trailing partial header, so that
/// everything before it is garbage.
fn header_start(buf: &[u8]) -> usize {
    let mut i = 0;
    while i < buf.len() {
        let rest = &buf[i..];
        let n = rest.len().min(4);
        if rest[..n] == HEADER[..n] {
            return i;
        }
        i += 1;
    }
    buf.len()
}

/// A streaming parser: bytes in, packets out. Garbage before a header is skipped; a frame
/// with a bad CRC or length is reported and the parser resynchronises one byte later.
#[derive(Debug, Default)]
pub struct PacketParser<const N: usize> {
    buf: Vec<u8, N>,
    garbage: u64,
}

impl<const N: usize> PacketParser<N> {
    /// An empty parser.
    pub fn new() -> Self {
        Self {
            buf: Vec::new(),
            garbage: 0,
        }
    }

    /// Appends as many of `bytes` as fit and returns how many were taken; call
    /// [`Self::next_packet`] until it yields `None`, then push the rest.
    pub fn push(&mut self, bytes: &[u8]) -> usize {
        let room = N - self.buf.len();
        let n = room.min(bytes.len());
        // Cannot fail: n fits the remaining capacity.
        let _ = self.buf.extend_from_slice(&bytes[..n]);
        n
    }

    /// Bytes skipped as garbage so far.
    pub fn garbage_bytes(&self) -> u64 {
        self.garbage
    }

    /// Bytes waiting for the rest of their packet.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Drops everything buffered.
    pub fn clear(&mut self) {
        self.buf.clear();
    }

    fn consume(&mut self, n: usize) {
        let n = n.min(self.buf.len());
        self.buf.copy_within(n.., 0);
        let keep = self.buf.len() - n;
        self.buf.truncate(keep);
    }

    /// The next complete packet, an error for a broken frame (already skipped), or `None`
    /// when more bytes are needed.
    pub fn next_packet(&mut self) -> Option<Result<Packet<N>, FrameError>> {
        loop {
            let start = header_start(&self.buf);
            if start > 0 {
                self.garbage += start as u64;
                self.consume(start);
            }
            if self.buf.len() < PREFIX_LEN {
                return None;
            }
            let length = u16::from_le_bytes([self.buf[5], self.buf[6]]);
            let total = PREFIX_LEN + length as usize;
            if length < 3 || total > N {
                self.garbage += 1;
                self.consume(1);
                return Some(Err(FrameError::BadLength { length }));
            }
            if self.buf.len() < total {
                return None;
            }
            let result = decode::<N>(&self.buf[..total]);
            match result {
                Ok(packet) => {
                    self.consume(total);
                    return Some(Ok(packet));
                }
                Err(FrameError::BadHeader) => {
                    // Cannot happen after header_start, but never loop forever on it.
                    self.consume(1);
                    continue;
                }
                Err(e) => {
                    self.garbage += 1;
                    self.consume(1);
                    return Some(Err(e));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{instruction as ins, BROADCAST_ID};

    type V = Vec<u8, 256>;

    fn enc(id: u8, instr: u8, params: &[u8]) -> V {
        let mut v = V::new();
        encode_instruction(id, instr, params, &mut v).unwrap();
        v
    }

    #[test]
    fn ping_instruction_matches_the_manual() {
        assert_eq!(
            &enc(1, ins::PING, &[])[..],
            &[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E]
        );
    }

    #[test]
    fn broadcast_ping_matches_the_manual() {
        assert_eq!(
            &enc(BROADCAST_ID, ins::PING, &[])[..],
            &[0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x03, 0x00, 0x01, 0x31, 0x42]
        );
    }

    #[test]
    fn ping_status_matches_the_manual() {
        // Model 1030 (0x0406), firmware 38 (0x26).
        let mut v = V::new();
        encode_status(1, 0, &[0x06, 0x04, 0x26], &mut v).unwrap();
        let expected = [
            0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0x06, 0x04, 0x26, 0x65, 0x5D,
        ];
        assert_eq!(&v[..], &expected);
        let p = decode::<64>(&expected).unwrap();
        assert!(p.is_status());
        assert_eq!((p.id, p.error(), p.data()), (1, 0, &[0x06, 0x04, 0x26][..]));
    }

    #[test]
    fn read_and_its_status_match_the_manual() {
        // Read Present Position (132, 4 bytes) from id 1.
        assert_eq!(
            &enc(1, ins::READ, &[0x84, 0x00, 0x04, 0x00])[..],
            &[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00, 0x1D, 0x15]
        );
        let mut v = V::new();
        encode_status(1, 0, &166u32.to_le_bytes(), &mut v).unwrap();
        assert_eq!(
            &v[..],
            &[
                0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00, 0x55, 0x00, 0xA6, 0x00, 0x00, 0x00, 0x8C,
                0xC0
            ]
        );
    }

    #[test]
    fn write_goal_position_matches_the_manual() {
        assert_eq!(
            &enc(1, ins::WRITE, &[0x74, 0x00, 0x00, 0x02, 0x00, 0x00])[..],
            &[
                0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x09, 0x00, 0x03, 0x74, 0x00, 0x00, 0x02, 0x00, 0x00,
                0xCA, 0x89
            ]
        );
    }

    #[test]
    fn sync_read_and_sync_write_match_the_manual() {
        assert_eq!(
            &enc(
                BROADCAST_ID,
                ins::SYNC_READ,
                &[0x84, 0x00, 0x04, 0x00, 0x01, 0x02]
            )[..],
            &[
                0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x09, 0x00, 0x82, 0x84, 0x00, 0x04, 0x00, 0x01, 0x02,
                0xCE, 0xFA
            ]
        );
        // id 1 → 150, id 2 → 170 at Goal Position (116).
        let params = [
            0x74, 0x00, 0x04, 0x00, 0x01, 0x96, 0x00, 0x00, 0x00, 0x02, 0xAA, 0x00, 0x00, 0x00,
        ];
        assert_eq!(
            &enc(BROADCAST_ID, ins::SYNC_WRITE, &params)[..],
            &[
                0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x11, 0x00, 0x83, 0x74, 0x00, 0x04, 0x00, 0x01, 0x96,
                0x00, 0x00, 0x00, 0x02, 0xAA, 0x00, 0x00, 0x00, 0x82, 0x87
            ]
        );
    }

    #[test]
    fn reboot_matches_the_manual() {
        assert_eq!(
            &enc(1, ins::REBOOT, &[])[..],
            &[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x08, 0x2F, 0x4E]
        );
    }

    #[test]
    fn stuffed_packet_roundtrips_and_counts_stuffed_length() {
        // A write whose data contains the header pattern.
        let params = [0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x00];
        let v = enc(3, ins::WRITE, &params);
        // length = instruction + 6 params + 1 stuffing byte + CRC.
        assert_eq!(u16::from_le_bytes([v[5], v[6]]), 10);
        assert_eq!(&v[8..15], &[0x74, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x00]);
        let p = decode::<64>(&v).unwrap();
        assert_eq!(&p.params[..], &params);
    }

    #[test]
    fn encode_reports_a_too_small_buffer() {
        let mut v: Vec<u8, 12> = Vec::new();
        assert_eq!(
            encode_instruction(1, ins::WRITE, &[0; 8], &mut v),
            Err(FrameError::BufferTooSmall)
        );
    }

    #[test]
    fn parser_skips_garbage_and_splits_back_to_back_packets() {
        let a = enc(1, ins::PING, &[]);
        let b = enc(2, ins::READ, &[0x84, 0x00, 0x04, 0x00]);
        let mut stream = std::vec::Vec::new();
        stream.extend_from_slice(&[0x00, 0xFF, 0x12, 0xFF, 0xFF]);
        stream.extend_from_slice(&a);
        stream.extend_from_slice(&b);
        let mut p = PacketParser::<128>::new();
        let mut got = std::vec::Vec::new();
        // Feed one byte at a time: packets must come out whole.
        for byte in stream {
            assert_eq!(p.push(&[byte]), 1);
            while let Some(r) = p.next_packet() {
                got.push(r.unwrap());
            }
        }
        assert_eq!(got.len(), 2);
        assert_eq!((got[0].id, got[0].instruction), (1, ins::PING));
        assert_eq!(
            (got[1].id, &got[1].params[..]),
            (2, &[0x84, 0x00, 0x04, 0x00][..])
        );
        assert_eq!(p.garbage_bytes(), 5);
    }

    #[test]
    fn parser_reports_a_corrupt_packet_and_recovers_the_next() {
        let mut a = enc(1, ins::READ, &[0x84, 0x00, 0x04, 0x00]);
        a[9] ^= 0x40; // corrupt a parameter
        let b = enc(2, ins::PING, &[]);
        let mut p = PacketParser::<128>::new();
        p.push(&a);
        p.push(&b);
        assert!(matches!(
            p.next_packet(),
            Some(Err(FrameError::Crc { id: 1, .. }))
        ));
        let next = p.next_packet().unwrap().unwrap();
        assert_eq!(next.id, 2);
        assert!(p.next_packet().is_none());
    }

    #[test]
    fn parser_rejects_an_impossible_length() {
        let mut p = PacketParser::<64>::new();
        p.push(&[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0xFF, 0x7F, 0x01]);
        assert!(matches!(
            p.next_packet(),
            Some(Err(FrameError::BadLength { .. }))
        ));
        assert!(p.next_packet().is_none());
    }
}
