//! Acceptance tests of the wind model (paper Appendix A, docs/design-choices.md §3.14, §4).
//!
//! The expected values are derived here, not taken from the engine: the
//! MIL-F-8785C scales are written out again, the Dryden autocorrelations are
//! checked against a numerical Fourier transform of |H(iω)|², and the
//! simulated turbulence is projected on mean-wind axes built from the
//! configured direction.
//!
//! The Dryden sample-statistics tests run at Δt = 1 ms and 5 ms: an exact
//! discretisation must give the same σ and correlation at both.

use std::f64::consts::PI;

use gauntlet_engine::wind::dryden::{scales, Turbulence, TurbulenceState};
use gauntlet_engine::wind::WindConfig;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const M_PER_FT: f64 = 0.3048;

/// MIL-F-8785C low altitude (docs/design-choices.md §4), written out
/// independently of the engine: (σ_u = σ_v, σ_w) in m/s and (L_u = L_v, L_w) in
/// m, for W20 in m/s and the height above ground in m.
fn mil_f_8785c(w20_m_s: f64, height_m: f64) -> (f64, f64, f64, f64) {
    let h_ft = (height_m / M_PER_FT).clamp(10.0, 1000.0);
    let sigma_w = 0.1 * w20_m_s;
    let sigma_uv = sigma_w / (0.177 + 0.000823 * h_ft).powf(0.4);
    let l_uv_ft = h_ft / (0.177 + 0.000823 * h_ft).powf(1.2);
    (sigma_uv, sigma_w, l_uv_ft * M_PER_FT, h_ft * M_PER_FT)
}

/// Analytic Dryden autocorrelations over σ², at lag τ with T = L/V:
/// first order e^{−τ/T}; second order e^{−τ/T} (1 − τ/(2T)).
fn rho_first_order(tau_over_t: f64) -> f64 {
    (-tau_over_t).exp()
}

fn rho_second_order(tau_over_t: f64) -> f64 {
    (-tau_over_t).exp() * (1.0 - 0.5 * tau_over_t)
}

/// Running sums of x_n² and x_n x_{n−lag} over a stream (zero-mean process,
/// so no mean is removed), with a ring buffer of the last `lag` samples.
struct LagProducts {
    ring: Vec<f64>,
    pos: usize,
    filled: bool,
    sum_sq: f64,
    count: usize,
    sum_lag: f64,
    count_lag: usize,
}

impl LagProducts {
    fn new(lag: usize) -> Self {
        assert!(lag >= 1);
        Self {
            ring: vec![0.0; lag],
            pos: 0,
            filled: false,
            sum_sq: 0.0,
            count: 0,
            sum_lag: 0.0,
            count_lag: 0,
        }
    }

    /// Starts a new, independent record (a new seed) keeping the sums.
    fn restart(&mut self) {
        self.pos = 0;
        self.filled = false;
    }

    fn push(&mut self, x: f64) {
        self.sum_sq += x * x;
        self.count += 1;
        if self.filled {
            self.sum_lag += x * self.ring[self.pos];
            self.count_lag += 1;
        }
        self.ring[self.pos] = x;
        self.pos += 1;
        if self.pos == self.ring.len() {
            self.pos = 0;
            self.filled = true;
        }
    }

    fn variance(&self) -> f64 {
        self.sum_sq / self.count as f64
    }

    fn autocovariance(&self) -> f64 {
        self.sum_lag / self.count_lag as f64
    }
}

