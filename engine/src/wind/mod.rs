//! Wind: the velocity of the air relative to the ground (paper Appendix A,
//! docs/design-choices.md §3.14 and §4).
//!
//! The air velocity in NED (m/s) is the sum of three parts (eq. A.1):
//!
//! 1. the mean horizontal wind: a steady wind plus the logarithmic surface
//!    shear (eqs. A.2, A.3; [`SteadyWind`], [`shear::ShearWind`]);
//! 2. 1 − cos gusts, one per NED axis (eq. A.4; [`gust::Gusts`]);
//! 3. Dryden turbulence, MIL-F-8785C low altitude (eq. A.5,
//!    docs/design-choices.md §4; [`dryden::Turbulence`],
//!    [`dryden::TurbulenceState`]).
//!
//! Parts 1 and 2 are deterministic functions of height and time:
//! [`WindConfig::mean_wind_ned`]. Part 3 is a random process with a state of
//! its own. The configuration ([`WindConfig`]) is immutable and shared by every
//! run of a campaign; each run owns one [`dryden::TurbulenceState`] and passes
//! its own RNG to it, so a run replays exactly from its seed.
//!
//! Directions follow docs/design-choices.md §3.14: `from_deg` is the direction
//! the wind comes FROM, in degrees clockwise from north, so a wind from the
//! north (0°) blows toward the south (negative x in NED).
//!
//! ```
//! use gauntlet_engine::wind::{dryden::TurbulenceState, WindConfig};
//! use rand::SeedableRng;
//!
//! let wind = WindConfig::paper();
//! wind.validate().unwrap();
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
//! let mut turbulence = TurbulenceState::stationary(&wind.turbulence, &mut rng);
//! let (height_agl_m, airspeed_m_s, dt) = (50.0, 12.0, 0.01);
//! for k in 0..100 {
//!     let t = k as f64 * dt;
//!     let v_air_ned = wind.air_velocity_ned(&turbulence, height_agl_m, t);
//!     assert!(v_air_ned.iter().all(|c| c.is_finite()));
//!     turbulence.step(&wind.turbulence, height_agl_m, airspeed_m_s, dt, &mut rng);
//! }
//! ```

pub mod dryden;
pub mod gust;
pub mod shear;
pub mod turbulence_inputs;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config_error::{finite, non_negative};
use crate::ConfigError;

use dryden::{Turbulence, TurbulenceState};
use gust::{Gust, Gusts, HorizontalGust};
use shear::ShearWind;

/// Metres per international foot: A.2 and A.5 take heights in feet.
const M_PER_FT: f64 = 0.3048;

/// Unit vector in NED (horizontal) toward which a wind coming FROM
/// `from_deg` (degrees clockwise from north) blows: eq. A.3,
/// `[-cos ψ_w, -sin ψ_w, 0]`.
fn toward_unit_ned(from_deg: f64) -> Vector3<f64> {
    let (sin, cos) = from_deg.to_radians().sin_cos();
    Vector3::new(-cos, -sin, 0.0)
}

/// Everything about the wind of a scenario (eq. A.1). `Default` is calm air.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindConfig {
    /// Steady horizontal wind, the same at every height (eq. A.3).
    pub steady: SteadyWind,
    /// Logarithmic surface shear (eqs. A.2, A.3).
    pub shear: ShearWind,
    /// 1 − cos gusts on the NED axes (eq. A.4).
    pub gusts: Gusts,
    /// Dryden turbulence (eq. A.5, docs/design-choices.md §4).
    pub turbulence: Turbulence,
}

impl WindConfig {
    /// The wind of the paper's §4 simulations: steady 1 m/s from 70°, shear
    /// reference 10 m/s from 70°, gusts u 5 m/s at 50 s for 10 s, v 4 m/s at
    /// 100 s for 20 s, w 2 m/s at 162 s for 30 s (positive down, as printed),
    /// turbulence W20 = 10 m/s from 10°.
    pub fn paper() -> Self {
        Self {
            steady: SteadyWind {
                speed_m_s: 1.0,
                from_deg: 70.0,
            },
            shear: ShearWind {
                ref_speed_m_s: 10.0,
                from_deg: 70.0,
            },
            gusts: Gusts {
                north: Gust {
                    amplitude_m_s: 5.0,
                    onset_s: 50.0,
                    duration_s: 10.0,
                },
                east: Gust {
                    amplitude_m_s: 4.0,
                    onset_s: 100.0,
                    duration_s: 20.0,
                },
                down: Gust {
                    amplitude_m_s: 2.0,
                    onset_s: 162.0,
                    duration_s: 30.0,
                },
                horizontal: HorizontalGust::default(),
            },
            turbulence: Turbulence {
                w20_m_s: 10.0,
                from_deg: 10.0,
                inputs: None,
            },
        }
    }

