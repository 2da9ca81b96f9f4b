//! Outer loop (paper §3.5): PD on horizontal position with an extended state
//! observer (eqs. 66–68), the attitude commands of eq. 69 with saturation, and
//! the second-order attitude command filter (Table 1's ζ, ω_n,
//! docs/design-choices.md §3.9).

use nalgebra::{SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config_error::{positive, ConfigError};

/// Outer-loop law: Table 3's two variants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OuterLaw {
    /// PD with the ESO's disturbance estimate (eq. 68).
    EsoPd,
    /// Plain PD on measured position and velocity (Table 3's baseline).
    Pd,
}

/// Outer-loop gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OuterLoopGains {
    /// K_Px = K_Py (eq. 68). Table 1: 0.2.
    pub kp: [f64; 2],
    /// K_Dx = K_Dy (eq. 68). Table 1: 0.45.
    pub kd: [f64; 2],
    /// ESO bandwidth ω_o \[rad/s\]: λ2 = ω_o on the position error (67a), and
    /// λ1 = 2ω_o, λ0 = ω_o² on the velocity error (67b–c,
    /// docs/design-choices.md §3.9), a double pole at −ω_o. Table 1 is silent
    /// (ours).
    pub eso_bandwidth_rad_s: f64,
    /// Command filter damping ζ (Table 1: 0.6).
    pub filter_zeta: f64,
    /// Command filter natural frequency ω_n \[rad/s\] (Table 1: 8).
    pub filter_omega_n: f64,
    /// Saturation of φ_d and θ_d after eq. 69 \[deg\] (ours).
    pub max_tilt_deg: f64,
}

impl Default for OuterLoopGains {
    fn default() -> Self {
        Self {
            kp: [0.2, 0.2],
            kd: [0.45, 0.45],
            eso_bandwidth_rad_s: 1.0,
            filter_zeta: 0.6,
            filter_omega_n: 8.0,
            max_tilt_deg: 30.0,
        }
    }
}

impl OuterLoopGains {
    /// Checks every gain.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for i in 0..2 {
            positive(&format!("kp[{i}]"), self.kp[i])?;
            positive(&format!("kd[{i}]"), self.kd[i])?;
        }
        positive("eso_bandwidth_rad_s", self.eso_bandwidth_rad_s)?;
        positive("filter_zeta", self.filter_zeta)?;
        positive("filter_omega_n", self.filter_omega_n)?;
        positive("max_tilt_deg", self.max_tilt_deg)?;
        if self.max_tilt_deg >= 90.0 {
            return Err(ConfigError::new("max_tilt_deg", "must be below 90"));
        }
        Ok(())
    }
}

/// Linear ESO (eq. 67, docs/design-choices.md §3.9) on `D` axes at once:
/// the horizontal pair of the outer loop (`Eso<2>`), or the vertical axis
/// the outer safety filter can be given its disturbance from (`Eso<1>`,
/// `[safety] vertical_eso_bandwidth_rad_s`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eso<const D: usize> {
    /// ĥ1: position estimate \[m\].
    pub h1: SVector<f64, D>,
    /// ĥ2: velocity estimate \[m/s\].
    pub h2: SVector<f64, D>,
    /// ĥ3: disturbance estimate \[m/s²\].
    pub h3: SVector<f64, D>,
    omega: f64,
}

impl<const D: usize> Eso<D> {
    /// Starts at the measured position and velocity, no disturbance.
    pub fn new(position: SVector<f64, D>, velocity: SVector<f64, D>, omega: f64) -> Self {
        Self {
            h1: position,
            h2: velocity,
            h3: SVector::zeros(),
            omega,
        }
    }

    /// One Euler step of eq. 67 over `dt`, with the commanded acceleration `u`
    /// applied and position/velocity measurements.
    pub fn step(
        &mut self,
        position: SVector<f64, D>,
        velocity: SVector<f64, D>,
        u: SVector<f64, D>,
        dt: f64,
    ) {
        let w = self.omega;
        let (l2, l1, l0) = (w, 2.0 * w, w * w);
        let e_v = velocity - self.h2;
        let dh1 = self.h2 + (position - self.h1) * l2; // (67a)
        let dh2 = u + self.h3 + e_v * l1; // (67b)
        let dh3 = e_v * l0; // (67c) driven by the measured velocity error
        self.h1 += dh1 * dt;
        self.h2 += dh2 * dt;
        self.h3 += dh3 * dt;
    }
}

