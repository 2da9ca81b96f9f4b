//! Binomial probabilities accurate to near machine precision for any
//! `n ≤ 2^53`, and the exact (Clopper–Pearson) bounds obtained from them.
//!
//! The point mass uses Loader's saddle-point form (C. Loader, *Fast and
//! accurate computation of binomial probabilities*, 2000; the algorithm behind
//! R's `dbinom`): `stirlerr` and `bd0` keep full relative precision where
//! `ln Γ` differences would cancel (at `n = 10^7` these lose ~8 digits).
//! Tails are summed outward from the cut, on the side away from the mean, so
//! the terms decrease and the sum stops after O(√(n p (1 − p))) terms with a
//! rigorous bound on what is left.

/// ln √(2π).
const LN_SQRT_2PI: f64 = 0.918_938_533_204_672_8;
/// ln 2π.
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// `ln n! − ln(√(2πn) (n/e)^n)` for integer-valued `n ≥ 1`.
fn stirlerr(n: f64) -> f64 {
    const S0: f64 = 1.0 / 12.0;
    const S1: f64 = 1.0 / 360.0;
    const S2: f64 = 1.0 / 1260.0;
    const S3: f64 = 1.0 / 1680.0;
    const S4: f64 = 1.0 / 1188.0;
    if n <= 15.0 {
        // Small n: ln n! summed directly (at most 14 terms, error ~1e-15).
        let mut ln_fact = 0.0;
        let mut i = 2.0;
        while i <= n {
            ln_fact += f64::ln(i);
            i += 1.0;
        }
        return ln_fact - (n + 0.5) * n.ln() + n - LN_SQRT_2PI;
    }
    let nn = n * n;
    if n > 500.0 {
        (S0 - S1 / nn) / n
    } else if n > 80.0 {
        (S0 - (S1 - S2 / nn) / nn) / n
    } else if n > 35.0 {
        (S0 - (S1 - (S2 - S3 / nn) / nn) / nn) / n
    } else {
        (S0 - (S1 - (S2 - (S3 - S4 / nn) / nn) / nn) / nn) / n
    }
}

/// The deviance term `x ln(x / m) + m − x`, without cancellation when
/// `x ≈ m`.
fn bd0(x: f64, m: f64) -> f64 {
    if (x - m).abs() < 0.1 * (x + m) {
        let v = (x - m) / (x + m);
        let v2 = v * v;
        let mut s = (x - m) * v;
        let mut ej = 2.0 * x * v;
        let mut j = 1.0;
        loop {
            ej *= v2;
            let s1 = s + ej / (2.0 * j + 1.0);
            if s1 == s {
                return s1;
            }
            s = s1;
            j += 1.0;
        }
    }
    x * (x / m).ln() + m - x
}

/// A binomial distribution `B(n, p)` with `n·p` and `n·(1 − p)` formed
/// without cancellation.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Binomial {
    n: f64,
    /// `n p`
    np: f64,
    /// `n (1 − p)`
    nq: f64,
    /// `ln p`
    ln_p: f64,
    /// `ln(1 − p)`
    ln_q: f64,
    /// `p / (1 − p)`
    odds: f64,
}

impl Binomial {
    /// `n ≥ 1` integer-valued, `0 < p < 1`.
    pub(crate) fn new(n: f64, p: f64) -> Self {
        debug_assert!(n >= 1.0 && p > 0.0 && p < 1.0);
        // 1 − p is exact for p ≥ 1/2 (Sterbenz); below, p itself is the
        // precise quantity and everything is formed from it.
        let (np, nq, ln_p, ln_q) = if p <= 0.5 {
            let np = n * p;
            (np, n - np, p.ln(), (-p).ln_1p())
        } else {
            let q = 1.0 - p;
            let nq = n * q;
            (n - nq, nq, (-q).ln_1p(), q.ln())
        };
        Self {
            n,
            np,
            nq,
            ln_p,
            ln_q,
            odds: p / (1.0 - p),
        }
    }

    /// `P(X = x)` for integer-valued `0 ≤ x ≤ n`.
    pub(crate) fn pmf(&self, x: f64) -> f64 {
        let n = self.n;
        if x == 0.0 {
            return (n * self.ln_q).exp();
        }
        if x == n {
            return (n * self.ln_p).exp();
        }
        let lc =
            stirlerr(n) - stirlerr(x) - stirlerr(n - x) - bd0(x, self.np) - bd0(n - x, self.nq);
        let lf = LN_2PI + x.ln() + (-x / n).ln_1p();
        (lc - 0.5 * lf).exp()
    }

    /// Mean `n p`.
    fn mean(&self) -> f64 {
        self.np
    }

    /// `P(X ≤ k)`.
    pub(crate) fn cdf(&self, k: f64) -> f64 {
        if k >= self.n {
            return 1.0;
        }
        if k >= self.mean() {
            return 1.0 - self.sf(k + 1.0);
        }
        // k < n p: terms decrease going down from k.
        let mut t = self.pmf(k);
        let mut sum = t;
        let mut i = k;
        while i > 0.0 {
            // P(i − 1) / P(i) = i / ((n − i + 1) · odds)
            let r = i / ((self.n - i + 1.0) * self.odds);
            t *= r;
            sum += t;
            i -= 1.0;
            // The ratios keep decreasing, so what is left is < t·r/(1 − r).
            if r < 1.0 && t * r <= (1.0 - r) * sum * 1e-17 {
                break;
            }
        }
        sum
    }

