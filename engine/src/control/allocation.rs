//! Control allocation (paper §3.2, eqs. 40–46): virtual control v = [F_T, τ_x,
//! τ_y, τ_z] to rotor thrusts u, static (L̂ = I) or dynamic (L̂ from the FDD),
//! with rotor thrust limits respected by redistribution.

use nalgebra::{DMatrix, Matrix4, Vector4};
use serde::{Deserialize, Serialize};

/// Static or dynamic allocation (Table 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AllocationMode {
    /// L̂ = I: faults are left to the inner loop's adaptation.
    Static,
    /// L̂ = diag(α̂) from the FDD (eq. 46).
    Dynamic,
}

/// The allocator of one vehicle.
#[derive(Debug, Clone)]
pub struct Allocator {
    /// G of eq. 42 (4 × N).
    g: DMatrix<f64>,
    /// G's columns, for allocation-free arithmetic in the loop.
    columns: Vec<Vector4<f64>>,
    /// Per-rotor thrust bounds \[N\].
    u_min: f64,
    u_max: f64,
    free: Vec<bool>,
}

/// Effectiveness below which a rotor is treated as lost and given no thrust.
const LOST_ROTOR_ALPHA: f64 = 0.02;

impl Allocator {
    /// An allocator for effectiveness matrix `g` (eq. 42) and thrust bounds.
    pub fn new(g: DMatrix<f64>, u_min: f64, u_max: f64) -> Self {
        let n = g.ncols();
        let columns = (0..n)
            .map(|j| Vector4::new(g[(0, j)], g[(1, j)], g[(2, j)], g[(3, j)]))
            .collect();
        Self {
            g,
            columns,
            u_min,
            u_max,
            free: vec![true; n],
        }
    }

    /// G (4 × N).
    pub fn effectiveness(&self) -> &DMatrix<f64> {
        &self.g
    }

    /// Upper thrust bound \[N\].
    pub fn u_max(&self) -> f64 {
        self.u_max
    }

    /// Lower thrust bound \[N\].
    pub fn u_min(&self) -> f64 {
        self.u_min
    }

    /// v = G L̂ u (eq. 44).
    pub fn virtual_control(&self, alpha: &[f64], u: &[f64]) -> Vector4<f64> {
        (0..u.len()).fold(Vector4::zeros(), |v, j| {
            v + self.columns[j] * (alpha[j] * u[j])
        })
    }

    /// Eq. 46, u = Ḡᵀ(Ḡ Ḡᵀ)⁻¹ v with Ḡ = G L̂, then: rotors that would leave
    /// [u_min, u_max] are fixed at the bound they pass and the rest re-solved for
    /// what is left (redistributed pseudo-inverse), until all are within bounds
    /// or fewer than four free rotors remain. Writes `u`; returns true if v is met.
    pub fn allocate(&mut self, v: &Vector4<f64>, alpha: &[f64], u: &mut [f64]) -> bool {
        let n = u.len();
        for j in 0..n {
            self.free[j] = alpha[j] > LOST_ROTOR_ALPHA;
            if !self.free[j] {
                u[j] = 0.0;
            }
        }
        for _ in 0..n {
            // Remaining virtual control after the fixed rotors.
            let mut r = *v;
            let mut ggt = Matrix4::zeros();
            for j in 0..n {
                let col = self.columns[j] * alpha[j];
                if self.free[j] {
                    // Ḡ Ḡᵀ += c cᵀ, the upper triangle only: c_a c_b = c_b c_a
                    // exactly, so the mirror below gives the full product's bits.
                    for b in 0..4 {
                        for a in 0..=b {
                            ggt[(a, b)] += col[a] * col[b];
                        }
                    }
                } else {
                    r -= col * u[j];
                }
            }
            for b in 0..4 {
                for a in 0..b {
                    ggt[(b, a)] = ggt[(a, b)];
                }
            }
            let Some(inv) = ggt.try_inverse() else {
                // Fewer than four independent free rotors: clamp and stop.
                for j in 0..n {
                    u[j] = u[j].clamp(self.u_min, self.u_max);
                }
                return false;
            };
            let lambda = inv * r;
            let mut all_within = true;
            for j in 0..n {
                if self.free[j] {
                    u[j] = alpha[j] * self.columns[j].dot(&lambda);
                    if u[j] > self.u_max || u[j] < self.u_min {
                        all_within = false;
                    }
                }
            }
            if all_within {
                return true;
            }
            for j in 0..n {
                if self.free[j] && (u[j] > self.u_max || u[j] < self.u_min) {
                    u[j] = u[j].clamp(self.u_min, self.u_max);
                    self.free[j] = false;
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{Plant, PlantConfig};
    use crate::trim::allocation_matrix;
    use crate::vehicle::{Vehicle, VehicleParams};

    fn allocator() -> Allocator {
        let plant = Plant::new(
            Vehicle::new(VehicleParams::default()).unwrap(),
            PlantConfig::default(),
        )
        .unwrap();
        Allocator::new(allocation_matrix(&plant), 0.0, 589.0)
    }

    #[test]
    fn feasible_v_is_reproduced_with_faults() {
        let mut a = allocator();
        let mut alpha = vec![1.0; 18];
        alpha[0] = 0.0;
        alpha[5] = 0.5;
        alpha[15] = 0.6;
        let v = Vector4::new(4500.0, 150.0, -220.0, 40.0);
        let mut u = vec![0.0; 18];
        assert!(a.allocate(&v, &alpha, &mut u));
        assert!((a.virtual_control(&alpha, &u) - v).norm() < 1e-9);
        assert_eq!(u[0], 0.0, "a lost rotor gets nothing");
        assert!(u.iter().all(|&x| (0.0..=589.0).contains(&x)));
    }

    #[test]
    fn unconstrained_answer_is_the_minimum_norm_solution() {
        // Any other solution differs by a null-space vector of G and is longer, so
        // the minimum-norm u lies in G's row space: Gᵀ(GGᵀ)⁻¹G u = u.
        let mut a = allocator();
        let alpha = vec![1.0; 18];
        let v = Vector4::new(4400.0, 30.0, 10.0, -5.0);
        let mut u = vec![0.0; 18];
        a.allocate(&v, &alpha, &mut u);
        let g = a.effectiveness().clone();
        let u_vec = nalgebra::DVector::from_column_slice(&u);
        let proj = g.transpose() * (&g * g.transpose()).try_inverse().unwrap() * (&g * &u_vec);
        assert!((proj - &u_vec).norm() < 1e-9);
        assert!((a.virtual_control(&alpha, &u) - v).norm() < 1e-9);
    }

    #[test]
    fn saturating_rotors_are_redistributed() {
        // A large roll demand pushes some rotors past u_max; the others take up the slack.
        let mut a = allocator();
        let alpha = vec![1.0; 18];
        let v = Vector4::new(8000.0, 6000.0, 0.0, 0.0);
        let mut u = vec![0.0; 18];
        let met = a.allocate(&v, &alpha, &mut u);
        assert!(u.iter().all(|&x| (0.0..=589.0 + 1e-9).contains(&x)));
        assert!(u.iter().any(|&x| x == 589.0));
        if met {
            assert!((a.virtual_control(&alpha, &u) - v).norm() < 1e-6);
        }
    }
}
