//! BEMT rotor: inflow (eq. 19), coefficients (eqs. 17–18), forces (eq. 16) and
//! ground effect (eq. 20).
//!
//! Normalisation as the paper's: f = ½ρπR⁴ C_f ω², so C_f = 2 C_T
//! (docs/design-choices.md §3.1) and eq. 19 reads "BEMT thrust = momentum
//! thrust" with c1, c2, c3 the coefficients of eq. 17a.

use crate::vehicle::RotorParams;

/// Inflow ratios of one rotor operating point (eq. 18).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inflow {
    /// Climb ratio λ_c = −w_R/(ω R_p) (eq. 18a in NED, docs/design-choices.md §3.2).
    pub lambda_c: f64,
    /// Induced inflow ratio λ_i = v_i/(ω R_p) (eq. 18b), ≥ 0.
    pub lambda_i: f64,
    /// Advance ratio μ = V_h/(ω R_p) (eq. 18d).
    pub mu: f64,
}

/// Aerodynamic coefficients of eq. 17 at one operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    /// Thrust coefficient C_f (eq. 17a).
    pub cf: f64,
    /// Drag-torque coefficient C_τ (eq. 17b).
    pub ctau: f64,
    /// Horizontal-force coefficient C_H (eq. 17c).
    pub ch: f64,
}

impl Inflow {
    /// Total inflow ratio λ = λ_c + λ_i (eq. 18c).
    pub fn lambda(&self) -> f64 {
        self.lambda_c + self.lambda_i
    }
}

/// Eq. 17: coefficients at inflow λ and advance ratio μ.
pub fn coefficients(p: &RotorParams, inflow: &Inflow) -> Coefficients {
    let l = inflow.lambda();
    let mu = inflow.mu;
    Coefficients {
        cf: p.cf0 + p.cf_mu2 * mu * mu + p.cf_lambda * l,
        ctau: p.ctau0 + p.ctau_mu2 * mu * mu + p.ctau_lambda2 * l * l + p.ctau_lambda * l,
        ch: p.ch_mu * mu + p.ch_lambda_mu * l * mu,
    }
}

/// Residual of eq. 19 and its derivative in λ_i.
#[inline]
fn residual(p: &RotorParams, li: f64, lc: f64, mu2: f64) -> (f64, f64) {
    let l = li + lc;
    let root = (l * l + mu2).sqrt();
    let g = p.cf0 + p.cf_lambda * l + p.cf_mu2 * mu2 - 4.0 * li * root;
    let dg = if root > 0.0 {
        p.cf_lambda - 4.0 * root - 4.0 * li * l / root
    } else {
        p.cf_lambda
    };
    (g, dg)
}

/// Newton iterations tried from the warm start before the bracketed fallback.
const NEWTON_ITERATIONS: usize = 8;
/// Newton stops after a step below this. Convergence is quadratic: the error
/// left is |g''/2g'|·step² ≈ 5·step² (hover: g'' = −8, g' = −0.81), so < 1e-11
/// on λ_i ≈ 0.08, a relative thrust error below 1e-10. From a warm start one
/// step usually suffices, which is what makes the 18-rotor plant fast.
const NEWTON_STEP_TOLERANCE: f64 = 1e-6;
/// Bisection stops at this bracket width.
const BISECTION_TOLERANCE: f64 = 1e-14;

/// Initial iterate of Newton's method from the caller's guess.
#[inline]
fn newton_start(guess: f64) -> f64 {
    if guess.is_finite() && guess > 0.0 {
        guess
    } else {
        0.1
    }
}

/// Solves eq. 19, c1 + c2(λ_i + λ_c) + c3 μ² − 4 λ_i √((λ_i + λ_c)² + μ²) = 0,
/// for λ_i ≥ 0: Newton–Raphson from `guess` (the previous step's value), with a
/// bisection fallback on a bracket (docs/design-choices.md §3.3). Where the
/// left side is already ≤ 0 at λ_i = 0 (a fast climb, windmilling) the answer
/// is λ_i = 0. In the vortex-ring state the root found is accepted as is.
pub fn solve_inflow(p: &RotorParams, lambda_c: f64, mu: f64, guess: f64) -> f64 {
    let mu2 = mu * mu;
    let mut x = newton_start(guess);
    for _ in 0..NEWTON_ITERATIONS {
        let (g, dg) = residual(p, x, lambda_c, mu2);
        if dg >= 0.0 || !dg.is_finite() {
            break; // not the descending branch: fall back
        }
        let next = x - g / dg;
        if !(next >= 0.0) {
            break; // overshoot below zero, or no positive root: fall back
        }
        // Quadratic convergence: after a step this small the error is ~step².
        if (next - x).abs() <= NEWTON_STEP_TOLERANCE {
            return next;
        }
        x = next;
    }
    bisect_inflow(p, lambda_c, mu2)
}