/// Simulates 8 seeds × 4500 s of turbulence at 4 m and 50 m/s (T_u = L_u/V
/// ≈ 0.595 s, T_w ≈ 0.08 s) with step `dt`, records it every 5 ms (≪ T, so
/// the sampling adds next to nothing to the estimators' variance) and
/// checks, pooled over seeds:
///
/// - σ_u, σ_v, σ_w within ±3 % of MIL-F-8785C. Standard error of a sample
///   variance is σ² √(c T/D) with c = 2 (u) and 1.25 (v, w) (Bartlett); with
///   D/T_u ≈ 60 500 that is ≤ 0.3 % on σ, so 3 % is ≥ 10 standard errors.
/// - R_u(τ ≈ T_u) within ±5 % of σ_u² e^{−τ/T_u}. Bartlett: Var R̂(T) =
///   1.406 σ⁴ T/D, i.e. 1.31 % of e^{−1}σ², so 5 % is 3.8 standard errors.
/// - R_v(τ ≈ T_v) within ±7 % of σ_v² e^{−1}(1 − 1/2) (Var R̂ = 0.653 σ⁴ T/D:
///   1.8 %, 3.9 standard errors), and R_w(T_w) within ±4 % (D/T_w = 450 000:
///   0.65 %, 6 standard errors). A first-order filter on v, w would give
///   twice these values.
fn check_dryden_statistics(dt: f64) {
    const SEEDS: u64 = 8;
    const DURATION_S: f64 = 4500.0;
    let (w20, height_m, airspeed) = (10.0, 4.0, 50.0);
    let cfg = Turbulence {
        w20_m_s: w20,
        from_deg: 10.0,
        inputs: None,
    };

    let (sigma_uv, sigma_w, l_uv, l_w) = mil_f_8785c(w20, height_m);
    let engine = scales(w20, height_m);
    for (ours, theirs) in [
        (sigma_uv, engine.sigma_u),
        (sigma_uv, engine.sigma_v),
        (sigma_w, engine.sigma_w),
        (l_uv, engine.l_u),
        (l_uv, engine.l_v),
        (l_w, engine.l_w),
    ] {
        assert!(
            (ours - theirs).abs() <= 1e-12 * ours,
            "{ours} vs {theirs} ({engine:?})"
        );
    }

    // Mean-wind axes from the configured direction; the sign of an axis does
    // not change a variance or an autocorrelation.
    let psi = cfg.from_deg.to_radians();
    let axis_u = Vector3::new(psi.cos(), psi.sin(), 0.0);
    let axis_v = Vector3::new(-psi.sin(), psi.cos(), 0.0);

    const RECORD_S: f64 = 0.005;
    let record_every = (RECORD_S / dt).round() as usize;
    assert!(
        (record_every as f64 * dt - RECORD_S).abs() < 1e-12,
        "dt must divide 5 ms"
    );

    let t_uv = l_uv / airspeed;
    let t_w = l_w / airspeed;
    let lag_uv = (t_uv / RECORD_S).round() as usize;
    let lag_w = (t_w / RECORD_S).round() as usize;
    let mut u = LagProducts::new(lag_uv);
    let mut v = LagProducts::new(lag_uv);
    let mut w = LagProducts::new(lag_w);

    let steps = (DURATION_S / dt).round() as usize;
    for seed in 0..SEEDS {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
        let mut state = TurbulenceState::stationary(&cfg, &mut rng);
        u.restart();
        v.restart();
        w.restart();
        for step in 0..steps {
            if step % record_every == 0 {
                let vel = state.velocity_ned(&cfg, height_m);
                u.push(vel.dot(&axis_u));
                v.push(vel.dot(&axis_v));
                w.push(vel.z);
            }
            state.step(&cfg, height_m, airspeed, dt, &mut rng);
        }
    }

    let report = format!(
        "dt = {dt} s: σ_u {:.4} / {sigma_uv:.4}, σ_v {:.4} / {sigma_uv:.4}, σ_w {:.4} / {sigma_w:.4} m/s; \
         R_u/σ² {:.4}, R_v/σ² {:.4}, R_w/σ² {:.4}",
        u.variance().sqrt(),
        v.variance().sqrt(),
        w.variance().sqrt(),
        u.autocovariance() / sigma_uv.powi(2),
        v.autocovariance() / sigma_uv.powi(2),
        w.autocovariance() / sigma_w.powi(2),
    );
    println!("{report}");

    for (name, sample, expected) in [
        ("σ_u", u.variance().sqrt(), sigma_uv),
        ("σ_v", v.variance().sqrt(), sigma_uv),
        ("σ_w", w.variance().sqrt(), sigma_w),
    ] {
        let error = sample / expected - 1.0;
        assert!(
            error.abs() <= 0.03,
            "{name}: {:+.2} % ({report})",
            100.0 * error
        );
    }

    let tau_uv = lag_uv as f64 * RECORD_S;
    let tau_w = lag_w as f64 * RECORD_S;
    for (name, sample, expected, tolerance) in [
        (
            "R_u",
            u.autocovariance(),
            sigma_uv.powi(2) * rho_first_order(tau_uv / t_uv),
            0.05,
        ),
        (
            "R_v",
            v.autocovariance(),
            sigma_uv.powi(2) * rho_second_order(tau_uv / t_uv),
            0.07,
        ),
        (
            "R_w",
            w.autocovariance(),
            sigma_w.powi(2) * rho_second_order(tau_w / t_w),
            0.04,
        ),
    ] {
        let error = sample / expected - 1.0;
        assert!(
            error.abs() <= tolerance,
            "{name} at its lag: {sample:.5} vs {expected:.5}, {:+.2} % ({report})",
            100.0 * error
        );
    }
}

