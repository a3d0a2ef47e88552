//! Property tests of the Protocol 2.0 framing: stuffing round-trips, and the streaming
//! parser recovers every packet from any mix of packets, garbage and chunk boundaries.

use proptest::prelude::*;
use servo_protocol::packet::{encode_instruction, encode_status, PacketParser};
use servo_protocol::stuffing::{stuff, stuffed_len, unstuff_in_place};

/// Bytes biased toward the header pattern, so stuffing is exercised often.
fn tricky_bytes(max: usize) -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(
        prop_oneof![Just(0xFFu8), Just(0xFD), Just(0x00), any::<u8>()],
        0..max,
    )
}

proptest! {
    #[test]
    fn stuffing_roundtrips_and_never_leaves_a_header(data in tricky_bytes(200)) {
        let mut out = vec![0u8; data.len() * 2 + 4];
        let n = stuff(&data, &mut out).unwrap();
        prop_assert_eq!(n, stuffed_len(&data));
        let stuffed = &out[..n];
        prop_assert!(!stuffed.windows(4).any(|w| w == [0xFF, 0xFF, 0xFD, 0x00]));
        let mut back = stuffed.to_vec();
        let m = unstuff_in_place(&mut back);
        prop_assert_eq!(&back[..m], &data[..]);
    }

    #[test]
    fn parser_recovers_packets_between_garbage_in_any_chunking(
        packets in prop::collection::vec((0u8..=252, tricky_bytes(40), any::<bool>()), 1..6),
        garbage in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..12), 6),
        chunk in 1usize..40,
    ) {
        let mut stream = Vec::new();
        let mut frames = Vec::new();
        for (i, (id, params, status)) in packets.iter().enumerate() {
            // Garbage that cannot complete a header with what follows.
            let g: Vec<u8> = garbage[i].iter().map(|b| b & 0x7F).collect();
            stream.extend_from_slice(&g);
            let mut v: heapless::Vec<u8, 256> = heapless::Vec::new();
            if *status {
                encode_status(*id, 0, params, &mut v).unwrap();
            } else {
                encode_instruction(*id, 0x03, params, &mut v).unwrap();
            }
            stream.extend_from_slice(&v);
            frames.push((*id, params.clone(), *status));
        }
        let mut parser = PacketParser::<512>::new();
        let mut got = Vec::new();
        for c in stream.chunks(chunk) {
            let mut rest = c;
            while !rest.is_empty() {
                let n = parser.push(rest);
                rest = &rest[n..];
                while let Some(p) = parser.next_packet() {
                    let p = p.unwrap();
                    got.push((p.id, p.data().to_vec(), p.is_status()));
                }
            }
        }
        prop_assert_eq!(got, frames);
    }

    #[test]
    fn any_single_bit_flip_is_caught(params in tricky_bytes(30), bit in 0usize..8, at in 7usize..40) {
        let mut v: heapless::Vec<u8, 128> = heapless::Vec::new();
        encode_instruction(1, 0x03, &params, &mut v).unwrap();
        let i = at.min(v.len() - 1);
        let mut bad = v.to_vec();
        bad[i] ^= 1 << bit;
        let mut parser = PacketParser::<256>::new();
        parser.push(&bad);
        // The flipped frame is reported, never delivered.
        let mut errors = 0;
        while let Some(r) = parser.next_packet() {
            prop_assert!(r.is_err(), "a corrupted frame came out as {:?}", r);
            errors += 1;
        }
        prop_assert!(errors >= 1);
    }
}