/// [`solve_inflow`] for many rotors at once: `lambda_i[k]` holds lane k's guess
/// and receives its root. Same method, same stopping rule and the same
/// bisection fallback, but written so the compiler vectorises it: every
/// iteration runs over all lanes of a chunk without branches (a finished lane
/// keeps its value), and the Newton step g/g' is formed with one division,
/// g·r/(g'·r) with r = √(λ² + μ²), instead of two. Lanes agree with
/// [`solve_inflow`] to rounding, not bit for bit.
#[inline(always)] // into the plant's stage kernel (crate::isa)
pub fn solve_inflow_lanes(p: &RotorParams, lambda_c: &[f64], mu: &[f64], lambda_i: &mut [f64]) {
    assert!(
        lambda_c.len() == lambda_i.len() && mu.len() == lambda_i.len(),
        "solve_inflow_lanes: lane counts differ"
    );
    const CHUNK: usize = 32;
    const ITERATING: u64 = 0;
    const CONVERGED: u64 = 1;
    const FALLBACK: u64 = 2;
    let (c1, c2, c3) = (p.cf0, p.cf_lambda, p.cf_mu2);
    for start in (0..lambda_i.len()).step_by(CHUNK) {
        let end = (start + CHUNK).min(lambda_i.len());
        let m = end - start;
        let (lc, mu, out) = (
            &lambda_c[start..end],
            &mu[start..end],
            &mut lambda_i[start..end],
        );
        let mut x = [0.0; CHUNK];
        let mut mu2 = [0.0; CHUNK];
        let mut state = [ITERATING; CHUNK];
        for k in 0..m {
            x[k] = newton_start(out[k]);
            mu2[k] = mu[k] * mu[k];
        }
        for _ in 0..NEWTON_ITERATIONS {
            for k in 0..m {
                let (xk, l) = (x[k], x[k] + lc[k]);
                let root = (l * l + mu2[k]).sqrt();
                let g = c1 + c2 * l + c3 * mu2[k] - 4.0 * xk * root;
                // g'·r = c2 r − 4r² − 4 λ_i λ; with r > 0 the descending branch
                // (g' < 0) is q < 0. r = 0 gives 0/0 and so the fallback.
                let q = c2 * root - 4.0 * root * root - 4.0 * xk * l;
                let next = xk - g * root / q;
                let ok = q < 0.0 && next >= 0.0; // false for NaN as well
                let iterating = state[k] == ITERATING;
                x[k] = if iterating && ok { next } else { xk };
                state[k] = if !iterating {
                    state[k]
                } else if !ok {
                    FALLBACK
                } else if (next - xk).abs() <= NEWTON_STEP_TOLERANCE {
                    CONVERGED
                } else {
                    ITERATING
                };
            }
            if state[..m].iter().all(|&s| s != ITERATING) {
                break;
            }
        }
        for k in 0..m {
            out[k] = if state[k] == CONVERGED {
                x[k]
            } else {
                bisect_inflow(p, lc[k], mu2[k])
            };
        }
    }
}