/// Second-order command filter ω_n²/(s² + 2ζω_n s + ω_n²) giving a command and
/// its first two derivatives; integrated exactly for a held input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandFilter {
    /// Filtered value.
    pub x: f64,
    /// Its rate.
    pub x_dot: f64,
    zeta: f64,
    omega_n: f64,
    /// The step the transition matrix below is for (NaN before the first step).
    transition_dt: f64,
    /// e^{A dt} of the homogeneous system in the error x − u (row-major 2×2).
    transition: [[f64; 2]; 2],
}

impl CommandFilter {
    /// At rest at `x0`.
    pub fn new(x0: f64, zeta: f64, omega_n: f64) -> Self {
        Self {
            x: x0,
            x_dot: 0.0,
            zeta,
            omega_n,
            transition_dt: f64::NAN,
            transition: [[1.0, 0.0], [0.0, 1.0]],
        }
    }

    /// Acceleration for input `u` at the current state.
    pub fn x_ddot(&self, u: f64) -> f64 {
        self.omega_n * self.omega_n * (u - self.x) - 2.0 * self.zeta * self.omega_n * self.x_dot
    }

    /// Advances over `dt` with `u` held. With u held, the error e = x − u obeys
    /// [ė, ẍ] = A [e, ẋ], A = [[0, 1], [−ω_n², −2ζω_n]], so one step is the
    /// exact map e^{A dt} (computed once per step length, see
    /// [`transition_matrix`]).
    pub fn step(&mut self, u: f64, dt: f64) {
        if dt != self.transition_dt {
            self.transition = transition_matrix(self.zeta, self.omega_n, dt);
            self.transition_dt = dt;
        }
        let [[p11, p12], [p21, p22]] = self.transition;
        let e = self.x - u;
        let v = self.x_dot;
        self.x = u + (p11 * e + p12 * v);
        self.x_dot = p21 * e + p22 * v;
    }
}

/// e^{A t} for A = [[0, 1], [−ω², −2ζω]] (row-major), for any damping ζ ≥ 0:
/// with a = −ζω (half the trace) and δ² = a² − det A = ω²(ζ² − 1),
/// e^{At} = e^{at} [c I + s (A − a I)], where c = cosh δt, s = sinh(δt)/δ
/// (overdamped), c = cos ϖt, s = sin(ϖt)/ϖ with ϖ² = −δ² (underdamped),
/// c = 1, s = t (critical): the Cayley–Hamilton form of the 2×2 exponential.
fn transition_matrix(zeta: f64, omega: f64, t: f64) -> [[f64; 2]; 2] {
    let a = -zeta * omega;
    let delta2 = omega * omega * (zeta * zeta - 1.0);
    let (c, s) = if delta2 < 0.0 {
        let w = (-delta2).sqrt();
        (
            (w * t).cos(),
            if w * t > 1e-4 {
                (w * t).sin() / w
            } else {
                t * (1.0 - (w * t).powi(2) / 6.0)
            },
        )
    } else if delta2 > 0.0 {
        let d = delta2.sqrt();
        (
            (d * t).cosh(),
            if d * t > 1e-4 {
                (d * t).sinh() / d
            } else {
                t * (1.0 + (d * t).powi(2) / 6.0)
            },
        )
    } else {
        (1.0, t)
    };
    let ea = (a * t).exp();
    // A − a I = [[−a, 1], [−ω², −2ζω − a]].
    [
        [ea * (c - s * a), ea * s],
        [
            -ea * s * omega * omega,
            ea * (c + s * (-2.0 * zeta * omega - a)),
        ],
    ]
}

/// The outer loop of one flight.
#[derive(Debug, Clone)]
pub struct OuterLoop {
    gains: OuterLoopGains,
    law: OuterLaw,
    /// The ESO (also run, and logged, under plain PD; only its use differs).
    pub eso: Eso<2>,
    /// Last commanded acceleration u_xy \[m/s²\].
    pub u_xy: Vector2<f64>,
    /// Last unsaturated-then-saturated attitude command (φ_d,c, θ_d,c) \[rad\].
    pub attitude_command: Vector2<f64>,
}

