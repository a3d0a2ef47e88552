//! The Protocol 2.0 CRC: CRC-16/BUYPASS (polynomial 0x8005, not reflected, initial value 0,
//! no final xor), computed with the same 256-entry table as the ROBOTIS SDK's `updateCRC`.

/// The ROBOTIS CRC table, built at compile time from the polynomial.
pub const CRC_TABLE: [u16; 256] = build_table();

const fn build_table() -> [u16; 256] {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x8005
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

/// Continues a CRC over `bytes` (start with `crc = 0`).
pub fn update(mut crc: u16, bytes: &[u8]) -> u16 {
    for &b in bytes {
        let index = ((crc >> 8) ^ u16::from(b)) & 0xFF;
        crc = (crc << 8) ^ CRC_TABLE[index as usize];
    }
    crc
}

/// The CRC of a whole packet prefix (header through last parameter).
pub fn crc16(bytes: &[u8]) -> u16 {
    update(0, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_matches_the_robotis_sdk_table() {
        // First and last entries of the table printed in the ROBOTIS SDK / e-manual.
        assert_eq!(
            &CRC_TABLE[..8],
            &[0x0000, 0x8005, 0x800F, 0x000A, 0x801B, 0x001E, 0x0014, 0x8011]
        );
        assert_eq!(
            &CRC_TABLE[248..],
            &[0x8213, 0x0216, 0x021C, 0x8219, 0x0208, 0x820D, 0x8207, 0x0202]
        );
    }

    #[test]
    fn crc_of_the_documented_ping_is_4e19() {
        // e-manual ping example: FF FF FD 00 01 03 00 01 | CRC 19 4E.
        assert_eq!(
            crc16(&[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01]),
            0x4E19
        );
    }

    #[test]
    fn crc_can_be_continued_across_chunks() {
        let data = [
            0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00,
        ];
        assert_eq!(update(update(0, &data[..5]), &data[5..]), crc16(&data));
        assert_eq!(crc16(&data), 0x151D);
    }
}
