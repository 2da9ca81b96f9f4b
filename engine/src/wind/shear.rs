//! Logarithmic surface wind shear (eq. A.2, docs/design-choices.md §4), applied
//! as a horizontal wind with its own direction (eq. A.3).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{toward_unit_ned, M_PER_FT};
use crate::config_error::{finite, non_negative};
use crate::ConfigError;

/// Surface roughness height h0 of eq. A.2 (ft).
pub const H0_FT: f64 = 0.15;
/// Reference height h_ref of eq. A.2 (ft), where the shear speed equals its
/// reference speed.
pub const H_REF_FT: f64 = 20.0;
/// Lowest height used in eq. A.2 (ft): below it (down to and under the ground)
/// the shear speed stays at its 3 ft value, finite and positive.
pub const H_MIN_FT: f64 = 3.0;

/// Wind shear: a horizontal wind whose speed grows with the logarithm of the
/// height (eq. A.2). `Default` is no shear.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShearWind {
    /// Reference speed V_sh,ref (m/s, ≥ 0) at the reference height
    /// [`H_REF_FT`] (20 ft).
    pub ref_speed_m_s: f64,
    /// Direction the shear wind comes FROM (degrees clockwise from north).
    pub from_deg: f64,
}

impl ShearWind {
    /// Shear speed V_w,sh (m/s) at `height_agl_m` (m above ground), eq. A.2:
    /// `V_ref ln(h/h0) / ln(h_ref/h0)` with h in feet, clamped to h ≥ 3 ft.
    pub fn speed_at(&self, height_agl_m: f64) -> f64 {
        let h_ft = (height_agl_m / M_PER_FT).max(H_MIN_FT);
        self.ref_speed_m_s * (h_ft / H0_FT).ln() / (H_REF_FT / H0_FT).ln()
    }

    /// Shear velocity in NED (m/s) at `height_agl_m` (m above ground), eq. A.3:
    /// `-V_sh [cos ψ, sin ψ, 0]`.
    pub fn velocity_ned(&self, height_agl_m: f64) -> Vector3<f64> {
        self.speed_at(height_agl_m) * toward_unit_ned(self.from_deg)
    }

    /// Checks `ref_speed_m_s` ≥ 0 and `from_deg` finite.
    pub fn validate(&self) -> Result<(), ConfigError> {
        non_negative("ref_speed_m_s", self.ref_speed_m_s)?;
        finite("from_deg", self.from_deg)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHEAR: ShearWind = ShearWind {
        ref_speed_m_s: 10.0,
        from_deg: 70.0,
    };

    #[test]
    fn shear_equals_reference_speed_at_20_ft() {
        // 20 ft = 6.096 m.
        assert!((SHEAR.speed_at(6.096) - 10.0).abs() < 1e-12);
    }

    #[test]
    fn shear_is_clamped_at_3_ft() {
        // ln(3/0.15)/ln(20/0.15) = 2.995732/4.892852 = 0.612270.
        let at_3_ft = SHEAR.speed_at(3.0 * 0.3048);
        assert!((at_3_ft - 6.12270).abs() < 1e-4, "{at_3_ft}");
        for h in [0.5, 0.0, -0.5, -100.0] {
            assert_eq!(SHEAR.speed_at(h), at_3_ft, "h = {h} m");
        }
        // Just above the clamp the speed grows again.
        assert!(SHEAR.speed_at(1.0) > at_3_ft);
    }

    #[test]
    fn shear_grows_monotonically_with_height() {
        let mut previous = SHEAR.speed_at(0.0);
        for i in 1..=3000 {
            let h = 0.1 * i as f64;
            let v = SHEAR.speed_at(h);
            assert!(
                v.is_finite() && v >= previous,
                "h = {h} m: {v} < {previous}"
            );
            if h > 1.0 {
                assert!(v > previous, "not strictly increasing at h = {h} m");
            }
            previous = v;
        }
        // At 100 m: 10 ln(328.084/0.15)/ln(133.33) = 15.718 m/s.
        assert!((SHEAR.speed_at(100.0) - 15.718).abs() < 1e-3);
    }

    #[test]
    fn shear_blows_away_from_its_from_direction() {
        // From 70°: -V [cos 70°, sin 70°, 0] = -V [0.342020, 0.939693, 0].
        let v = SHEAR.velocity_ned(6.096);
        assert!(
            (v - Vector3::new(-3.42020, -9.39693, 0.0)).amax() < 1e-5,
            "{v:?}"
        );
        assert_eq!(ShearWind::default().velocity_ned(50.0), Vector3::zeros());
    }

    #[test]
    fn validate_names_the_field() {
        let err = ShearWind {
            ref_speed_m_s: -1.0,
            from_deg: 0.0,
        }
        .validate()
        .unwrap_err();
        assert_eq!(err.field, "ref_speed_m_s");
        let err = ShearWind {
            ref_speed_m_s: 1.0,
            from_deg: f64::NAN,
        }
        .validate()
        .unwrap_err();
        assert_eq!(err.field, "from_deg");
    }
}
