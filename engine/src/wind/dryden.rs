//! Dryden turbulence, MIL-F-8785C low altitude (eq. A.5, docs/design-choices.md §4).
//!
//! Intensities and scale lengths ([`scales`]), with h the height above
//! ground in feet clamped to [10, 1000] ft:
//!
//! - σ_w = 0.1 W20 (A.5a); σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4 (A.5b);
//! - L_w = h; L_u = L_v = h / (0.177 + 0.000823 h)^1.2.
//!
//! Shaping filters (V = airspeed, floored at 1 m/s):
//!
//! - H_u(s) = σ_u √(2L_u/(πV)) / (1 + (L_u/V) s)
//! - H_v(s), H_w(s) = σ √(L/(πV)) (1 + √3 (L/V) s) / (1 + (L/V) s)²
//!
//! # Exact discretisation
//!
//! Each filter is simulated in a state normalised by its stationary standard
//! deviation, and stepped with its exact transition and noise covariance
//! (docs/design-choices.md §4), so the output variance is σ² and the
//! correlation is the Dryden one whatever the step Δt. With T = L/V and
//! r = Δt/T:
//!
//! - first order (u): `s ← e^{−r} s + √(1 − e^{−2r}) n`, output `σ_u s`, whose
//!   autocorrelation is R_u(τ) = σ_u² e^{−τ/T};
//! - second order (v, w): `T ẋ = M x + noise` with M = [[0, 1], [−1, −2]]
//!   has the transfer functions 1/(1+Ts)² to x1 and Ts/(1+Ts)² to x2, so
//!   x1 + √3 x2 has the Dryden shape. Its stationary covariance is a multiple
//!   of I (M + Mᵀ + diag(0, 4) = 0), so with unit-variance states the exact
//!   step is `s ← A s + chol(I − A Aᵀ) n`, A = e^{Mr} = e^{−r} [[1+r, r],
//!   [−r, 1−r]] (M + I is nilpotent), and the output `σ (s1 + √3 s2)/2` has
//!   variance σ² and R(τ) = σ² e^{−τ/T} (1 − τ/(2T)).
//!
//! Because the states are normalised, σ and L may change with height and
//! airspeed from one step to the next and the process stays well scaled.
//!
//! # Axes
//!
//! The filters give u, v, w in mean-wind axes of the turbulence's own
//! direction ([`Turbulence::from_deg`]): u horizontal along the flow (toward
//! where a wind from `from_deg` blows, the sign convention of eq. A.3), v
//! horizontal 90° to the right of u seen from above, w down, so (u, v, w) is
//! right-handed like NED. [`TurbulenceState::velocity_ned`] rotates them into
//! NED.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::turbulence_inputs::{Bridge, TurbulenceInputs};
use super::{toward_unit_ned, M_PER_FT};
use crate::config_error::{finite, non_negative};
use crate::ConfigError;

/// Lowest height of the MIL-F-8785C low-altitude model (ft); below it the
/// scales are those at 10 ft.
pub const MIN_HEIGHT_FT: f64 = 10.0;
/// Highest height of the low-altitude model (ft); above it the scales are
/// those at 1000 ft.
pub const MAX_HEIGHT_FT: f64 = 1000.0;
/// Airspeed floor of the shaping filters (m/s): a hovering vehicle still sees
/// turbulence that evolves in time.
pub const MIN_AIRSPEED_M_S: f64 = 1.0;

const SQRT_3: f64 = 1.732_050_807_568_877_2;

/// Dryden turbulence parameters (eq. A.5). `Default` (W20 = 0) is no
/// turbulence.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Turbulence {
    /// Wind speed W20 at 20 ft above ground (m/s, ≥ 0); 0 turns turbulence off.
    pub w20_m_s: f64,
    /// Direction the turbulence's mean wind comes FROM (degrees clockwise
    /// from north): orients the u, v axes.
    pub from_deg: f64,
    /// The given slow part of the noise (a rare-event run's inputs;
    /// [`TurbulenceInputs`]); absent: all of it from the stream.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inputs: Option<TurbulenceInputs>,
}

impl Turbulence {
    /// Whether there is any turbulence (W20 > 0).
    pub fn is_enabled(&self) -> bool {
        self.w20_m_s > 0.0
    }

