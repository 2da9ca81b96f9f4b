//! A flight's time series at the inner-loop rate, column-oriented for plotting
//! and Parquet: states, references, commands, α and α̂ per rotor, the inner
//! loop's Û and the true U (eq. 74), the ESO's Û_h and the true U_h, and the
//! barrier values h1…h4, the wind at the vehicle (gusts, shear and
//! turbulence), and per rotor the true speed, thrust and motor
//! current the plant has at the row's time. The Û/U columns of row k describe
//! the control interval that ends at its t_s: the estimate made at its start,
//! and the truth differenced over it.

use crate::control::controller::ControlOutput;
use crate::control::scorer::Scored;
use crate::control::trajectory::RefSample;
use crate::loads::RotorLoad;
use nalgebra::Vector3;

/// Named f64 columns of equal length.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Timeseries {
    /// Column names (snake_case with units).
    pub names: Vec<String>,
    /// One vector per column.
    pub columns: Vec<Vec<f64>>,
}

impl Timeseries {
    /// Empty columns for a vehicle with `rotors` rotors.
    pub fn new(rotors: usize) -> Self {
        let mut names: Vec<String> = [
            "t_s",
            "x_m",
            "y_m",
            "z_m",
            "x_ref_m",
            "y_ref_m",
            "z_ref_m",
            "vn_m_s",
            "ve_m_s",
            "vd_m_s",
            "vn_ref_m_s",
            "ve_ref_m_s",
            "vd_ref_m_s",
            "phi_rad",
            "theta_rad",
            "psi_rad",
            "phi_ref_rad",
            "theta_ref_rad",
            "psi_ref_rad",
            "ft_cmd_n",
            "tau_x_cmd_nm",
            "tau_y_cmd_nm",
            "tau_z_cmd_nm",
            "ft_n",
            "tau_x_nm",
            "tau_y_nm",
            "tau_z_nm",
            "u_hat_phi",
            "u_hat_theta",
            "u_hat_psi",
            "u_hat_z",
            "u_true_phi",
            "u_true_theta",
            "u_true_psi",
            "u_true_z",
            "u_hat_x_h",
            "u_hat_y_h",
            "u_true_x_h",
            "u_true_y_h",
            "h1",
            "h2",
            "h3",
            "h4",
            "wind_n_m_s",
            "wind_e_m_s",
            "wind_d_m_s",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for prefix in [
            "thrust_cmd_n",
            "alpha",
            "alpha_hat",
            "rotor_speed_rad_s",
            "thrust_n",
            "current_a",
        ] {
            for j in 1..=rotors {
                names.push(format!("{prefix}_{j:02}"));
            }
        }
        let columns = vec![Vec::new(); names.len()];
        Self { names, columns }
    }

    /// Rows recorded.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// True when no row was recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// Appends the row of the control period that starts at `t` (in the
    /// order of `names`).
    pub(crate) fn push(
        &mut self,
        t: f64,
        r: &RefSample,
        out: &ControlOutput<'_>,
        scored: &Scored<'_>,
        wind_ned: &Vector3<f64>,
        rotor_speed_rad_s: &[f64],
        rotors: &[RotorLoad],
    ) {
        let truth = &scored.truth;
        let mut row = Vec::with_capacity(self.names.len());
        row.push(t);
        row.extend(truth.position.iter());
        row.extend(r.position.iter());
        row.extend(truth.velocity.iter());
        row.extend(r.velocity.iter());
        row.extend(truth.euler.iter());
        row.extend(out.attitude_reference_rad.iter());
        row.extend(out.virtual_command.iter());
        row.extend(out.virtual_applied.iter());
        row.extend(scored.inner_uncertainty[0].iter());
        row.extend(scored.inner_uncertainty[1].iter());
        row.extend(scored.outer_uncertainty[0].iter());
        row.extend(scored.outer_uncertainty[1].iter());
        row.extend(scored.barriers.iter());
        row.extend(wind_ned.iter());
        row.extend(out.thrust_n);
        row.extend(scored.alpha_true);
        row.extend(out.alpha_hat);
        row.extend(rotor_speed_rad_s);
        row.extend(rotors.iter().map(|l| l.thrust_n));
        row.extend(rotors.iter().map(|l| l.current_a));
        debug_assert_eq!(row.len(), self.names.len());
        for (col, value) in self.columns.iter_mut().zip(row) {
            col.push(value);
        }
    }
}
