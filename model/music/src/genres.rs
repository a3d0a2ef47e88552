//! The 16 dance genres (FineDance's list) and lenient name matching.
//!
//! The generator conditions on a genre id; this table fixes id ↔ name for the whole
//! project. Real FineDance label files spell genres in several ways ("Hiphop", "Hip-hop",
//! "HipHop", "Classic" for Chinese classical, "Kpop"/"K-pop"), so [`genre_id`] compares
//! names with case, spaces, `-` and `_` ignored and accepts a few documented aliases.

/// The 16 genre names; the index of a name is its genre id.
pub const GENRES: [&str; 16] = [
    "Popping",
    "Locking",
    "Hip-hop",
    "Jazz",
    "Breaking",
    "House",
    "Krump",
    "Urban",
    "Street Jazz",
    "Chinese classical",
    "Dai",
    "Korean",
    "Choreography",
    "Kpop",
    "Uighur",
    "Miao",
];

/// Extra spellings seen in label files, mapped to a genre id.
const ALIASES: [(&str, u8); 9] = [
    ("classic", 9),
    ("classical", 9),
    ("chineseclassic", 9),
    ("breakdance", 4),
    ("bboy", 4),
    ("korea", 11),
    ("koreandance", 11),
    ("uyghur", 14),
    ("streetjazzdance", 8),
];

fn squash(name: &str) -> String {
    name.chars()
        .filter(|c| !matches!(c, ' ' | '-' | '_'))
        .flat_map(char::to_lowercase)
        .collect()
}

/// The genre id of a name (case, spaces, `-`, `_` ignored; a few aliases accepted), or
/// `None` when the name is none of the 16. A decimal id ("0".."15") is accepted too.
pub fn genre_id(name: &str) -> Option<u8> {
    let key = squash(name);
    if let Ok(id) = key.parse::<u8>() {
        return (usize::from(id) < GENRES.len()).then_some(id);
    }
    if let Some(i) = GENRES.iter().position(|g| squash(g) == key) {
        // A position in a 16-entry table always fits a u8.
        return Some(i as u8);
    }
    ALIASES.iter().find(|(a, _)| *a == key).map(|&(_, id)| id)
}

/// The name of a genre id, or `None` when the id is out of range.
pub fn genre_name(id: u8) -> Option<&'static str> {
    GENRES.get(usize::from(id)).copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_round_trips_and_spellings_match() {
        for (i, g) in GENRES.iter().enumerate() {
            assert_eq!(genre_id(g), Some(i as u8));
        }
        assert_eq!(genre_id("HipHop"), Some(2));
        assert_eq!(genre_id("street_jazz"), Some(8));
        assert_eq!(genre_id("K-pop"), Some(13));
        assert_eq!(genre_id("Classic"), Some(9));
        assert_eq!(genre_id("15"), Some(15));
        assert_eq!(genre_id("16"), None);
        assert_eq!(genre_id("Tango"), None);
    }
}
