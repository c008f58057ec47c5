//! Morton (Z-order) keys: the bits of the D integer cell coordinates
//! interleaved, so that the 2^D children of a cell at level ℓ are the
//! contiguous key range [key·2^D, (key + 1)·2^D) at level ℓ + 1. That
//! nesting is what lets one sorted particle array serve every level of the
//! grid hierarchy.

/// Spreads the low 21 bits of `v` so that bit k moves to bit 3k.
#[inline(always)]
fn spread3(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x001f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x001f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// Spreads the low 32 bits of `v` so that bit k moves to bit 2k.
#[inline(always)]
fn spread2(v: u64) -> u64 {
    let mut x = v & 0xffff_ffff;
    x = (x | (x << 16)) & 0x0000_ffff_0000_ffff;
    x = (x | (x << 8)) & 0x00ff_00ff_00ff_00ff;
    x = (x | (x << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
    x = (x | (x << 2)) & 0x3333_3333_3333_3333;
    x = (x | (x << 1)) & 0x5555_5555_5555_5555;
    x
}

/// The bits of one coordinate spread out to every D-th bit, so that a key
/// is the OR of `spread(c[a]) << a` over the axes.
#[inline(always)]
pub(crate) fn spread<const D: usize>(v: u32) -> u64 {
    match D {
        1 => v as u64,
        2 => spread2(v as u64),
        3 => spread3(v as u64),
        _ => {
            let mut key = 0u64;
            for bit in 0..(64 / D) {
                key |= (((v as u64) >> bit) & 1) << (bit * D);
            }
            key
        }
    }
}

/// The Morton key of integer coordinates `c` (axis 0 in the lowest bit).
/// Coordinates must fit in 21 bits (3-D), 32 bits (2-D) or 64 bits (1-D).
#[inline(always)]
pub(crate) fn encode<const D: usize>(c: &[u32; D]) -> u64 {
    let mut key = 0;
    for (a, &ca) in c.iter().enumerate() {
        key |= spread::<D>(ca) << a;
    }
    key
}

/// The integer coordinates of Morton key `key` (the inverse of
/// [`encode`]).
pub(crate) fn decode<const D: usize>(key: u64) -> [u32; D] {
    let mut c = [0u32; D];
    for bit in 0..(64 / D).min(32) {
        for (a, ca) in c.iter_mut().enumerate() {
            *ca |= (((key >> (bit * D + a)) & 1) as u32) << bit;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive<const D: usize>(c: &[u32; D], bits: usize) -> u64 {
        let mut key = 0u64;
        for bit in 0..bits {
            for (a, &ca) in c.iter().enumerate() {
                key |= (((ca as u64) >> bit) & 1) << (bit * D + a);
            }
        }
        key
    }

    #[test]
    fn matches_bit_by_bit_interleaving() {
        let mut s = 12345u64;
        for _ in 0..10_000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
            let a = (s >> 11) as u32;
            let b = (s >> 33) as u32;
            let c = [a & 0x1f_ffff, b & 0x1f_ffff, (a ^ b) & 0x1f_ffff];
            assert_eq!(encode::<3>(&c), naive::<3>(&c, 21));
            assert_eq!(encode::<2>(&[a, b]), naive::<2>(&[a, b], 32));
            assert_eq!(encode::<1>(&[a]), a as u64);
            assert_eq!(decode::<3>(encode::<3>(&c)), c);
            assert_eq!(decode::<2>(encode::<2>(&[a, b])), [a, b]);
            assert_eq!(decode::<1>(a as u64), [a]);
        }
    }

    #[test]
    fn children_are_contiguous() {
        // The 8 children of cell (1, 2, 3) at the next level.
        let parent = encode::<3>(&[1, 2, 3]);
        let mut keys: Vec<u64> = (0..8u32)
            .map(|b| encode::<3>(&[2 + (b & 1), 4 + ((b >> 1) & 1), 6 + ((b >> 2) & 1)]))
            .collect();
        keys.sort();
        assert_eq!(keys, (parent * 8..parent * 8 + 8).collect::<Vec<_>>());
    }
}
