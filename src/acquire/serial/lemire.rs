//! `w * 10^q` to the nearest `f64`, for the exact 17- to 19-digit decimals
//! Clinger's fast path in [`number`](super::number) cannot take (most of the
//! shortest round-trip prints of sensor values: on the simulated
//! 13-channel rig's CSV, about half of all fields).
//!
//! It owns one function, [`to_f64`]: the Eisel-Lemire algorithm (D. Lemire,
//! "Number parsing at a gigabyte per second", Software: Practice and
//! Experience 51(8), 2021, section 5 "Fast algorithm" and section 6 "exact
//! numbers and ties"; the same algorithm `str::parse::<f64>` runs after it
//! has read the digits again). It rounds correctly or says it cannot
//! (`None`, near a halfway point), and the caller then asks `str::parse`.
//! Its table of 128-bit powers of five is computed once, here, from exact
//! big-integer arithmetic, rather than pasted in. Pure: no I/O, no clock.

use std::sync::OnceLock;

/// The decimal exponents the table covers (those of `f64`: below, every
/// mantissa rounds to 0; above, to infinity).
const SMALLEST_POWER_OF_TEN: i64 = -342;
const LARGEST_POWER_OF_TEN: i64 = 308;
/// `f64`: explicit mantissa bits, the biased exponent of infinity, the
/// minimum exponent (bias 1023), and the exponents where a product can be
/// exactly halfway between two floats (Lemire, section 6).
const MANTISSA_BITS: i32 = 52;
const INFINITE_POWER: i32 = 0x7FF;
const MINIMUM_EXPONENT: i32 = -1023;
const MIN_EXPONENT_ROUND_TO_EVEN: i64 = -4;
const MAX_EXPONENT_ROUND_TO_EVEN: i64 = 23;

/// `w * 10^q` rounded to nearest, ties to even, for an exact mantissa
/// `w` (every digit counted; at most 19 digits fit a `u64`). `None` when
/// the 128-bit product cannot decide the rounding: ask `str::parse`.
#[inline]
pub fn to_f64(w: u64, q: i64) -> Option<f64> {
    if w == 0 || q < SMALLEST_POWER_OF_TEN {
        return Some(0.0);
    }
    if q > LARGEST_POWER_OF_TEN {
        return Some(f64::INFINITY);
    }
    let lz = w.leading_zeros();
    let w = w << lz;
    let (lo, hi) = product(q, w);
    // The product's low bits are all ones: the truncated power of five may
    // have lost a carry, exactly only where 5^q needs more than 128 bits.
    if lo == u64::MAX && !(-27..=55).contains(&q) {
        return None;
    }
    let upper = (hi >> 63) as i32;
    let shift = upper + 64 - MANTISSA_BITS - 3;
    let mut mantissa = hi >> shift;
    let mut power2 = power(q as i32) + upper - lz as i32 - MINIMUM_EXPONENT;
    if power2 <= 0 {
        // Subnormal (or zero).
        if -power2 + 1 >= 64 {
            return Some(0.0);
        }
        mantissa >>= -power2 + 1;
        mantissa += mantissa & 1;
        mantissa >>= 1;
        let power2 = u64::from(mantissa >= 1 << MANTISSA_BITS);
        return Some(f64::from_bits(mantissa | power2 << MANTISSA_BITS));
    }
    // Exactly halfway: round to even rather than up.
    if lo <= 1
        && (MIN_EXPONENT_ROUND_TO_EVEN..=MAX_EXPONENT_ROUND_TO_EVEN).contains(&q)
        && mantissa & 3 == 1
        && mantissa << shift == hi
    {
        mantissa &= !1;
    }
    mantissa += mantissa & 1;
    mantissa >>= 1;
    if mantissa >= 2 << MANTISSA_BITS {
        mantissa = 1 << MANTISSA_BITS;
        power2 += 1;
    }
    mantissa &= !(1 << MANTISSA_BITS);
    if power2 >= INFINITE_POWER {
        return Some(f64::INFINITY);
    }
    Some(f64::from_bits(mantissa | (power2 as u64) << MANTISSA_BITS))
}

/// `floor(log2(10^q)) + 63`, exact over the table's range (Lemire, 5.2).
#[inline]
fn power(q: i32) -> i32 {
    (q.wrapping_mul(152_170 + 65536) >> 16) + 63
}