    /// Checks `w20_m_s` ≥ 0, `from_deg` finite and, when given, the
    /// inputs: `block_steps` ≥ 1 and every normal finite.
    pub fn validate(&self) -> Result<(), ConfigError> {
        non_negative("w20_m_s", self.w20_m_s)?;
        finite("from_deg", self.from_deg)?;
        if let Some(inputs) = &self.inputs {
            if inputs.block_steps == 0 {
                return Err(ConfigError::new(
                    "inputs.block_steps",
                    "a block needs at least one turbulence step, got 0",
                ));
            }
            for (c, &z) in inputs.initial.iter().enumerate() {
                finite(&format!("inputs.initial[{c}]"), z)?;
            }
            for (j, block) in inputs.blocks.iter().enumerate() {
                for (c, &z) in block.iter().enumerate() {
                    finite(&format!("inputs.blocks[{j}][{c}]"), z)?;
                }
            }
        }
        Ok(())
    }
}

/// Turbulence intensities (m/s) and scale lengths (m) at one height
/// (MIL-F-8785C low altitude, eq. A.5, docs/design-choices.md §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenScales {
    /// Standard deviation σ_u of the longitudinal component (m/s).
    pub sigma_u: f64,
    /// Standard deviation σ_v of the lateral component (m/s).
    pub sigma_v: f64,
    /// Standard deviation σ_w of the vertical component (m/s).
    pub sigma_w: f64,
    /// Scale length L_u (m).
    pub l_u: f64,
    /// Scale length L_v (m).
    pub l_v: f64,
    /// Scale length L_w (m).
    pub l_w: f64,
}

/// Dryden intensities and scale lengths for W20 = `w20_m_s` (m/s) at
/// `height_agl_m` (m above ground; used in feet, clamped to [10, 1000] ft).
/// At 100 m and W20 = 10 m/s: σ_u ≈ 1.38 m/s, L_u ≈ 263 m.
pub fn scales(w20_m_s: f64, height_agl_m: f64) -> DrydenScales {
    let h_ft = (height_agl_m / M_PER_FT).clamp(MIN_HEIGHT_FT, MAX_HEIGHT_FT);
    // (0.177 + 0.000823 h)^0.4; the scale lengths use its cube, ^1.2.
    let p = (0.177 + 0.000823 * h_ft).powf(0.4);
    let sigma_w = 0.1 * w20_m_s; // A.5a
    let sigma_u = sigma_w / p; // A.5b
    let l_u = h_ft / (p * p * p) * M_PER_FT;
    DrydenScales {
        sigma_u,
        sigma_v: sigma_u,
        sigma_w,
        l_u,
        l_v: l_u,
        l_w: h_ft * M_PER_FT,
    }
}

/// The Dryden filter states of one run, each normalised to unit stationary
/// variance (see the module docs). `Default` is all zero: still air that
/// builds up over a few correlation times; [`TurbulenceState::stationary`]
/// starts in the stationary distribution instead.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TurbulenceState {
    /// First-order u filter.
    u: f64,
    /// Second-order v filter.
    v: [f64; 2],
    /// Second-order w filter.
    w: [f64; 2],
    /// Where the given noise stands ([`Turbulence::inputs`]).
    bridge: Bridge,
}

impl TurbulenceState {
    /// A state drawn from the stationary distribution (N(0, I) for the
    /// normalised states, whatever the height and airspeed), so the
    /// turbulence has its full intensity from t = 0. Draws five normals from
    /// `rng` (or takes the given ones, [`Turbulence::inputs`]), or nothing
    /// when turbulence is off.
    pub fn stationary<R: Rng + ?Sized>(cfg: &Turbulence, rng: &mut R) -> Self {
        if !cfg.is_enabled() {
            return Self::default();
        }
        let n: [f64; 5] = match &cfg.inputs {
            Some(given) => given.initial,
            None => std::array::from_fn(|_| StandardNormal.sample(rng)),
        };
        Self {
            u: n[0],
            v: [n[1], n[2]],
            w: [n[3], n[4]],
            bridge: Bridge::default(),
        }
    }

