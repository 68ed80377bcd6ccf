//! Signal bit fields: where a signal's bits sit in a CAN payload, and
//! reading them. Pure arithmetic on byte arrays.
//!
//! Bit numbering follows the DBC convention (Vector's "DBC File Format
//! Documentation", section 8.1 `SG_` start bit): bit `n` is bit `n % 8` of
//! byte `n / 8`, with bit 0 the least significant. A little-endian (Intel,
//! `@1`) signal starts at its least significant bit and runs towards higher
//! bit numbers across bytes; a big-endian (Motorola, `@0`) signal's start bit
//! is its most significant bit and it runs towards bit 0 of the same byte,
//! then on into bit 7 of the next byte. This module must not know about
//! messages, DBC files or scaling.

use crate::rig::ByteOrder;

/// Payload bytes a frame can have (CAN FD).
pub const MAX_PAYLOAD: usize = 64;
/// Bytes of the padded window that bit reads index into, so that a 16-byte
/// load at any signal's first byte stays in bounds.
pub const WINDOW: usize = MAX_PAYLOAD + 16;

/// A checked signal position: precomputed first byte, shift and mask, so a
/// read is one 16-byte load, one shift and one mask.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BitField {
    pub start_bit: u16,
    pub length: u16,
    pub byte_order: ByteOrder,
    /// Byte index of the lowest-addressed byte the signal touches.
    first_byte: u8,
    /// One past the highest-addressed byte the signal touches.
    end_byte: u8,
    /// Right shift of the 16-byte window (little-endian load for Intel,
    /// big-endian load for Motorola) that puts the signal's LSB at bit 0.
    shift: u8,
    mask: u64,
}

/// Why a bit field cannot exist.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BitFieldError {
    #[error("length {length} is not in 1..=64")]
    BadLength { length: u16 },
    #[error("bits {start_bit} (+{length}, {order}) reach past byte 64 of a CAN FD payload")]
    PastPayload {
        start_bit: u16,
        length: u16,
        order: &'static str,
    },
}

impl BitField {
    pub fn new(start_bit: u16, length: u16, byte_order: ByteOrder) -> Result<Self, BitFieldError> {
        if !(1..=64).contains(&length) {
            return Err(BitFieldError::BadLength { length });
        }
        let past = BitFieldError::PastPayload {
            start_bit,
            length,
            order: match byte_order {
                ByteOrder::LittleEndian => "little-endian",
                ByteOrder::BigEndian => "big-endian",
            },
        };
        let (start, len) = (usize::from(start_bit), usize::from(length));
        let (first, last, shift) = match byte_order {
            ByteOrder::LittleEndian => {
                let last_bit = start + len - 1;
                (start / 8, last_bit / 8, start % 8)
            }
            ByteOrder::BigEndian => {
                // Linear numbering: bit 0 is the MSB of byte 0, so a
                // Motorola signal is a contiguous run msb..=lsb.
                let msb = (start / 8) * 8 + (7 - start % 8);
                let lsb = msb + len - 1;
                let first = msb / 8;
                // In a big-endian u128 of the 16 bytes from `first`, linear
                // bit k (relative to the window) sits at bit 127 - k.
                (first, lsb / 8, 127 - (lsb - first * 8))
            }
        };
        if last >= MAX_PAYLOAD {
            return Err(past);
        }
        Ok(BitField {
            start_bit,
            length,
            byte_order,
            first_byte: first as u8,
            end_byte: (last + 1) as u8,
            shift: shift as u8,
            mask: if length == 64 {
                u64::MAX
            } else {
                (1u64 << length) - 1
            },
        })
    }

    /// Payload bytes a frame needs for this signal to be present.
    pub fn bytes_needed(&self) -> usize {
        usize::from(self.end_byte)
    }

    /// The signal's raw bits, unsigned, from a padded payload window
    /// (payload in `window[..64]`, zeros after).
    #[inline]
    pub fn raw(&self, window: &[u8; WINDOW]) -> u64 {
        let first = usize::from(self.first_byte);
        let mut bytes = [0u8; 16];
        bytes.copy_from_slice(&window[first..first + 16]);
        let w = match self.byte_order {
            ByteOrder::LittleEndian => u128::from_le_bytes(bytes),
            ByteOrder::BigEndian => u128::from_be_bytes(bytes),
        };
        (w >> self.shift) as u64 & self.mask
    }

    /// The raw bits as a two's complement number of `length` bits.
    #[inline]
    pub fn signed(&self, window: &[u8; WINDOW]) -> i64 {
        let unused = 64 - u32::from(self.length);
        ((self.raw(window) << unused) as i64) >> unused
    }
}