/// The high 128 bits of `w * 5^q` (`w` normalised), as (low, high): one
/// 64x64 multiplication, and a second only when the first leaves the
/// bits below the mantissa (plus three) all ones.
#[inline]
fn product(q: i64, w: u64) -> (u64, u64) {
    const MASK: u64 = u64::MAX >> (MANTISSA_BITS + 3);
    let (hi5, lo5) = powers_of_five()[(q - SMALLEST_POWER_OF_TEN) as usize];
    let first = u128::from(w) * u128::from(hi5);
    let (mut lo, mut hi) = (first as u64, (first >> 64) as u64);
    if hi & MASK == MASK {
        let second_hi = ((u128::from(w) * u128::from(lo5)) >> 64) as u64;
        lo = lo.wrapping_add(second_hi);
        if second_hi > lo {
            hi += 1;
        }
    }
    (lo, hi)
}

/// 5^q for q in [-342, 308] as (high, low) 64-bit halves of a 128-bit
/// value with its top bit set: for q >= 0 the first 128 bits of 5^q
/// (truncated); for q < 0, 2^b / 5^-q plus one, then truncated to 128
/// bits, with b = z + 127 (q >= -27) or 2z + 128, 2^z the power of two
/// just above 5^-q (the table of fast_float's `table_generation.py`).
fn powers_of_five() -> &'static [(u64, u64)] {
    static TABLE: OnceLock<Vec<(u64, u64)>> = OnceLock::new();
    TABLE.get_or_init(|| {
        (SMALLEST_POWER_OF_TEN..=LARGEST_POWER_OF_TEN)
            .map(|q| {
                let v = power_of_five(q);
                ((v >> 64) as u64, v as u64)
            })
            .collect()
    })
}

fn power_of_five(q: i64) -> u128 {
    let k = q.unsigned_abs() as u32;
    let mut five = Big::one();
    for _ in 0..k {
        five.mul_small(5);
    }
    if q >= 0 {
        return five.top_128();
    }
    let z = five.bits();
    let b = if q >= -27 { z + 127 } else { 2 * z + 128 };
    let mut c = Big::power_of_two(b);
    // floor(floor(x / a) / b) = floor(x / ab): divide by 5 in steps.
    let mut left = k;
    while left > 0 {
        let step = left.min(27);
        c.div_small(5u64.pow(step));
        left -= step;
    }
    c.add_one();
    c.top_128()
}

/// An unsigned big integer, little-endian 64-bit limbs (only for the
/// table).
struct Big(Vec<u64>);

impl Big {
    fn one() -> Self {
        Big(vec![1])
    }

    fn power_of_two(b: u32) -> Self {
        let mut limbs = vec![0u64; b as usize / 64 + 1];
        limbs[b as usize / 64] = 1 << (b % 64);
        Big(limbs)
    }

    fn mul_small(&mut self, m: u64) {
        let mut carry = 0u128;
        for limb in &mut self.0 {
            let p = u128::from(*limb) * u128::from(m) + carry;
            *limb = p as u64;
            carry = p >> 64;
        }
        if carry > 0 {
            self.0.push(carry as u64);
        }
    }

    fn div_small(&mut self, d: u64) {
        let mut rem = 0u128;
        for limb in self.0.iter_mut().rev() {
            let cur = rem << 64 | u128::from(*limb);
            *limb = (cur / u128::from(d)) as u64;
            rem = cur % u128::from(d);
        }
        self.trim();
    }

    fn add_one(&mut self) {
        for limb in &mut self.0 {
            let (v, carry) = limb.overflowing_add(1);
            *limb = v;
            if !carry {
                return;
            }
        }
        self.0.push(1);
    }

    fn trim(&mut self) {
        while self.0.len() > 1 && self.0.last() == Some(&0) {
            self.0.pop();
        }
    }

    /// The number of significant bits.
    fn bits(&self) -> u32 {
        let top = *self.0.last().expect("at least one limb");
        (self.0.len() as u32 - 1) * 64 + (64 - top.leading_zeros())
    }

