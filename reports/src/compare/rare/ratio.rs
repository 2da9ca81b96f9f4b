//! The one-sided test of "the candidate fails more often" on two failure
//! probability estimates, by the log-normal model the estimators' own
//! intervals use: ln p̂ ~ N(ln p, σ²), σ² = ln(1 + δ²), the two sides
//! independent. Then for R = p_c / p_b
//!
//! ln R̂ = ln p̂_c − ln p̂_b,  se² = ln(1 + δ_c²) + ln(1 + δ_b²),
//!
//! z = ln R̂ / se with the one-sided p-value Φ(−z) for H0: R ≤ 1, the 95 %
//! interval exp(ln R̂ ∓ 1.96 se), and the smallest ratio the test detects
//! with probability `power` at level α, exp((z_{1−α} + z_power)·se) (the
//! δ's held at their observed values).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};

use super::estimate::z;

/// The test's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RatioTest {
    /// R̂ = p̂_c / p̂_b.
    pub ratio: f64,
    /// The standard error of ln R̂.
    pub log_se: f64,
    /// z = ln R̂ / se.
    pub z: f64,
    /// One-sided p-value of H0: R ≤ 1.
    pub p_value: f64,
    /// Lower end of R's 95 % interval.
    pub ci_low: f64,
    /// Upper end.
    pub ci_high: f64,
    /// The smallest R detectable at the level and power.
    pub min_detectable_ratio: f64,
}

/// Tests (p̂_b, δ_b) against (p̂_c, δ_c), both p̂ > 0 and δ ≥ 0 finite.
pub fn ratio_test(pb: f64, db: f64, pc: f64, dc: f64, alpha: f64, power: f64) -> RatioTest {
    let lr = pc.ln() - pb.ln();
    let se = ((1.0 + dc * dc).ln() + (1.0 + db * db).ln()).sqrt();
    let normal = Normal::standard();
    let (zv, p_value) = if se > 0.0 {
        (lr / se, normal.cdf(-lr / se))
    } else {
        // Both estimates exact: the ratio is known.
        let zv = if lr > 0.0 {
            f64::INFINITY
        } else if lr < 0.0 {
            f64::NEG_INFINITY
        } else {
            0.0
        };
        (zv, if lr > 0.0 { 0.0 } else { 1.0 })
    };
    let z95 = z(0.975);
    RatioTest {
        ratio: lr.exp(),
        log_se: se,
        z: zv,
        p_value,
        ci_low: (lr - z95 * se).exp(),
        ci_high: (lr + z95 * se).exp(),
        min_detectable_ratio: ((z(1.0 - alpha) + z(power)) * se).exp(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn a_ratio_by_hand() {
        // p̂_b = 1e-5 (δ 0.3), p̂_c = 4e-5 (δ 0.4):
        // ln R̂ = ln 4 = 1.3862944; se² = ln 1.16 + ln 1.09 = 0.1484200 +
        // 0.0861777 = 0.2345977, se = 0.4843529; z = 2.8621578;
        // p = Φ(−2.8621578) = 0.0021038 (Python's statistics.NormalDist);
        // CI 4·e^(∓1.959964·0.4843529) = [1.548025, 10.33575];
        // detectable: exp((1.6448536 + 0.8416212)·0.4843529) = 3.334528.
        let t = ratio_test(1e-5, 0.3, 4e-5, 0.4, 0.05, 0.8);
        assert!((t.ratio - 4.0).abs() < 1e-12);
        assert!((t.log_se - 0.484_352_9).abs() < 1e-7, "{}", t.log_se);
        assert!((t.z - 2.862_157_8).abs() < 1e-6, "{}", t.z);
        assert!((t.p_value - 0.002_103_84).abs() < 1e-8, "{}", t.p_value);
        assert!((t.ci_low - 1.548_025).abs() < 1e-5, "{}", t.ci_low);
        assert!((t.ci_high - 10.335_75).abs() < 1e-4, "{}", t.ci_high);
        assert!(
            (t.min_detectable_ratio - 3.334_528).abs() < 1e-5,
            "{}",
            t.min_detectable_ratio
        );
        // Equal estimates: z = 0, p = 1/2, a symmetric interval.
        let t = ratio_test(2e-3, 0.2, 2e-3, 0.2, 0.05, 0.8);
        assert_eq!((t.ratio, t.z, t.p_value), (1.0, 0.0, 0.5));
        assert!((t.ci_low * t.ci_high - 1.0).abs() < 1e-12);
        // Exact on both sides.
        assert_eq!(ratio_test(0.5, 0.0, 0.6, 0.0, 0.05, 0.8).p_value, 0.0);
    }

    /// The type-I error: two log-normal estimates of the same p (seeded
    /// draws), the test at α = 0.05 rejects in 5 % of the pairs, within
    /// three binomial standard errors; and at an alternative it rejects
    /// with the stated power where R equals the detectable ratio.
    #[test]
    fn the_test_holds_its_level_and_power_by_simulation() {
        let mut rng = ChaCha8Rng::seed_from_u64(18);
        let n = 40_000;
        let (db, dc) = (0.35, 0.6);
        let (sb, sc) = (
            (1.0f64 + db * db).ln().sqrt(),
            (1.0f64 + dc * dc).ln().sqrt(),
        );
        let draw = |rng: &mut ChaCha8Rng, p: f64, s: f64| -> f64 {
            let e: f64 = StandardNormal.sample(rng);
            p * (s * e).exp()
        };
        let mut rejected = 0;
        for _ in 0..n {
            let (b, c) = (draw(&mut rng, 1e-6, sb), draw(&mut rng, 1e-6, sc));
            rejected += u32::from(ratio_test(b, db, c, dc, 0.05, 0.8).p_value <= 0.05);
        }
        let rate = rejected as f64 / n as f64;
        let se = (0.05 * 0.95 / n as f64).sqrt();
        assert!((rate - 0.05).abs() < 3.0 * se, "type-I error {rate}");
        // At R = the detectable ratio, power 0.8.
        let r = ratio_test(1.0, db, 1.0, dc, 0.05, 0.8).min_detectable_ratio;
        let mut detected = 0;
        for _ in 0..n {
            let (b, c) = (draw(&mut rng, 1e-6, sb), draw(&mut rng, r * 1e-6, sc));
            detected += u32::from(ratio_test(b, db, c, dc, 0.05, 0.8).p_value <= 0.05);
        }
        let power = detected as f64 / n as f64;
        let se = (0.8 * 0.2 / n as f64).sqrt();
        assert!((power - 0.8).abs() < 3.0 * se, "power {power}");
    }
}