    /// Advances the Dryden filters by `dt` (s) at `height_agl_m` (m above
    /// ground) and airspeed `airspeed_m_s` (m/s, floored at 1 m/s), with the
    /// exact discretisation of the module docs. Draws five standard normals
    /// from `rng` (u, v1, v2, w1, w2), conditioned on the given block sums
    /// when there are [`Turbulence::inputs`]; draws nothing and does nothing
    /// when turbulence is off or `dt` is not > 0.
    pub fn step<R: Rng + ?Sized>(
        &mut self,
        cfg: &Turbulence,
        height_agl_m: f64,
        airspeed_m_s: f64,
        dt: f64,
        rng: &mut R,
    ) {
        if !cfg.is_enabled() || dt.is_nan() || dt <= 0.0 {
            return;
        }
        let s = scales(cfg.w20_m_s, height_agl_m);
        let distance_m = airspeed_m_s.max(MIN_AIRSPEED_M_S) * dt;
        let r_uv = distance_m / s.l_u; // L_v = L_u
        let r_w = distance_m / s.l_w;

        let n: [f64; 5] = match &cfg.inputs {
            Some(given) => self.bridge.next(given, rng),
            None => std::array::from_fn(|_| StandardNormal.sample(rng)),
        };

        // First order: s ← e^{−r} s + √(1 − e^{−2r}) n.
        let decay_uv = (-r_uv).exp();
        self.u = decay_uv * self.u + (-(-2.0 * r_uv).exp_m1()).sqrt() * n[0];

        self.v = SecondOrderStep::new(r_uv, decay_uv).advance(self.v, n[1], n[2]);
        self.w = SecondOrderStep::new(r_w, (-r_w).exp()).advance(self.w, n[3], n[4]);
    }

    /// The current turbulence velocity in NED (m/s) at `height_agl_m` (m
    /// above ground): the normalised states scaled by that height's σ and
    /// rotated from mean-wind axes into NED. Zero when turbulence is off.
    pub fn velocity_ned(&self, cfg: &Turbulence, height_agl_m: f64) -> Vector3<f64> {
        self.velocity_ned_toward(cfg, height_agl_m, &toward_unit_ned(cfg.from_deg))
    }

    /// [`Self::velocity_ned`] with the mean-wind axis e_u given (the unit
    /// vector toward which `cfg.from_deg` blows).
    pub fn velocity_ned_toward(
        &self,
        cfg: &Turbulence,
        height_agl_m: f64,
        e_u: &Vector3<f64>,
    ) -> Vector3<f64> {
        if !cfg.is_enabled() {
            return Vector3::zeros();
        }
        let s = scales(cfg.w20_m_s, height_agl_m);
        let u = s.sigma_u * self.u;
        let v = s.sigma_v * 0.5 * (self.v[0] + SQRT_3 * self.v[1]);
        let w = s.sigma_w * 0.5 * (self.w[0] + SQRT_3 * self.w[1]);
        // e_v = down × e_u: 90° to the right of e_u.
        let e_v = Vector3::new(-e_u.y, e_u.x, 0.0);
        u * e_u + v * e_v + Vector3::new(0.0, 0.0, w)
    }
}

/// Exact step of the normalised second-order filter over r = VΔt/L:
/// transition A = e^{−r} [[1+r, r], [−r, 1−r]] and the lower Cholesky factor
/// of Q = I − A Aᵀ.
#[derive(Debug, Clone, Copy)]
struct SecondOrderStep {
    r: f64,
    /// e^{−r}.
    decay: f64,
    l11: f64,
    l21: f64,
    l22: f64,
}

impl SecondOrderStep {
    /// Constants for `r` > 0, given `decay` = e^{−r}.
    fn new(r: f64, decay: f64) -> Self {
        // I − A Aᵀ = e^{−2r} [[f, 2r²], [2r², 4r + f]] with
        // f = e^{2r} − 1 − 2r − 2r², which this form keeps accurate for small
        // r where 1 − e^{−2r}(1 + 2r + 2r²) ≈ (4/3) r³ would cancel to noise.
        let f = exp_tail3(2.0 * r);
        let sqrt_f = f.sqrt();
        let (l11, l21, l22) = if sqrt_f > 0.0 {
            let l21 = 2.0 * r * r / sqrt_f;
            (sqrt_f, l21, (4.0 * r + f - l21 * l21).max(0.0).sqrt())
        } else {
            (0.0, 0.0, (4.0 * r).sqrt())
        };
        Self {
            r,
            decay,
            l11: decay * l11,
            l21: decay * l21,
            l22: decay * l22,
        }
    }