    /// Checks every field; the error names it by its dotted path from here
    /// (`turbulence.w20_m_s`, `gusts.down.duration_s`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.steady.validate().map_err(|e| e.within("steady"))?;
        self.shear.validate().map_err(|e| e.within("shear"))?;
        self.gusts.validate().map_err(|e| e.within("gusts"))?;
        self.turbulence
            .validate()
            .map_err(|e| e.within("turbulence"))?;
        Ok(())
    }

    /// The constant directions of the steady wind, the shear and the
    /// turbulence's mean-wind axis (three `sin_cos`), for callers that
    /// evaluate the wind many times: the `*_toward` methods take them.
    pub fn directions(&self) -> WindDirections {
        WindDirections {
            steady: toward_unit_ned(self.steady.from_deg),
            shear: toward_unit_ned(self.shear.from_deg),
            turbulence: toward_unit_ned(self.turbulence.from_deg),
        }
    }

    /// The deterministic wind in NED (m/s): steady + shear (A.3) + gusts (A.4),
    /// at `height_agl_m` (m above ground) and time `t` (s).
    pub fn mean_wind_ned(&self, height_agl_m: f64, t: f64) -> Vector3<f64> {
        self.mean_wind_ned_toward(&self.directions(), height_agl_m, t)
    }

    /// [`Self::mean_wind_ned`] with the directions given (`dirs` must be
    /// this wind's [`Self::directions`]).
    pub fn mean_wind_ned_toward(
        &self,
        dirs: &WindDirections,
        height_agl_m: f64,
        t: f64,
    ) -> Vector3<f64> {
        self.steady.speed_m_s * dirs.steady
            + self.shear.speed_at(height_agl_m) * dirs.shear
            + self.gusts.velocity_ned(t)
    }

    /// The total air velocity in NED (m/s), eq. A.1: the mean wind plus the
    /// current turbulence of `turbulence` (a run's state), at `height_agl_m`
    /// (m above ground) and time `t` (s).
    pub fn air_velocity_ned(
        &self,
        turbulence: &TurbulenceState,
        height_agl_m: f64,
        t: f64,
    ) -> Vector3<f64> {
        self.air_velocity_ned_toward(&self.directions(), turbulence, height_agl_m, t)
    }

    /// [`Self::air_velocity_ned`] with the directions given (`dirs` must be
    /// this wind's [`Self::directions`]).
    pub fn air_velocity_ned_toward(
        &self,
        dirs: &WindDirections,
        turbulence: &TurbulenceState,
        height_agl_m: f64,
        t: f64,
    ) -> Vector3<f64> {
        self.mean_wind_ned_toward(dirs, height_agl_m, t)
            + turbulence.velocity_ned_toward(&self.turbulence, height_agl_m, &dirs.turbulence)
    }
}

/// Unit vectors (NED) toward which the steady wind, the shear and the
/// turbulence's mean wind blow: [`WindConfig::directions`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindDirections {
    /// Toward which the steady wind blows (eq. A.3).
    pub steady: Vector3<f64>,
    /// Toward which the shear wind blows (eq. A.3).
    pub shear: Vector3<f64>,
    /// The turbulence's mean-wind axis e_u (Dryden's u component).
    pub turbulence: Vector3<f64>,
}

/// Steady horizontal wind of constant speed and direction (eq. A.3).
/// `Default` is no wind.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteadyWind {
    /// Speed V_w,s (m/s), ≥ 0.
    pub speed_m_s: f64,
    /// Direction ψ_w the wind comes FROM (degrees clockwise from north).
    pub from_deg: f64,
}

impl SteadyWind {
    /// Velocity in NED (m/s), eq. A.3: `-V [cos ψ_w, sin ψ_w, 0]`.
    pub fn velocity_ned(&self) -> Vector3<f64> {
        self.speed_m_s * toward_unit_ned(self.from_deg)
    }