#[test]
fn dryden_sigma_and_autocorrelation_at_1_ms() {
    check_dryden_statistics(0.001);
}

#[test]
fn dryden_sigma_and_autocorrelation_at_5_ms() {
    check_dryden_statistics(0.005);
}

/// R(τ) = ∫_0^∞ |H(iω)|² cos(ωτ) dω (one-sided, ω in rad/s), by Simpson's
/// rule in x = Tω up to x = 4000; the tail beyond is O(1/(a x²)) < 1e-6.
fn autocorrelation_from_filter(h_squared: impl Fn(f64) -> f64, t: f64, tau: f64) -> f64 {
    let (x_max, n) = (4000.0, 2_000_000);
    let dx = x_max / n as f64;
    let mut sum = 0.0;
    for k in 0..=n {
        let x = k as f64 * dx;
        let weight = if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        sum += weight * h_squared(x / t) * (x * tau / t).cos();
    }
    sum * dx / 3.0 / t
}

#[test]
fn dryden_autocorrelations_match_the_shaping_filters() {
    // The expected R_u, R_v used above, checked against the filters of
    // docs/design-choices.md §4: H_u = σ √(2L/(πV)) / (1 + Ts),
    // H_v = σ √(L/(πV)) (1 + √3 Ts) / (1 + Ts)², T = L/V.
    let (sigma, l, airspeed) = (1.7, 67.0, 30.0);
    let t = l / airspeed;
    let h_u_sq = |omega: f64| {
        let x2 = (t * omega).powi(2);
        sigma * sigma * 2.0 * l / (PI * airspeed) / (1.0 + x2)
    };
    let h_v_sq = |omega: f64| {
        let x2 = (t * omega).powi(2);
        sigma * sigma * l / (PI * airspeed) * (1.0 + 3.0 * x2) / (1.0 + x2).powi(2)
    };
    for tau_over_t in [0.25, 1.0, 2.0, 3.0] {
        let tau = tau_over_t * t;
        let r_u = autocorrelation_from_filter(h_u_sq, t, tau) / (sigma * sigma);
        let r_v = autocorrelation_from_filter(h_v_sq, t, tau) / (sigma * sigma);
        assert!(
            (r_u - rho_first_order(tau_over_t)).abs() < 1e-4,
            "τ/T {tau_over_t}: R_u {r_u}"
        );
        assert!(
            (r_v - rho_second_order(tau_over_t)).abs() < 1e-4,
            "τ/T {tau_over_t}: R_v {r_v}"
        );
    }
    // R_v crosses zero at τ = 2T, which a first-order filter never does.
    assert_eq!(rho_second_order(2.0), 0.0);
}

#[test]
fn paper_wind_time_history() {
    // Paper §4: steady 1 m/s and shear 10 m/s (at 20 ft), both from 70°;
    // gusts u 5 m/s at 50 s for 10 s, v 4 m/s at 100 s for 20 s, w 2 m/s at
    // 162 s for 30 s. At 50 m (164.04 ft) the shear is
    // 10 ln(164.04/0.15)/ln(20/0.15) = 10 × 6.99724/4.89285 = 14.3009 m/s.
    let wind = WindConfig::paper();
    wind.validate().unwrap();
    let height_m = 50.0;
    let speed = 1.0 + 14.3009;
    let psi = 70.0f64.to_radians();
    let mean = Vector3::new(-speed * psi.cos(), -speed * psi.sin(), 0.0);
    for (t, gust) in [
        (0.0, Vector3::zeros()),
        (50.0, Vector3::zeros()),
        (55.0, Vector3::new(5.0, 0.0, 0.0)),
        (52.5, Vector3::new(2.5, 0.0, 0.0)),
        (60.0, Vector3::zeros()),
        (110.0, Vector3::new(0.0, 4.0, 0.0)),
        (177.0, Vector3::new(0.0, 0.0, 2.0)),
        (192.0, Vector3::zeros()),
    ] {
        let got = wind.mean_wind_ned(height_m, t);
        assert!((got - (mean + gust)).amax() < 1e-3, "t = {t} s: {got:?}");
    }

    // A.1: the total adds the turbulence of the run's state.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut turbulence = TurbulenceState::stationary(&wind.turbulence, &mut rng);
    turbulence.step(&wind.turbulence, height_m, 12.0, 0.01, &mut rng);
    let gust_free = wind.air_velocity_ned(&turbulence, height_m, 80.0) - mean;
    let expected = turbulence.velocity_ned(&wind.turbulence, height_m);
    assert!((gust_free - expected).amax() < 1e-3);
    assert!(expected.norm() > 0.0);
}