impl OuterLoop {
    /// Starts at the measured position and velocity.
    pub fn new(
        gains: &OuterLoopGains,
        law: OuterLaw,
        position: Vector2<f64>,
        velocity: Vector2<f64>,
    ) -> Self {
        Self {
            eso: Eso::new(position, velocity, gains.eso_bandwidth_rad_s),
            gains: gains.clone(),
            law,
            u_xy: Vector2::zeros(),
            attitude_command: Vector2::zeros(),
        }
    }

    /// One outer period: ESO update over `dt` with the previous command, then
    /// eq. 68 and eq. 69 with saturation. `mass_kg` is nominal.
    ///
    /// Eq. 69 divides by F_T. We use the thrust the commanded acceleration needs,
    /// F_T = m ‖(u_x, u_y, z̈_d − g)‖ (what eq. 69 is solved from), rather than the
    /// last applied thrust: the latter carries the altitude loop's sensor noise,
    /// which eq. 69 would pass on to φ_d and θ_d and the command filter's ω_n²
    /// would amplify into torque noise.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        position: Vector3<f64>,
        velocity: Vector3<f64>,
        ref_position: Vector3<f64>,
        ref_velocity: Vector3<f64>,
        ref_acceleration: Vector3<f64>,
        yaw: f64,
        mass_kg: f64,
        gravity_m_s2: f64,
        dt: f64,
    ) -> Vector2<f64> {
        let p = position.xy();
        let v = velocity.xy();
        self.eso.step(p, v, self.u_xy, dt);
        let kp = Vector2::from(self.gains.kp);
        let kd = Vector2::from(self.gains.kd);
        let (pos, vel, dist) = match self.law {
            OuterLaw::EsoPd => (self.eso.h1, self.eso.h2, self.eso.h3),
            OuterLaw::Pd => (p, v, Vector2::zeros()),
        };
        let e = pos - ref_position.xy();
        let e_dot = vel - ref_velocity.xy();
        // Eq. 68.
        let u = ref_acceleration.xy() - kp.component_mul(&e) - kd.component_mul(&e_dot) - dist;
        self.u_xy = u;
        // Eq. 69, arguments clamped to asin's domain.
        let vertical = (gravity_m_s2 - ref_acceleration.z).max(0.5 * gravity_m_s2);
        let f_t = mass_kg * (u.x * u.x + u.y * u.y + vertical * vertical).sqrt();
        let (s, c) = yaw.sin_cos();
        let phi = (-(mass_kg / f_t) * (u.x * s - u.y * c))
            .clamp(-1.0, 1.0)
            .asin();
        let theta = (-(mass_kg * (u.x * c + u.y * s)) / (f_t * phi.cos()))
            .clamp(-1.0, 1.0)
            .asin();
        let max = self.gains.max_tilt_deg.to_radians();
        self.attitude_command = Vector2::new(phi.clamp(-max, max), theta.clamp(-max, max));
        self.attitude_command
    }

    /// The disturbance estimate Û_h = ĥ3 \[m/s²\] (zero is used under plain PD, but
    /// the ESO still runs so its estimate can be scored).
    pub fn disturbance_estimate(&self) -> Vector2<f64> {
        self.eso.h3
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector1;

    #[test]
    fn eso_tracks_a_constant_disturbance() {
        // A point mass with ẍ = u + d, d = (0.3, −0.5) m/s², driven by u = 0.
        let d = Vector2::new(0.3, -0.5);
        let (mut p, mut v) = (Vector2::zeros(), Vector2::zeros());
        let mut eso = Eso::new(p, v, 1.0);
        let dt = 0.02;
        for _ in 0..1000 {
            eso.step(p, v, Vector2::zeros(), dt);
            p += dt * v + 0.5 * dt * dt * d;
            v += dt * d;
        }
        // After 20 s (20 time constants of the double pole at −1): ĥ3 = d within 1 %.
        assert!((eso.h3 - d).norm() < 0.01 * d.norm(), "{}", eso.h3);
    }

    #[test]
    fn eso_lags_a_ramp_disturbance_by_two_r_over_omega() {
        // ĥ2, ĥ3 do not read the position: with e₂ = v − ĥ2, e₃ = d − ĥ3,
        // ė₂ = e₃ − 2ω e₂ and ė₃ = ḋ − ω² e₂, so under ḋ = r the steady
        // state is e₂ = r/ω², e₃ = 2r/ω (a double pole at −ω). One axis, as
        // the outer filter's vertical ESO runs: ω = 5, r = 2 m/s³ → 0.8 m/s².
        let (omega, r, dt) = (5.0, 2.0, 1e-4);
        let (mut p, mut v, mut d) = (0.0, 0.0, 0.0);
        let mut eso = Eso::new(Vector1::new(p), Vector1::new(v), omega);
        for _ in 0..100_000 {
            eso.step(Vector1::new(p), Vector1::new(v), Vector1::zeros(), dt);
            p += dt * v + 0.5 * dt * dt * d;
            v += dt * d + 0.5 * dt * dt * r;
            d += dt * r;
        }
        let lag = d - eso.h3[0];
        assert!(
            (lag - 2.0 * r / omega).abs() < 0.005 * 2.0 * r / omega,
            "{lag}"
        );
        let e_v = v - eso.h2[0];
        assert!(
            (e_v - r / (omega * omega)).abs() < 0.01 * r / (omega * omega),
            "{e_v}"
        );
    }

    #[test]
    fn command_filter_is_second_order_with_table1_damping() {
        // Step response of ω_n = 8, ζ = 0.6: overshoot e^{−ζπ/√(1−ζ²)} = 9.48 %.
        let mut f = CommandFilter::new(0.0, 0.6, 8.0);
        let mut peak: f64 = 0.0;
        for _ in 0..300 {
            f.step(1.0, 0.01);
            peak = peak.max(f.x);
        }
        let expected = (-0.6 * std::f64::consts::PI / (1.0f64 - 0.36).sqrt()).exp();
        assert!((peak - 1.0 - expected).abs() < 1e-4, "{peak}");
        assert!((f.x - 1.0).abs() < 1e-6);
    }

    #[test]
    fn command_filter_step_response_is_the_textbook_one() {
        // Unit step from rest, 50 steps of 10 ms, against the closed forms of the
        // step response (Ogata §5-3): underdamped ζ = 0.6, ω_n = 8:
        // x = 1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t), ω_d = ω√(1−ζ²);
        // critical ζ = 1: x = 1 − e^{−ωt}(1 + ωt); overdamped ζ = 2, ω = 3 with
        // poles p1,2 = −ω(ζ ∓ √(ζ²−1)): x = 1 + (p2 e^{p1 t} − p1 e^{p2 t})/(p1 − p2).
        let t = 0.5;
        let under = |z: f64, w: f64| {
            let wd = w * (1.0 - z * z).sqrt();
            1.0 - (-z * w * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
        };
        let critical = |w: f64| 1.0 - (-w * t).exp() * (1.0 + w * t);
        let over = |z: f64, w: f64| {
            let r = (z * z - 1.0).sqrt();
            let (p1, p2) = (-w * (z - r), -w * (z + r));
            1.0 + (p2 * (p1 * t).exp() - p1 * (p2 * t).exp()) / (p1 - p2)
        };
        for (zeta, omega, want) in [
            (0.6, 8.0, under(0.6, 8.0)),
            (1.0, 8.0, critical(8.0)),
            (2.0, 3.0, over(2.0, 3.0)),
            (0.0, 8.0, 1.0 - (8.0 * t).cos()),
        ] {
            let mut f = CommandFilter::new(0.0, zeta, omega);
            for _ in 0..50 {
                f.step(1.0, 0.01);
            }
            assert!((f.x - want).abs() < 1e-12, "ζ {zeta}: {} vs {want}", f.x);
        }
    }

    #[test]
    fn eq69_by_hand() {
        // ψ = 0: accelerate north at 1 m/s² → F_T = m√(1 + g²), θ = −asin(1/√(1 + g²)) = −atan(1/g).
        let mut o = OuterLoop::new(
            &OuterLoopGains::default(),
            OuterLaw::Pd,
            Vector2::zeros(),
            Vector2::zeros(),
        );
        let g = 9.80665;
        let cmd = o.update(
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::new(1.0, 0.0, 0.0),
            0.0,
            450.0,
            g,
            0.02,
        );
        assert!(cmd.x.abs() < 1e-12);
        assert!((cmd.y + (1.0 / g).atan()).abs() < 1e-12);
        // East at ψ = 0 → roll right by atan(1/g).
        let cmd = o.update(
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::new(0.0, 1.0, 0.0),
            0.0,
            450.0,
            g,
            0.02,
        );
        assert!((cmd.x - (1.0 / g).atan()).abs() < 1e-12);
    }
}