/// Bracketed fallback. If g(0) ≤ 0 there is no positive root: λ_i = 0.
/// Otherwise grow `hi` until g(hi) < 0, then bisect.
fn bisect_inflow(p: &RotorParams, lambda_c: f64, mu2: f64) -> f64 {
    if residual(p, 0.0, lambda_c, mu2).0 <= 0.0 {
        return 0.0;
    }
    let mut lo = 0.0;
    let mut hi = 0.1;
    while residual(p, hi, lambda_c, mu2).0 > 0.0 {
        lo = hi;
        hi *= 2.0;
        if hi > 1e6 {
            return lo; // unreachable for finite inputs; keep the bracket's end
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if residual(p, mid, lambda_c, mu2).0 > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= BISECTION_TOLERANCE {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Static-hover inflow: eq. 19 with λ_c = μ = 0, in closed form:
/// 4λ² − c2 λ − c1 = 0 → λ = (c2 + √(c2² + 16 c1))/8 (c2 < 0).
pub fn static_inflow(p: &RotorParams) -> f64 {
    (p.cf_lambda + (p.cf_lambda * p.cf_lambda + 16.0 * p.cf0).sqrt()) / 8.0
}

/// Hayden ground-effect factor (eq. 20) at rotor-plane height `height_m` above
/// the surface: K_G = 0.9926 + 0.03794 (2R/height)², clamped ≥ 1 since the fit
/// tends to 0.9926 far from the ground (docs/design-choices.md §3.11). Below or
/// at the surface the height is floored at R/4 so the factor stays finite.
pub fn ground_effect_factor(radius_m: f64, height_m: f64) -> f64 {
    let h = height_m.max(0.25 * radius_m);
    let ratio = 2.0 * radius_m / h;
    let k_g = (0.9926 + 0.03794 * ratio * ratio).max(1.0);
    // K_G > 1 only while (2R/h)² > 0.0074/0.03794, i.e. h < 4.5287 R; above,
    // exactly 1 (a select, not a branch, so the rotors' loop vectorises).
    if height_m > 4.53 * radius_m {
        1.0
    } else {
        k_g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> RotorParams {
        RotorParams::default()
    }

    #[test]
    fn static_inflow_matches_design_md() {
        // docs/design-choices.md §2: λ_i = 0.0781, C_f = 0.0244, C_τ = 0.00229.
        let p = params();
        let li = static_inflow(&p);
        assert!((li - 0.0781).abs() < 1e-4, "{li}");
        let c = coefficients(
            &p,
            &Inflow {
                lambda_c: 0.0,
                lambda_i: li,
                mu: 0.0,
            },
        );
        assert!((c.cf - 0.0244).abs() < 1e-4);
        assert!((c.ctau - 0.00229).abs() < 1e-5);
        assert_eq!(c.ch, 0.0);
    }

    #[test]
    fn newton_from_any_guess_finds_the_static_root() {
        let p = params();
        for guess in [0.0, 1e-3, 0.05, 0.5, 3.0, f64::NAN] {
            let li = solve_inflow(&p, 0.0, 0.0, guess);
            // The stopping rule's bound (NEWTON_STEP_TOLERANCE): error < 5·(1e-6)².
            let err = (li - static_inflow(&p)).abs();
            assert!(err < 1e-11, "guess {guess}: {li}, error {err}");
        }
    }

    #[test]
    fn solution_satisfies_eq19_in_forward_flight_and_descent() {
        let p = params();
        for (lc, mu) in [
            (0.0, 0.1),
            (0.05, 0.2),
            (-0.03, 0.05),
            (-0.2, 0.0),
            (0.1, 0.0),
            (-0.02, 0.3),
        ] {
            let li = solve_inflow(&p, lc, mu, 0.07);
            let (g, _) = residual(&p, li, lc, mu * mu);
            assert!(li >= 0.0);
            assert!(g.abs() < 1e-10, "λc {lc} μ {mu}: λi {li}, residual {g}");
        }
    }

    #[test]
    fn lanes_give_each_lane_the_scalar_answer() {
        // Hover, forward flight, descent, a fast climb (no root), the vortex
        // ring, bad guesses: every lane must be what solve_inflow gives it alone,
        // to the stopping rule's accuracy (both stop within 5·(1e-6)² of the root).
        let p = params();
        let cases = [
            (0.0, 0.0, 0.0781),
            (0.0, 0.1, 0.07),
            (0.05, 0.2, 0.02),
            (-0.03, 0.05, 0.0),
            (-0.2, 0.0, f64::NAN),
            (0.25, 0.0, 0.07),
            (-0.1, 0.01, 3.0),
            (0.1, 0.0, 1e-3),
            (-0.02, 0.3, 0.5),
        ];
        // 70 lanes: more than two 32-lane chunks.
        let lanes: Vec<_> = (0..70).map(|k| cases[k % cases.len()]).collect();
        let lc: Vec<f64> = lanes.iter().map(|c| c.0).collect();
        let mu: Vec<f64> = lanes.iter().map(|c| c.1).collect();
        let mut li: Vec<f64> = lanes.iter().map(|c| c.2).collect();
        solve_inflow_lanes(&p, &lc, &mu, &mut li);
        for (k, &(lc, mu, guess)) in lanes.iter().enumerate() {
            let alone = solve_inflow(&p, lc, mu, guess);
            assert!(
                (li[k] - alone).abs() < 1e-11,
                "lane {k}: {} vs {alone}",
                li[k]
            );
            let (g, _) = residual(&p, li[k], lc, mu * mu);
            assert!(g.abs() < 1e-10 || li[k] == 0.0, "lane {k}: residual {g}");
        }
    }

    #[test]
    fn fast_climb_has_no_induced_inflow() {
        // c1 + c2 λ_c ≤ 0 when λ_c ≥ c1/|c2| = 0.212: no positive root.
        let p = params();
        assert_eq!(solve_inflow(&p, 0.25, 0.0, 0.07), 0.0);
    }

    #[test]
    fn ground_effect_by_hand() {
        // Eq. 20 by hand with R = 0.5969 m.
        let r = 0.5969;
        // At 0.5 R: (2R/0.5R)² = 16 → 0.9926 + 0.03794·16 = 1.59964.
        assert!((ground_effect_factor(r, 0.5 * r) - 1.59964).abs() < 1e-12);
        // At 2 R: (2R/2R)² = 1 → 1.03054.
        assert!((ground_effect_factor(r, 2.0 * r) - 1.03054).abs() < 1e-12);
        // At 100 m: 0.9926 + 0.03794·(1.1938/100)² = 0.99261 < 1 → clamped to 1.
        assert_eq!(ground_effect_factor(r, 100.0), 1.0);
    }
}
