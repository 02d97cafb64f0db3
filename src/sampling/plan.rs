//! Where each variant's uniforms lie: Latin hypercube strata and scrambled Sobol points,
//! both drawn for one variant index alone (no table of the whole plan is built).
//!
//! Contract:
//! - [`lhs_stratum`] is a keyed bijection of `0..n`: variant `i` of an `n`-point Latin
//!   hypercube takes, in each dimension, the stratum `π_key(i)`, so each of the `n`
//!   strata is used exactly once per dimension; the key is the seed and the parameter's
//!   name, so the strata of one parameter do not depend on the others. `π` is a balanced
//!   Feistel network on the smallest even number of bits covering `n`, cycle-walked into
//!   `0..n` (Black & Rogaway 2002, "Ciphers with arbitrary finite domains"): a stateless
//!   permutation, computed in fewer than 4 network passes on average (the network's
//!   domain is less than 4n).
//! - [`sobol_point`] is dimension `d` of point `i` of an Owen-scrambled Sobol sequence
//!   (`sobol_burley`, Burley 2020): points come in blocks of 2^16 (the crate's longest
//!   sequence), each block an independently scrambled sequence of its own seed, so any
//!   index can be drawn alone and a plan of any length is the union of randomised
//!   quasi-Monte-Carlo replicates.

/// SplitMix64 finaliser: a stateless 64-bit mixer (Steele, Lea & Flood 2014).
pub fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Rounds of the Feistel network: 4 make a pseudo-random permutation (Luby & Rackoff
/// 1988); 6 leave margin for the weak round function on small domains.
const FEISTEL_ROUNDS: u64 = 6;

fn feistel(x: u64, half_bits: u32, key: u64) -> u64 {
    let mask = (1u64 << half_bits) - 1;
    let (mut left, mut right) = (x >> half_bits, x & mask);
    for round in 0..FEISTEL_ROUNDS {
        let f = mix(key ^ mix(round ^ (right << 8))) & mask;
        (left, right) = (right, left ^ f);
    }
    (left << half_bits) | right
}

/// Stratum of variant `i` (< `n`) in the Latin hypercube of `n` points for `key`.
pub fn lhs_stratum(i: u64, n: u64, key: u64) -> u64 {
    if n <= 1 {
        return 0;
    }
    let bits = 64 - (n - 1).leading_zeros(); // bits that hold n − 1
    let half_bits = bits.div_ceil(2);
    let mut x = i % n;
    // Cycle walking: follow the permutation of the larger domain until it lands in
    // 0..n; restricted to 0..n this is itself a permutation.
    loop {
        x = feistel(x, half_bits, key);
        if x < n {
            return x;
        }
    }
}

/// Resolution of a `sobol_burley` point: 23 bits (an `f32` in [0, 1)).
pub const SOBOL_CELL: f64 = 1.0 / (1u64 << 23) as f64;
/// Points of one scrambled Sobol block.
pub const SOBOL_BLOCK: u64 = 1 << 16;

/// Dimension `d` of point `i` of the scrambled Sobol plan of `seed`, in [0, 1) on a grid
/// of [`SOBOL_CELL`] (the caller fills the cell with a uniform jitter).
pub fn sobol_point(i: u64, d: u32, seed: u64) -> f64 {
    let block = i / SOBOL_BLOCK;
    let block_seed = (mix(seed ^ mix(block)) >> 32) as u32;
    f64::from(sobol_burley::sample(
        (i % SOBOL_BLOCK) as u32,
        d,
        block_seed,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stratum_map_is_a_permutation_for_awkward_sizes() {
        // Sizes just above and below powers of two and odd bit counts: every stratum
        // hit exactly once (a missed or doubled stratum fails).
        for n in [1u64, 2, 3, 5, 7, 16, 17, 31, 100, 257, 1000, 4097] {
            let mut seen = vec![0u32; n as usize];
            for i in 0..n {
                seen[lhs_stratum(i, n, 0xABCD ^ n) as usize] += 1;
            }
            assert!(seen.iter().all(|c| *c == 1), "n = {n}");
        }
    }

    #[test]
    fn sobol_points_of_a_power_of_two_fill_every_interval_once() {
        // A scrambled Sobol sequence is a (0, m, 1)-net in each dimension: 2^m points
        // put exactly one point in each interval [k/2^m, (k+1)/2^m).
        for d in [0u32, 1, 7, 40] {
            let mut seen = [0u32; 256];
            for i in 0..256 {
                seen[(sobol_point(i, d, 99) * 256.0) as usize] += 1;
            }
            assert!(seen.iter().all(|c| *c == 1), "dimension {d}");
        }
    }
}