/// A payload copied into a zero-padded window for [`BitField::raw`].
#[inline]
pub fn window(payload: &[u8]) -> [u8; WINDOW] {
    let mut w = [0u8; WINDOW];
    let n = payload.len().min(MAX_PAYLOAD);
    w[..n].copy_from_slice(&payload[..n]);
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use ByteOrder::{BigEndian as BE, LittleEndian as LE};

    fn raw(start: u16, len: u16, order: ByteOrder, payload: &[u8]) -> u64 {
        BitField::new(start, len, order)
            .unwrap()
            .raw(&window(payload))
    }

    fn signed(start: u16, len: u16, order: ByteOrder, payload: &[u8]) -> i64 {
        BitField::new(start, len, order)
            .unwrap()
            .signed(&window(payload))
    }

    #[test]
    fn little_endian_by_hand() {
        // 0x1234 stored Intel: low byte first.
        assert_eq!(raw(0, 16, LE, &[0x34, 0x12]), 0x1234);
        // Bits 4..=11 of 0xCDAB (bytes AB CD): 0xDA.
        assert_eq!(raw(4, 8, LE, &[0xAB, 0xCD]), 0xDA);
        // A 3-bit field straddling bytes 0 and 1: bits 6, 7, 8 = 1, 0, 1.
        assert_eq!(raw(6, 3, LE, &[0b0100_0000, 0b0000_0001]), 0b101);
    }

    #[test]
    fn big_endian_by_hand() {
        // Motorola start bit 7 is the MSB of byte 0: 0x1234 reads as written.
        assert_eq!(raw(7, 16, BE, &[0x12, 0x34]), 0x1234);
        // Start bit 3, 12 bits: low nibble of byte 0, then all of byte 1.
        assert_eq!(raw(3, 12, BE, &[0xFA, 0xBC]), 0xABC);
        // Start bit 23 (MSB of byte 2), 16 bits: bytes 2 and 3.
        assert_eq!(raw(23, 16, BE, &[0, 0, 0xBE, 0xEF]), 0xBEEF);
        // 4 bits from bit 5: bits 5..=2 of byte 0 (0b0011_1100 -> 0b1111).
        assert_eq!(raw(5, 4, BE, &[0b0011_1100]), 0b1111);
    }

    #[test]
    fn signed_two_complement() {
        assert_eq!(signed(0, 12, LE, &[0xFF, 0x0F]), -1);
        assert_eq!(signed(0, 12, LE, &[0x00, 0x08]), -2048);
        assert_eq!(signed(0, 12, LE, &[0xFF, 0x07]), 2047);
        assert_eq!(signed(7, 16, BE, &[0xFF, 0xFE]), -2);
        assert_eq!(signed(7, 8, BE, &[0x80]), -128);
    }

    #[test]
    fn one_bit() {
        assert_eq!(raw(13, 1, LE, &[0, 0x20]), 1);
        assert_eq!(raw(13, 1, LE, &[0xFF, 0xDF]), 0);
        assert_eq!(raw(13, 1, BE, &[0, 0x20]), 1);
        // A signed 1-bit field is 0 or -1.
        assert_eq!(signed(0, 1, LE, &[1]), -1);
    }

    #[test]
    fn sixty_four_bits() {
        let p = [1, 2, 3, 4, 5, 6, 7, 8];
        assert_eq!(raw(0, 64, LE, &p), 0x0807_0605_0403_0201);
        assert_eq!(raw(7, 64, BE, &p), 0x0102_0304_0506_0708);
        assert_eq!(signed(0, 64, LE, &[0xFF; 8]), -1);
        // Motorola from bit 3: spans 9 bytes. Byte 0 bit 0 (linear bit 7,
        // the signal's 4th bit from the top) is value bit 60; byte 8 bit 4
        // (linear bit 67) is the LSB.
        let mut q = [0u8; 9];
        q[0] = 0x01;
        q[8] = 0x10;
        assert_eq!(raw(3, 64, BE, &q), (1 << 60) | 1);
        // At the very end of an FD payload.
        let mut fd = [0u8; 64];
        fd[56..].copy_from_slice(&p);
        assert_eq!(raw(448, 64, LE, &fd), 0x0807_0605_0403_0201);
        assert_eq!(raw(455, 64, BE, &fd), 0x0102_0304_0506_0708);
    }

    #[test]
    fn bounds_and_lengths_are_checked() {
        assert!(BitField::new(0, 0, LE).is_err());
        assert!(BitField::new(0, 65, LE).is_err());
        assert!(BitField::new(449, 64, LE).is_err());
        assert!(BitField::new(511, 1, LE).is_ok());
        // Motorola 64 bits from bit 0 runs into bytes 1..=8.
        assert_eq!(BitField::new(0, 64, BE).unwrap().bytes_needed(), 9);
        assert!(BitField::new(448, 64, BE).is_err());
        assert_eq!(BitField::new(7, 16, BE).unwrap().bytes_needed(), 2);
        assert_eq!(BitField::new(8, 16, LE).unwrap().bytes_needed(), 3);
    }
}