    /// The value shifted so that its top bit is bit 127: up exactly, or
    /// down with the bits below dropped (truncated).
    fn top_128(&self) -> u128 {
        let bits = self.bits();
        let limb = |i: usize| u128::from(self.0.get(i).copied().unwrap_or(0));
        if bits <= 128 {
            let v = limb(1) << 64 | limb(0);
            return v << (128 - bits);
        }
        let shift = bits - 128;
        let (word, bit) = ((shift / 64) as usize, shift % 64);
        // Three limbs from `word` hold the 128 bits wanted and the offset.
        let low = limb(word + 1) << 64 | limb(word);
        let high = limb(word + 2);
        if bit == 0 {
            low
        } else {
            low >> bit | high << (128 - bit)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Entries of fast_float's table (as lexical-parse-float 1.0.6 ships
    /// it, `table_lemire.rs`): both ends, both sides of q = -27 (where the
    /// rule for negative powers changes), 5^0, and 5^55 / 5^56 (where 5^q
    /// passes 128 bits).
    #[test]
    fn the_computed_table_matches_fast_floats() {
        for (q, want) in [
            (-342, (0xeef453d6923bd65a, 0x113faa2906a13b3f)),
            (-341, (0x9558b4661b6565f8, 0x4ac7ca59a424c507)),
            (-300, (0xab70fe17c79ac6ca, 0x6dbd630a48aaf406)),
            (-189, (0x8e938662882af53e, 0x547eb47b7282ee9c)),
            (-28, (0xfd87b5f28300ca0d, 0x8bca9d6e188853fc)),
            (-27, (0x9e74d1b791e07e48, 0x775ea264cf55347e)),
            (-1, (0xcccccccccccccccc, 0xcccccccccccccccd)),
            (0, (0x8000000000000000, 0x0)),
            (1, (0xa000000000000000, 0x0)),
            (27, (0xcecb8f27f4200f3a, 0x0)),
            (28, (0x813f3978f8940984, 0x4000000000000000)),
            (55, (0xd0cf4b50cfe20765, 0xfff4b4e3f741cf6d)),
            (56, (0x82818f1281ed449f, 0xbff8f10e7a8921a4)),
            (308, (0x8e679c2f5e44ff8f, 0x570f09eaa7ea7648)),
        ] {
            let got = powers_of_five()[(q - SMALLEST_POWER_OF_TEN) as usize];
            assert_eq!(got, want, "5^{q}: {:x?}, fast_float has {want:x?}", got);
        }
    }

    /// The same value as `str::parse` for every mantissa it decides, over
    /// seeded random 1-19 digit mantissas and the whole exponent range,
    /// and the shortest prints of random doubles (most decided).
    #[test]
    fn decided_values_are_str_parses() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let mut decided = 0;
        for _ in 0..300_000 {
            let digits = rng.random_range(1..=19u32);
            let w = rng.random_range(1..10u64.pow(digits));
            let q = rng.random_range(-360..330i64);
            let want: f64 = format!("{w}e{q}").parse().unwrap();
            if let Some(got) = to_f64(w, q) {
                assert_eq!(got.to_bits(), want.to_bits(), "{w}e{q}");
                decided += 1;
            }
        }
        for _ in 0..300_000 {
            let v = f64::from_bits(rng.random::<u64>() >> 1);
            if !v.is_finite() || v == 0.0 {
                continue;
            }
            let text = format!("{v:e}");
            let (m, e) = text.split_once('e').unwrap();
            let fraction = m.split_once('.').map_or(0, |(_, f)| f.len() as i64);
            let w: u64 = m.replace('.', "").parse().unwrap();
            let q = e.parse::<i64>().unwrap() - fraction;
            let got = to_f64(w, q).expect("a shortest print is never near a halfway point");
            assert_eq!(got.to_bits(), v.to_bits(), "{text}");
        }
        assert!(decided > 290_000, "only {decided} of 300000 decided");
    }

    #[test]
    fn ties_and_edges_round_as_str_parse() {
        for (w, q) in [
            (9007199254740993, 0),  // 2^53 + 1: a tie, to even
            (9007199254740995, 0),  // a tie, up to even
            (18014398509481985, 0), // 2^54 + 1
            (1, 308),
            (17976931348623157, 292),  // f64::MAX
            (17976931348623159, 292),  // rounds to infinity
            (49406564584124654, -340), // the smallest subnormal
            (24703282292062327, -340), // below half of it
            (24703282292062328, -340), // above half of it
            (22250738585072014, -324), // the smallest normal
            (1, -343),
            (1, 309),
        ] {
            let want: f64 = format!("{w}e{q}").parse().unwrap();
            if let Some(got) = to_f64(w, q) {
                assert_eq!(got.to_bits(), want.to_bits(), "{w}e{q}");
            }
        }
    }
}
