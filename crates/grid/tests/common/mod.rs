//! Helpers shared by the grid's domain tests.

/// A xorshift stream of uniform numbers in [0, 1) from `seed`: the same
/// clouds on every machine, no dependency.
pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed | 1;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The values of the particles `which` (one rank's share).
pub fn pick<T: Copy>(which: &[usize], values: &[T]) -> Vec<T> {
    which.iter().map(|&i| values[i]).collect()
}
