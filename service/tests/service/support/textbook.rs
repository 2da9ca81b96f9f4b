//! Textbook formulas the statistics are checked against: written here from
//! their definitions, independently of `gauntlet_reports`, so a test that
//! compares the two checks the library. This file is the one copy: the CLI's
//! test binary includes it too (`cli/tests/cli/support/mod.rs`).

#![allow(dead_code)] // each test binary uses its own subset

/// z = Φ⁻¹(0.975).
pub const Z95: f64 = 1.959_963_984_540_054;

/// The Wilson score interval at 95 % of `k` successes in `n` trials, by its
/// closed form: (p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n),
/// clamped to [0, 1] (it lies there exactly; the clamp absorbs rounding).
pub fn wilson(k: usize, n: usize) -> [f64; 2] {
    let (k, n) = (k as f64, n as f64);
    let z = Z95;
    let p = k / n;
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// Quantile type 7 (numpy's default) of a sorted slice: `h = (m − 1) q`,
/// `x⌊h⌋ + (h − ⌊h⌋)(x⌊h⌋+1 − x⌊h⌋)`.
pub fn type7(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let j = h.floor() as usize;
    let next = sorted[(j + 1).min(sorted.len() - 1)];
    sorted[j] + (h - j as f64) * (next - sorted[j])
}

/// Equal to 1e-12, relative for magnitudes above 1.
pub fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}