    /// `P(X ≥ k)`.
    pub(crate) fn sf(&self, k: f64) -> f64 {
        if k <= 0.0 {
            return 1.0;
        }
        if k <= self.mean() {
            return 1.0 - self.cdf(k - 1.0);
        }
        // k > n p: terms decrease going up from k.
        let mut t = self.pmf(k);
        let mut sum = t;
        let mut i = k;
        while i < self.n {
            // P(i + 1) / P(i) = (n − i) · odds / (i + 1)
            let r = (self.n - i) * self.odds / (i + 1.0);
            t *= r;
            sum += t;
            i += 1.0;
            if r < 1.0 && t * r <= (1.0 - r) * sum * 1e-17 {
                break;
            }
        }
        sum
    }
}

/// Largest-to-smallest bisection over the bit patterns of `[0, 1]`: returns
/// the adjacent pair `(lo, hi)` with `pred(lo)` true and `pred(hi)` false,
/// given `pred(0)` true and `pred(1)` false and `pred` monotone. At most 62
/// evaluations; the result brackets the root to one unit in the last place.
fn bisect_bits(pred: impl Fn(f64) -> bool) -> (f64, f64) {
    let mut lo = 0.0_f64.to_bits();
    let mut hi = 1.0_f64.to_bits();
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if pred(f64::from_bits(mid)) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (f64::from_bits(lo), f64::from_bits(hi))
}

/// Clopper–Pearson lower bound: the `p` with `P(X ≥ k; n, p) = tail`,
/// `1 ≤ k ≤ n`. Rounded down (towards a wider interval).
pub(crate) fn exact_lower(k: f64, n: f64, tail: f64) -> f64 {
    debug_assert!(k >= 1.0 && k <= n);
    if k == n {
        // P(X = n) = p^n = tail.
        return (tail.ln() / n).exp();
    }
    let (lo, _) = bisect_bits(|p| p == 0.0 || Binomial::new(n, p).sf(k) < tail);
    lo
}

/// Clopper–Pearson upper bound: the `p` with `P(X ≤ k; n, p) = tail`,
/// `0 ≤ k ≤ n − 1`. Rounded up (towards a wider interval).
pub(crate) fn exact_upper(k: f64, n: f64, tail: f64) -> f64 {
    debug_assert!(k >= 0.0 && k < n);
    if k == 0.0 {
        // P(X = 0) = (1 − p)^n = tail.
        return -(tail.ln() / n).exp_m1();
    }
    let (_, hi) = bisect_bits(|p| p == 0.0 || Binomial::new(n, p).cdf(k) > tail);
    hi
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact-ish pmf for small n by direct products, to check Loader's form.
    fn naive_pmf(x: u64, n: u64, p: f64) -> f64 {
        let mut c = 1.0_f64;
        for i in 0..x {
            c = c * (n - i) as f64 / (i + 1) as f64;
        }
        c * p.powi(x as i32) * (1.0 - p).powi((n - x) as i32)
    }

    #[test]
    fn stirlerr_matches_definition() {
        // ln n! − ((n + ½) ln n − n + ln √(2π)), with ln n! by summation.
        for n in [1u64, 2, 5, 15, 16, 30, 36, 50, 81, 200, 501, 1000] {
            let ln_fact: f64 = (2..=n).map(|i| (i as f64).ln()).sum();
            let nf = n as f64;
            let direct = ln_fact - (nf + 0.5) * nf.ln() + nf - LN_SQRT_2PI;
            let tol = 1e-14 * ln_fact.max(1.0);
            assert!((stirlerr(nf) - direct).abs() <= tol, "n = {n}");
        }
    }

    #[test]
    fn pmf_matches_direct_products() {
        for &(n, p) in &[(10u64, 0.3), (37, 0.01), (100, 0.5), (200, 0.93)] {
            let b = Binomial::new(n as f64, p);
            let mut total = 0.0;
            for x in 0..=n {
                let want = naive_pmf(x, n, p);
                let got = b.pmf(x as f64);
                total += got;
                assert!(
                    (got - want).abs() <= 1e-12 * want + 1e-300,
                    "n={n} p={p} x={x}: {got} vs {want}"
                );
            }
            assert!((total - 1.0).abs() < 1e-13);
        }
    }

    #[test]
    fn cdf_and_sf_are_complementary_and_match_sums() {
        let n = 60u64;
        for &p in &[0.02, 0.3, 0.5, 0.85] {
            let b = Binomial::new(n as f64, p);
            let mut acc = 0.0;
            for k in 0..=n {
                acc += naive_pmf(k, n, p);
                let cdf = b.cdf(k as f64);
                assert!((cdf - acc).abs() < 1e-13, "p={p} k={k}");
                let sf_next = if k < n { b.sf(k as f64 + 1.0) } else { 0.0 };
                assert!((cdf + sf_next - 1.0).abs() < 1e-13);
            }
        }
    }
}