    /// Checks `speed_m_s` ≥ 0 and `from_deg` finite.
    pub fn validate(&self) -> Result<(), ConfigError> {
        non_negative("speed_m_s", self.speed_m_s)?;
        finite("from_deg", self.from_deg)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(a: Vector3<f64>, b: Vector3<f64>, tol: f64) {
        assert!((a - b).amax() <= tol, "{a:?} vs {b:?} (tol {tol})");
    }

    #[test]
    fn wind_from_north_blows_toward_south() {
        // A.3 with ψ_w = 0: v = [-V, 0, 0], i.e. negative x (toward south).
        let steady = SteadyWind {
            speed_m_s: 3.0,
            from_deg: 0.0,
        };
        assert_close(steady.velocity_ned(), Vector3::new(-3.0, 0.0, 0.0), 1e-12);
        // From the east (90°) it blows toward the west: negative y.
        let steady = SteadyWind {
            speed_m_s: 3.0,
            from_deg: 90.0,
        };
        assert_close(steady.velocity_ned(), Vector3::new(0.0, -3.0, 0.0), 1e-12);
    }

    #[test]
    fn calm_air_by_default() {
        let wind = WindConfig::default();
        wind.validate().unwrap();
        for &(h, t) in &[(-1.0, 0.0), (0.0, 55.0), (100.0, 110.0), (300.0, 1e4)] {
            assert_eq!(wind.mean_wind_ned(h, t), Vector3::zeros());
            let state = TurbulenceState::default();
            assert_eq!(wind.air_velocity_ned(&state, h, t), Vector3::zeros());
        }
    }

    #[test]
    fn paper_mean_wind_at_100_m_in_the_north_gust() {
        let wind = WindConfig::paper();
        wind.validate().unwrap();
        // Hand value: h = 100 m = 328.084 ft;
        // V_sh = 10 ln(328.084/0.15)/ln(20/0.15) = 10 * 7.690324/4.892852 = 15.717 m/s;
        // plus 1 m/s steady, both from 70°; north gust at its peak (t = 55 s) 5 m/s.
        let speed = 1.0 + 10.0 * (328.0840 / 0.15f64).ln() / (20.0 / 0.15f64).ln();
        assert!((speed - 16.7175).abs() < 1e-3, "{speed}");
        let psi = 70.0f64.to_radians();
        let expected = Vector3::new(-speed * psi.cos() + 5.0, -speed * psi.sin(), 0.0);
        assert_close(wind.mean_wind_ned(100.0, 55.0), expected, 1e-3);
        // Between gusts only the horizontal mean wind remains.
        let expected = Vector3::new(-speed * psi.cos(), -speed * psi.sin(), 0.0);
        assert_close(wind.mean_wind_ned(100.0, 75.0), expected, 1e-3);
    }

    #[test]
    fn validate_names_the_field() {
        let mut wind = WindConfig::paper();
        wind.steady.speed_m_s = f64::NAN;
        assert_eq!(wind.validate().unwrap_err().field, "steady.speed_m_s");

        let mut wind = WindConfig::paper();
        wind.shear.from_deg = f64::INFINITY;
        assert_eq!(wind.validate().unwrap_err().field, "shear.from_deg");

        let mut wind = WindConfig::paper();
        wind.gusts.down.duration_s = -1.0;
        let err = wind.validate().unwrap_err();
        assert_eq!(err.field, "gusts.down.duration_s");
        assert!(err.message.contains("> 0"), "{err}");

        let mut wind = WindConfig::paper();
        wind.turbulence.w20_m_s = -2.0;
        let err = wind.validate().unwrap_err();
        assert_eq!(err.field, "turbulence.w20_m_s");
        assert!(err.message.contains(">= 0"), "{err}");
    }

    #[test]
    fn wind_config_from_toml() {
        // Missing fields default to calm air; unknown fields are refused.
        let wind: WindConfig = toml::from_str(
            "[steady]\nspeed_m_s = 2.0\nfrom_deg = 45.0\n\
             [gusts.down]\namplitude_m_s = -9.0\nonset_s = 162.0\nduration_s = 10.0\n",
        )
        .unwrap();
        wind.validate().unwrap();
        assert_eq!(
            wind.steady,
            SteadyWind {
                speed_m_s: 2.0,
                from_deg: 45.0
            }
        );
        assert_eq!(wind.gusts.down.amplitude_m_s, -9.0);
        assert_eq!(wind.gusts.north, Gust::default());
        assert_eq!(wind.shear, ShearWind::default());
        assert_eq!(wind.turbulence, Turbulence::default());

        let bad = toml::from_str::<WindConfig>("[turbulence]\nw20_ms = 10.0\n");
        assert!(bad.unwrap_err().to_string().contains("w20_ms"));

        let paper = WindConfig::paper();
        let back: WindConfig = toml::from_str(&toml::to_string(&paper).unwrap()).unwrap();
        assert_eq!(back, paper);
    }
}