    /// `A s + L n` with n = (n1, n2) two standard normals.
    fn advance(&self, s: [f64; 2], n1: f64, n2: f64) -> [f64; 2] {
        let r = self.r;
        [
            self.decay * ((1.0 + r) * s[0] + r * s[1]) + self.l11 * n1,
            self.decay * (-r * s[0] + (1.0 - r) * s[1]) + self.l21 * n1 + self.l22 * n2,
        ]
    }
}

/// e^x − 1 − x − x²/2 for x ≥ 0, accurate for small x (series below 1).
fn exp_tail3(x: f64) -> f64 {
    if x >= 1.0 {
        return x.exp_m1() - x - 0.5 * x * x;
    }
    let mut term = x * x * x / 6.0;
    let mut sum = term;
    let mut k = 3.0;
    loop {
        k += 1.0;
        term *= x / k;
        if term <= f64::EPSILON * sum {
            return sum + term;
        }
        sum += term;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngCore, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const PAPER: Turbulence = Turbulence {
        w20_m_s: 10.0,
        from_deg: 10.0,
        inputs: None,
    };

    #[test]
    fn scales_at_100_m_match_the_design_values() {
        // docs/design-choices.md §4: at 100 m, σ_u 1.38 m/s, L_u 263 m (W20 = 10 m/s).
        let s = scales(10.0, 100.0);
        assert!((s.sigma_u - 1.38).abs() < 0.01, "{s:?}");
        assert!((s.l_u - 263.0).abs() < 1.0, "{s:?}");
        assert_eq!(s.sigma_v, s.sigma_u);
        assert_eq!(s.l_v, s.l_u);
        assert!((s.sigma_w - 1.0).abs() < 1e-12, "σ_w = 0.1 W20: {s:?}");
        assert!((s.l_w - 100.0).abs() < 1e-9, "L_w = h: {s:?}");
        // σ scale with W20, lengths do not.
        let s3 = scales(3.0, 100.0);
        assert!((s3.sigma_u - 0.3 * s.sigma_u).abs() < 1e-12);
        assert_eq!(s3.l_u, s.l_u);
    }

    #[test]
    fn scales_clamp_the_height_to_10_and_1000_ft() {
        let low = scales(10.0, 3.048);
        // Hand value at 10 ft: 0.177 + 0.00823 = 0.18523; 0.18523^0.4 = 0.50943,
        // σ_u = 1/0.50943 = 1.9630 m/s; 0.18523^1.2 = 0.13221, L_u = 75.64 ft = 23.05 m.
        assert!((low.sigma_u - 1.9630).abs() < 1e-3, "{low:?}");
        assert!((low.l_u - 23.05).abs() < 0.01, "{low:?}");
        assert!((low.l_w - 3.048).abs() < 1e-12, "{low:?}");
        for h in [3.0, 1.0, 0.0, -20.0] {
            assert_eq!(scales(10.0, h), low, "h = {h} m");
        }
        let high = scales(10.0, 304.8);
        for h in [305.0, 1000.0, 1e5] {
            assert_eq!(scales(10.0, h), high, "h = {h} m");
        }
        assert!((high.l_w - 304.8).abs() < 1e-9);
        // Inside the range the lengths grow with height.
        assert!(scales(10.0, 50.0).l_u > low.l_u && scales(10.0, 50.0).l_u < high.l_u);
    }

    /// e^{M r} by its Taylor series, M = [[0, 1], [−1, −2]]: independent of
    /// the closed form e^{−r} [[1+r, r], [−r, 1−r]].
    fn expm_taylor(r: f64) -> [[f64; 2]; 2] {
        let m = [[0.0, r], [-r, -2.0 * r]];
        let mut sum = [[1.0, 0.0], [0.0, 1.0]];
        let mut term = sum;
        for k in 1..60 {
            let mut next = [[0.0; 2]; 2];
            for i in 0..2 {
                for j in 0..2 {
                    next[i][j] = (term[i][0] * m[0][j] + term[i][1] * m[1][j]) / k as f64;
                }
            }
            term = next;
            for i in 0..2 {
                for j in 0..2 {
                    sum[i][j] += term[i][j];
                }
            }
        }
        sum
    }

    fn transition(step: &SecondOrderStep) -> [[f64; 2]; 2] {
        let (d, r) = (step.decay, step.r);
        [[d * (1.0 + r), d * r], [-d * r, d * (1.0 - r)]]
    }

    #[test]
    fn second_order_transition_is_the_matrix_exponential() {
        for r in [1e-6, 0.01, 0.3, 1.0, 4.0] {
            let a = transition(&SecondOrderStep::new(r, (-r).exp()));
            let e = expm_taylor(r);
            for i in 0..2 {
                for j in 0..2 {
                    assert!((a[i][j] - e[i][j]).abs() < 1e-12, "r = {r}: {a:?} vs {e:?}");
                }
            }
        }
    }

    #[test]
    fn second_order_noise_keeps_unit_stationary_variance() {
        // A Aᵀ + L Lᵀ = I (stationary covariance I is kept), also for the tiny
        // r of a 1 ms step at 1 m/s and L = 305 m, where the naive I − A Aᵀ
        // cancels; and L Lᵀ matches the naive form where that is accurate.
        for r in [3e-6, 1e-4, 0.01, 0.3, 1.0, 2.5, 20.0] {
            let st = SecondOrderStep::new(r, (-r).exp());
            let a = transition(&st);
            let l = [[st.l11, 0.0], [st.l21, st.l22]];
            for i in 0..2 {
                for j in 0..2 {
                    let aat = a[i][0] * a[j][0] + a[i][1] * a[j][1];
                    let llt = l[i][0] * l[j][0] + l[i][1] * l[j][1];
                    let identity = if i == j { 1.0 } else { 0.0 };
                    assert!((aat + llt - identity).abs() < 1e-14, "r = {r} ({i},{j})");
                    if r >= 0.01 {
                        assert!(((identity - aat) - llt).abs() < 1e-12, "r = {r}");
                    }
                }
            }
            // Q11 ≈ (4/3) r³ for small r: the leading term of the exact form.
            if r < 1e-3 {
                let q11 = st.l11 * st.l11;
                assert!(
                    (q11 / (4.0 / 3.0 * r.powi(3)) - 1.0).abs() < 1e-2,
                    "r = {r}"
                );
            }
        }
    }

    #[test]
    fn second_order_noise_is_the_van_loan_integral() {
        // In time units of T, T ẋ = M x + g n with g = (0, 2) keeps Cov = I
        // (M + Mᵀ + g gᵀ = 0), and the noise of a step r is
        // Q = ∫_0^r e^{Ms} g gᵀ e^{Mᵀs} ds, here by Simpson's rule.
        for r in [0.05, 0.5, 2.0] {
            let n = 2000;
            let h = r / n as f64;
            let mut q = [[0.0; 2]; 2];
            for k in 0..=n {
                let e = expm_taylor(k as f64 * h);
                let col = [2.0 * e[0][1], 2.0 * e[1][1]]; // e^{Ms} g
                let weight = if k == 0 || k == n {
                    1.0
                } else if k % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                for i in 0..2 {
                    for j in 0..2 {
                        q[i][j] += weight * h / 3.0 * col[i] * col[j];
                    }
                }
            }
            let st = SecondOrderStep::new(r, (-r).exp());
            let llt = [
                [st.l11 * st.l11, st.l11 * st.l21],
                [st.l21 * st.l11, st.l21 * st.l21 + st.l22 * st.l22],
            ];
            for i in 0..2 {
                for j in 0..2 {
                    assert!(
                        (q[i][j] - llt[i][j]).abs() < 1e-10,
                        "r = {r}: {q:?} vs {llt:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn exp_tail3_is_accurate_on_both_branches() {
        // e^x − 1 − x − x²/2 = x³/6 + x⁴/24 + ...
        let x: f64 = 1e-3;
        let series = x.powi(3) / 6.0 + x.powi(4) / 24.0 + x.powi(5) / 120.0 + x.powi(6) / 720.0;
        assert!((exp_tail3(x) / series - 1.0).abs() < 1e-12);
        // Continuous where the branches meet (x = 1): e − 2.5 = 0.218281828...
        assert!((exp_tail3(1.0 - 1e-12) - 0.218_281_828_459_045).abs() < 1e-11);
        assert!((exp_tail3(1.0) - 0.218_281_828_459_045).abs() < 1e-14);
        assert_eq!(exp_tail3(0.0), 0.0);
    }

    #[test]
    fn turbulence_off_draws_nothing_and_is_zero() {
        let off = Turbulence {
            w20_m_s: 0.0,
            from_deg: 10.0,
            inputs: None,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut state = TurbulenceState::stationary(&off, &mut rng);
        for _ in 0..100 {
            state.step(&off, 50.0, 12.0, 0.01, &mut rng);
        }
        assert_eq!(state, TurbulenceState::default());
        assert_eq!(state.velocity_ned(&off, 50.0), Vector3::zeros());
        assert_eq!(rng.next_u64(), ChaCha8Rng::seed_from_u64(1).next_u64());
    }

    #[test]
    fn zero_step_changes_nothing_and_draws_nothing() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let state = TurbulenceState::stationary(&PAPER, &mut rng);
        let mut stepped = state.clone();
        let mut rng_after = rng.clone();
        stepped.step(&PAPER, 50.0, 12.0, 0.0, &mut rng_after);
        assert_eq!(stepped, state);
        assert_eq!(rng_after.next_u64(), rng.next_u64());
    }

    #[test]
    fn given_inputs_set_the_initial_state_and_the_block_sums() {
        use crate::wind::turbulence_inputs::TurbulenceInputs;
        let z: Vec<f64> = (0..TurbulenceInputs::dimension(2))
            .map(|i| 0.3 * i as f64 - 1.0)
            .collect();
        let cfg = Turbulence {
            inputs: Some(TurbulenceInputs::from_normals(&z, 3)),
            ..PAPER
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let s0 = TurbulenceState::stationary(&cfg, &mut rng);
        assert_eq!([s0.u, s0.v[0], s0.v[1], s0.w[0], s0.w[1]], z[..5]);
        // The first-order filter's noise over block 0 sums to √3 z_5 (u's
        // input of block 0): recover each step's noise from the state's update.
        let (h, v, dt) = (100.0, 5.0, 0.01);
        let r = v * dt / scales(10.0, h).l_u;
        let (a, b) = ((-r).exp(), (-(-2.0 * r).exp_m1()).sqrt());
        for seed in [2, 3] {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut s = s0.clone();
            let mut sum = 0.0;
            for _ in 0..3 {
                let before = s.u;
                s.step(&cfg, h, v, dt, &mut rng);
                sum += (s.u - a * before) / b;
            }
            assert!(
                (sum - 3f64.sqrt() * z[5]).abs() < 1e-9,
                "seed {seed}: {sum}"
            );
        }
    }

    #[test]
    fn same_seed_same_turbulence() {
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut state = TurbulenceState::stationary(&PAPER, &mut rng);
            for k in 0..1000 {
                state.step(&PAPER, 0.1 * k as f64, 12.0, 0.01, &mut rng);
            }
            state.velocity_ned(&PAPER, 100.0)
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }

    #[test]
    fn velocity_is_rotated_from_mean_wind_axes() {
        let cfg = Turbulence {
            w20_m_s: 10.0,
            from_deg: 0.0,
            inputs: None,
        };
        let s = scales(10.0, 100.0);
        // From the north: u along the flow = south (−x), v to its right = west (−y).
        let state = TurbulenceState {
            u: 1.0,
            ..Default::default()
        };
        let v = state.velocity_ned(&cfg, 100.0);
        assert!(
            (v - Vector3::new(-s.sigma_u, 0.0, 0.0)).amax() < 1e-12,
            "{v:?}"
        );
        let state = TurbulenceState {
            v: [1.0, 1.0],
            ..Default::default()
        };
        let v = state.velocity_ned(&cfg, 100.0);
        let lateral = s.sigma_v * (1.0 + SQRT_3) / 2.0;
        assert!(
            (v - Vector3::new(0.0, -lateral, 0.0)).amax() < 1e-12,
            "{v:?}"
        );
        let state = TurbulenceState {
            w: [0.0, 2.0],
            ..Default::default()
        };
        let v = state.velocity_ned(&cfg, 100.0);
        assert!(
            (v - Vector3::new(0.0, 0.0, s.sigma_w * SQRT_3)).amax() < 1e-12,
            "{v:?}"
        );
        // From the east (90°): u toward the west (−y), v toward the north (+x).
        let cfg = Turbulence {
            w20_m_s: 10.0,
            from_deg: 90.0,
            inputs: None,
        };
        let state = TurbulenceState {
            u: 1.0,
            v: [2.0, 0.0],
            w: [0.0; 2],
            bridge: Bridge::default(),
        };
        let v = state.velocity_ned(&cfg, 100.0);
        let expected = Vector3::new(s.sigma_v, -s.sigma_u, 0.0);
        assert!((v - expected).amax() < 1e-12, "{v:?}");
    }

    #[test]
    fn states_stay_unit_variance_when_height_and_airspeed_change() {
        // The normalised states keep N(0, 1) marginals when L/V jumps every
        // step (here between 10 ft and 1000 ft, 1 and 40 m/s). The u and v
        // states decorrelate over ≈ 1.2 s (T ≈ 0.58 s every other step, 305 s
        // in between), so 10⁴ s hold ≈ 8700 correlation times: the sample
        // variance has a standard error of ≈ 1.5 %, and 6 % is 4 of them.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut state = TurbulenceState::stationary(&PAPER, &mut rng);
        let mut sum_sq = [0.0; 5];
        let n = 1_000_000;
        for k in 0..n {
            let (h, v) = if k % 2 == 0 {
                (2.0, 40.0)
            } else {
                (400.0, 1.0)
            };
            state.step(&PAPER, h, v, 0.01, &mut rng);
            let x = [state.u, state.v[0], state.v[1], state.w[0], state.w[1]];
            for (acc, x) in sum_sq.iter_mut().zip(x) {
                *acc += x * x;
            }
        }
        for (i, acc) in sum_sq.iter().enumerate() {
            let var = acc / n as f64;
            assert!((var - 1.0).abs() < 0.06, "state {i}: variance {var}");
        }
    }

    #[test]
    fn validate_names_the_field() {
        PAPER.validate().unwrap();
        Turbulence::default().validate().unwrap();
        let err = Turbulence {
            w20_m_s: -1.0,
            from_deg: 0.0,
            inputs: None,
        }
        .validate()
        .unwrap_err();
        assert_eq!(err.field, "w20_m_s");
        assert!(err.message.contains(">= 0"), "{err}");
        let err = Turbulence {
            w20_m_s: f64::NAN,
            from_deg: 0.0,
            inputs: None,
        }
        .validate()
        .unwrap_err();
        assert_eq!(err.field, "w20_m_s");
        assert!(err.message.contains("finite"), "{err}");
        let err = Turbulence {
            w20_m_s: 1.0,
            from_deg: f64::NAN,
            inputs: None,
        }
        .validate()
        .unwrap_err();
        assert_eq!(err.field, "from_deg");
        let inputs = TurbulenceInputs::from_normals(&[0.5; 15], 20);
        let with = |inputs: TurbulenceInputs| Turbulence {
            inputs: Some(inputs),
            ..PAPER
        };
        with(inputs.clone()).validate().unwrap();
        let mut bad = inputs.clone();
        bad.blocks[1][3] = f64::INFINITY;
        let err = with(bad).validate().unwrap_err();
        assert_eq!(err.field, "inputs.blocks[1][3]");
        assert!(err.message.contains("finite"), "{err}");
        let mut bad = inputs.clone();
        bad.initial[0] = f64::NAN;
        assert_eq!(with(bad).validate().unwrap_err().field, "inputs.initial[0]");
        let mut bad = inputs;
        bad.block_steps = 0;
        assert_eq!(
            with(bad).validate().unwrap_err().field,
            "inputs.block_steps"
        );
    }
}
