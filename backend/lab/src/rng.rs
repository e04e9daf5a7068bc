//! The sensor noise: a counter-based generator (PCG hash) both paths share,
//! so a variant draws the same numbers on the GPU as on the CPU.

/// The PCG hash (O'Neill's permuted congruential step as a hash).
#[inline]
pub fn pcg(x: u32) -> u32 {
    let state = x.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// The two 32-bit draws for tick `tick` of trial `trial` of a variant seeded
/// `seed`.
#[inline]
pub fn draws(seed: u32, trial: u32, tick: u32) -> (u32, u32) {
    let h1 = pcg(seed ^ pcg(trial.wrapping_mul(0x9E37_79B9) ^ pcg(tick)));
    (h1, pcg(h1))
}

/// A standard normal number (Box–Muller) from the draws, in f64; the
/// shader computes the same in f32.
#[inline]
pub fn gaussian(seed: u32, trial: u32, tick: u32) -> f64 {
    let (h1, h2) = draws(seed, trial, tick);
    // 24-bit uniforms: exact in f32 too. u1 in (0, 1], u2 in [0, 1).
    let u1 = f64::from((h1 >> 8) + 1) / 16_777_216.0;
    let u2 = f64::from(h2 >> 8) / 16_777_216.0;
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_spread() {
        let n = 200_000;
        let xs: Vec<f64> = (0..n)
            .map(|i| gaussian(7, 1 + i / 1000, i % 1000))
            .collect();
        let mean = xs.iter().sum::<f64>() / f64::from(n);
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / f64::from(n);
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
        assert_ne!(gaussian(1, 1, 1), gaussian(2, 1, 1), "seeds differ");
    }
}
