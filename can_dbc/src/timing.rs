//! Frame transmission time on a Classic CAN bus, worst case.
//!
//! Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN) schedulability analysis:
//! Refuted, revisited and revised", Real-Time Systems 35 (2007), eq. (2): with `n` data
//! bytes a frame takes at most `g + 8n + 13 + floor((g + 8n - 1) / 4)` bit times, where
//! `g` = 34 bits (11-bit identifier) or 54 bits (29-bit) are the bits exposed to
//! stuffing, 13 the unstuffed tail (CRC delimiter, ACK, EOF) plus the 3-bit interframe space.

/// Worst-case bit times of one frame with `dlc` data bytes (dlc above 8 counts as 8),
/// including stuff bits and the interframe space.
pub const fn frame_bits_worst_case(extended: bool, dlc: u8) -> u32 {
    let n = if dlc > 8 { 8 } else { dlc as u32 };
    let g = if extended { 54 } else { 34 };
    g + 8 * n + 13 + (g + 8 * n - 1) / 4
}

/// Bit times of one frame with no stuff bits at all (the best case).
pub const fn frame_bits_best_case(extended: bool, dlc: u8) -> u32 {
    let n = if dlc > 8 { 8 } else { dlc as u32 };
    let g = if extended { 54 } else { 34 };
    g + 8 * n + 13
}

/// Worst-case transmission time in nanoseconds at `bitrate` bit/s (0 bit/s gives 0).
pub const fn frame_time_worst_case_ns(extended: bool, dlc: u8, bitrate: u32) -> u64 {
    if bitrate == 0 {
        return 0;
    }
    (frame_bits_worst_case(extended, dlc) as u64 * 1_000_000_000).div_ceil(bitrate as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        // Davis et al. 2007, Table 1: 8-byte standard frame 135 bits, 29-bit 160 bits.
        assert_eq!(frame_bits_worst_case(false, 8), 135);
        assert_eq!(frame_bits_worst_case(true, 8), 160);
        assert_eq!(frame_bits_worst_case(false, 0), 55);
        assert_eq!(frame_bits_best_case(false, 8), 111);
        // 135 bits at 500 kbit/s = 270 us.
        assert_eq!(frame_time_worst_case_ns(false, 8, 500_000), 270_000);
    }
}
