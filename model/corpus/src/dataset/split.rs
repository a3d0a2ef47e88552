//! Deterministic train / validation / test split by clip name.
//!
//! A clip's split depends on its name only: the 64-bit FNV-1a hash of the name's UTF-8
//! bytes, modulo 100, puts buckets 0–89 in train, 90–94 in validation and 95–99 in test
//! (90 / 5 / 5 %). The same clip lands in the same split on every machine, whatever else
//! the folder holds, so adding clips never moves old ones between splits.

/// Which part of a dataset a clip belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Split {
    /// Training clips (≈ 90 %).
    Train,
    /// Validation clips (≈ 5 %).
    Val,
    /// Test clips (≈ 5 %).
    Test,
}

/// 64-bit FNV-1a hash.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl Split {
    /// All three splits.
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];

    /// The split of a clip name.
    pub fn of(name: &str) -> Split {
        match fnv1a64(name.as_bytes()) % 100 {
            0..=89 => Split::Train,
            90..=94 => Split::Val,
            _ => Split::Test,
        }
    }

    /// Lower-case name ("train", "val", "test").
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_matches_reference_vectors() {
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn split_shares_are_near_90_5_5() {
        let mut n = [0usize; 3];
        for i in 0..10_000 {
            let s = Split::of(&format!("clip_{i:05}"));
            n[Split::ALL.iter().position(|x| *x == s).unwrap_or(0)] += 1;
        }
        assert!((8800..=9200).contains(&n[0]), "{n:?}");
        assert!(
            (350..=650).contains(&n[1]) && (350..=650).contains(&n[2]),
            "{n:?}"
        );
    }
}
