//! Vertical navigation filter (ours; the paper feeds raw measurements to the
//! controller, docs/design-choices.md §2 gives only the sensors' noise).
//!
//! Why: the inner loop's composite error e_c carries the altitude measurement
//! noise multiplied by λ_s k_s (eq. 31, Table 1: 6 × 0.6), ≈ 0.36 m/s at the
//! nominal 0.1 m, which is larger than the error the adaptive laws should
//! learn from. The disturbance observer's tanh(e_c/ε_e) then switches between
//! ±D̂_M every period (≈ ±650 N of collective thrust in S3) and the
//! e-modification leaks on noise. A flight computer would not difference raw
//! GNSS altitude either: it fuses it with a model of the vertical
//! acceleration. This is that filter, a two-state Kalman filter on [z, ż]
//! driven by the controller's own acceleration model
//! z̈ = g − F_T cos φ cos θ / m + Û_z (eqs. 24–25 with the inner loop's
//! uncertainty estimate, eq. 74c), so it lags only by what Û_z misses.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use crate::config_error::{non_negative, positive, ConfigError};

/// Settings of the vertical navigation filter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavigationConfig {
    /// Filter z and ż before the inner loop (false: raw measurements, as the paper).
    pub enabled: bool,
    /// 1σ of the acceleration the model misses, as white noise \[m/s²\]
    /// (process noise). Ours: 2 m/s², the order of the turbulence-driven
    /// vertical accelerations left after Û_z in S3.
    pub accel_sigma_m_s2: f64,
    /// 1σ of the altitude measurement the filter assumes \[m\] (the sensor's
    /// datasheet value, docs/design-choices.md §2: 0.1 m), whatever the
    /// flight's actual noise.
    pub position_sigma_m: f64,
    /// 1σ of the vertical-speed measurement the filter assumes \[m/s\]
    /// (docs/design-choices.md §2: 0.05).
    pub velocity_sigma_m_s: f64,
}

impl Default for NavigationConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            accel_sigma_m_s2: 2.0,
            position_sigma_m: 0.1,
            velocity_sigma_m_s: 0.05,
        }
    }
}

impl NavigationConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        non_negative("accel_sigma_m_s2", self.accel_sigma_m_s2)?;
        positive("position_sigma_m", self.position_sigma_m)?;
        positive("velocity_sigma_m_s", self.velocity_sigma_m_s)?;
        Ok(())
    }
}

/// Kalman filter on x = [z, ż] (NED, positive down).
#[derive(Debug, Clone)]
pub struct VerticalFilter {
    cfg: NavigationConfig,
    x: Vector2<f64>,
    p: Matrix2<f64>,
    started: bool,
}

impl VerticalFilter {
    /// A filter that starts at its first measurement.
    pub fn new(cfg: &NavigationConfig) -> Self {
        Self {
            cfg: cfg.clone(),
            x: Vector2::zeros(),
            p: Matrix2::zeros(),
            started: false,
        }
    }

