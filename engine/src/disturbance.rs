//! External disturbance torques on the airframe (eq. 70).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::config_error::{finite, ConfigError};

/// Eq. 70's torque signal times `scale`. The paper's 0.1 N m is tiny for a
/// 450 kg vehicle; scale 1 reproduces the paper, campaigns may scale it up and
/// 0 turns it off (docs/design-choices.md §3.15).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceTorque {
    /// Multiplier on eq. 70 (1 = the paper).
    pub scale: f64,
}

impl Default for DisturbanceTorque {
    /// Off.
    fn default() -> Self {
        Self { scale: 0.0 }
    }
}

impl DisturbanceTorque {
    /// The paper's signal.
    pub fn paper() -> Self {
        Self { scale: 1.0 }
    }

    /// Checks the scale is finite.
    pub fn validate(&self) -> Result<(), ConfigError> {
        finite("scale", self.scale).map(|_| ())
    }

    /// m_d in body axes at time t \[N m\] (eq. 70).
    #[inline]
    pub fn torque_b(&self, t: f64) -> Vector3<f64> {
        if self.scale == 0.0 {
            return Vector3::zeros();
        }
        self.scale
            * Vector3::new(
                0.1 * (PI / 5.0 * t + PI / 7.0).sin(),
                0.1 * (PI / 7.0 * t).sin(),
                0.02 * (PI / 8.0 * t + PI / 3.0).cos(),
            )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq70_at_zero() {
        let m = DisturbanceTorque::paper().torque_b(0.0);
        assert!((m.x - 0.1 * (PI / 7.0).sin()).abs() < 1e-15);
        assert_eq!(m.y, 0.0);
        assert!((m.z - 0.01).abs() < 1e-15); // 0.02 cos(π/3) = 0.01
        assert_eq!(DisturbanceTorque::default().torque_b(3.0), Vector3::zeros());
    }
}
