//! Deterministic randomness: every random number is a pure function of
//! `(scene seed, stream name, indices)`.
//!
//! A *key* hashes the seed, a stream name (`"sensor-noise"`, `"uav-drift"`) and integer indices
//! (frame, pixel, axis) into 64 bits. Counter-based draws ([`uniform`], [`normal`]) then mix the
//! key with a counter, so a value never depends on how many other values were drawn before it, on
//! the order of evaluation or on the number of threads. For sequential work that needs a
//! conventional generator, [`rng`] seeds a Xoshiro256++ from a key (a named generator whose
//! stream is fixed, unlike `StdRng`).

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// SplitMix64's finaliser: a bijective 64-bit mix with full avalanche.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The key of a stream: a hash of the seed, the stream name and the indices.
pub fn key(seed: u64, stream: &str, indices: &[u64]) -> u64 {
    // FNV-1a over the name, then a mix per index.
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in stream.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    let mut k = mix64(seed ^ mix64(h));
    for &i in indices {
        k = mix64(k ^ mix64(i.wrapping_add(0x632B_E59B_D9B4_E019)));
    }
    k
}

/// Derives a sub-key from a key and further indices (cheaper than [`key`] in hot loops).
#[inline]
pub fn subkey(key: u64, index: u64) -> u64 {
    mix64(key ^ mix64(index.wrapping_add(0xD1B5_4A32_D192_ED03)))
}

/// The `counter`-th 64 random bits of a key.
#[inline]
pub fn bits(key: u64, counter: u64) -> u64 {
    mix64(key.wrapping_add(mix64(counter)))
}

/// The `counter`-th uniform draw of a key, in `[0, 1)` with 53 random bits.
#[inline]
pub fn uniform(key: u64, counter: u64) -> f64 {
    (bits(key, counter) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The `counter`-th standard normal draw of a key (Box-Muller on two uniforms).
#[inline]
pub fn normal(key: u64, counter: u64) -> f64 {
    let u1 = uniform(key, counter.wrapping_mul(2));
    let u2 = uniform(key, counter.wrapping_mul(2).wrapping_add(1));
    // 1 - u1 is in (0, 1], so the logarithm is finite.
    (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A conventional generator seeded from `(seed, stream, indices)`.
pub fn rng(seed: u64, stream: &str, indices: &[u64]) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(key(seed, stream, indices))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_differ_by_stream_seed_and_index() {
        let a = key(0, "noise", &[1, 2]);
        assert_ne!(a, key(1, "noise", &[1, 2]));
        assert_ne!(a, key(0, "noisf", &[1, 2]));
        assert_ne!(a, key(0, "noise", &[2, 1]));
        assert_ne!(a, key(0, "noise", &[1, 2, 0]));
        assert_eq!(a, key(0, "noise", &[1, 2]));
    }

    #[test]
    fn uniform_and_normal_moments() {
        let k = key(7, "moments", &[]);
        let n = 200_000u64;
        let (mut su, mut sn, mut sn2) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let u = uniform(k, i);
            assert!((0.0..1.0).contains(&u));
            su += u;
            let z = normal(k, i);
            sn += z;
            sn2 += z * z;
        }
        let nf = n as f64;
        assert!((su / nf - 0.5).abs() < 0.003, "uniform mean {}", su / nf);
        assert!((sn / nf).abs() < 0.01, "normal mean {}", sn / nf);
        assert!(
            (sn2 / nf - 1.0).abs() < 0.01,
            "normal variance {}",
            sn2 / nf
        );
    }

    #[test]
    fn golden_values_are_stable() {
        // Outputs must not change between versions: these pin the mixing functions.
        // mix64(0) is SplitMix64's first output for seed 0, a published constant.
        assert_eq!(mix64(0), 0xE220_A839_7B1D_CDAF);
    }
}