    /// Predicts over `dt` with the modelled vertical acceleration `accel`
    /// (z̈, m/s², positive down), then updates with the measured z and ż;
    /// returns the filtered (z, ż). Without the filter enabled, returns the
    /// measurement.
    pub fn update(&mut self, accel: f64, dt: f64, z_meas: f64, z_rate_meas: f64) -> (f64, f64) {
        if !self.cfg.enabled {
            return (z_meas, z_rate_meas);
        }
        let rp = self.cfg.position_sigma_m.powi(2);
        let rv = self.cfg.velocity_sigma_m_s.powi(2);
        if !self.started {
            self.x = Vector2::new(z_meas, z_rate_meas);
            self.p = Matrix2::new(rp, 0.0, 0.0, rv);
            self.started = true;
            return (z_meas, z_rate_meas);
        }
        // Constant-acceleration-input model with white acceleration noise q.
        let f = Matrix2::new(1.0, dt, 0.0, 1.0);
        let q = self.cfg.accel_sigma_m_s2.powi(2);
        #[rustfmt::skip]
        let qm = Matrix2::new(
            q * dt.powi(3) / 3.0, q * dt * dt / 2.0,
            q * dt * dt / 2.0,    q * dt,
        );
        self.x = f * self.x + Vector2::new(0.5 * dt * dt, dt) * accel;
        self.p = f * self.p * f.transpose() + qm;
        // Both states are measured (H = I), noises independent.
        let s = self.p + Matrix2::new(rp, 0.0, 0.0, rv);
        if let Some(s_inv) = s.try_inverse() {
            let k = self.p * s_inv;
            let innovation = Vector2::new(z_meas, z_rate_meas) - self.x;
            self.x += k * innovation;
            // Joseph form keeps P symmetric positive definite.
            let i_k = Matrix2::identity() - k;
            self.p =
                i_k * self.p * i_k.transpose() + k * Matrix2::new(rp, 0.0, 0.0, rv) * k.transpose();
        }
        (self.x[0], self.x[1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    /// A vertical motion with white acceleration noise of σ_a exactly as the
    /// filter models it, measured with σ_p and σ_v: a consistent filter's
    /// errors have the variance its own P predicts, and are below the
    /// measurement noise.
    #[test]
    fn errors_match_the_filters_own_covariance_and_beat_the_raw_measurement() {
        let cfg = NavigationConfig {
            enabled: true,
            accel_sigma_m_s2: 2.0,
            position_sigma_m: 0.1,
            velocity_sigma_m_s: 0.05,
        };
        let dt = 0.01;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut f = VerticalFilter::new(&cfg);
        let (mut z, mut w) = (-50.0, 0.0);
        let (mut se_z, mut se_w, mut p_z, mut p_w, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for k in 0..200_000 {
            // Known acceleration (the model's input) plus white acceleration
            // noise of density σ_a²: over a step its integral adds position and
            // velocity increments with exactly the covariance Q the filter
            // uses, drawn here through Q's Cholesky factor.
            let a_known = 0.5 * (k as f64 * dt * 0.3).sin();
            if k > 0 {
                let u1: f64 = rng.sample(StandardNormal);
                let u2: f64 = rng.sample(StandardNormal);
                let q = 4.0;
                let (q11, q12, q22) = (q * dt.powi(3) / 3.0, q * dt * dt / 2.0, q * dt);
                let l11 = q11.sqrt();
                let l21 = q12 / l11;
                let l22 = (q22 - l21 * l21).sqrt();
                z += w * dt + 0.5 * a_known * dt * dt + l11 * u1;
                w += a_known * dt + l21 * u1 + l22 * u2;
            }
            let zm = z + 0.1 * rng.sample::<f64, _>(StandardNormal);
            let wm = w + 0.05 * rng.sample::<f64, _>(StandardNormal);
            let (ze, we) = f.update(a_known, dt, zm, wm);
            if k > 1000 {
                se_z += (ze - z).powi(2);
                se_w += (we - w).powi(2);
                p_z += f.p[(0, 0)];
                p_w += f.p[(1, 1)];
                n += 1.0;
            }
        }
        let (rms_z, rms_w) = ((se_z / n).sqrt(), (se_w / n).sqrt());
        let (sd_z, sd_w) = ((p_z / n).sqrt(), (p_w / n).sqrt());
        assert!((rms_z / sd_z - 1.0).abs() < 0.05, "z: {rms_z} vs P {sd_z}");
        assert!((rms_w / sd_w - 1.0).abs() < 0.05, "ż: {rms_w} vs P {sd_w}");
        assert!(rms_z < 0.5 * 0.1 && rms_w < 0.05, "{rms_z} {rms_w}");
    }

    #[test]
    fn disabled_passes_the_measurement_through() {
        let cfg = NavigationConfig {
            enabled: false,
            ..NavigationConfig::default()
        };
        let mut f = VerticalFilter::new(&cfg);
        assert_eq!(f.update(3.0, 0.01, -12.5, 0.25), (-12.5, 0.25));
        assert_eq!(f.update(3.0, 0.01, -12.0, 0.5), (-12.0, 0.5));
    }

    #[test]
    fn exact_model_and_measurements_stay_exact() {
        // Constant acceleration known to the filter, noiseless measurements:
        // prediction and measurement agree, so the estimate is the truth.
        let mut f = VerticalFilter::new(&NavigationConfig::default());
        let (a, dt) = (-1.5, 0.01);
        for k in 0..500 {
            let t = k as f64 * dt;
            let (z, w) = (-50.0 + 0.5 * a * t * t, a * t);
            let (ze, we) = f.update(a, dt, z, w);
            assert!((ze - z).abs() < 1e-9 && (we - w).abs() < 1e-9, "k {k}");
        }
    }

    #[test]
    fn bad_settings_name_the_field() {
        let cfg = NavigationConfig {
            position_sigma_m: 0.0,
            ..NavigationConfig::default()
        };
        assert!(cfg
            .validate()
            .unwrap_err()
            .to_string()
            .contains("position_sigma_m"));
    }
}
