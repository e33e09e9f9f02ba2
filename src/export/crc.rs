//! The checksum of a plan image: CRC-32 (ISO-HDLC, zlib's `crc32`).

/// CRC-32 (ISO-HDLC, zlib's `crc32`) of `bytes`, bit by bit: a plan image is a few kilobytes,
/// read once.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            let mask = (crc & 1).wrapping_neg();
            crc = (crc >> 1) ^ (0xEDB8_8320 & mask);
        }
    }
    !crc
}
