//! Control allocation (paper §3.2, eqs. 40–46): virtual control v = [F_T, τ_x,
//! τ_y, τ_z] to rotor thrusts u, static (L̂ = I) or dynamic (L̂ from the FDD),
//! with rotor thrust limits respected by redistribution or, where v is out
//! of reach, by giving up the collective before the attitude
//! ([`Saturation::AttitudeFirst`], [`Saturation::LeastSquares`], ours).

use nalgebra::{DMatrix, Matrix4, Vector4};
use serde::{Deserialize, Serialize};

use crate::control::allocation_lsq::LeastSquaresAllocation;

/// Static or dynamic allocation (Table 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AllocationMode {
    /// L̂ = I: faults are left to the inner loop's adaptation.
    Static,
    /// L̂ = diag(α̂) from the FDD (eq. 46).
    Dynamic,
}

/// What the allocator gives up when no u within the thrust bounds meets v
/// (ours: eq. 46 is silent, docs/design-choices.md §7).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Saturation {
    /// Rotors past a bound are fixed there and the rest re-solved (the
    /// redistributed pseudo-inverse); what it gives up falls where it falls,
    /// the attitude torques included, and their sign with them (the default
    /// until 2026-12-18, docs/design-choices.md §7).
    Redistribute,
    /// When redistribution misses v: roll and pitch torque first, then yaw,
    /// then the collective (the priorities of Faessler, Falanga & Scaramuzza,
    /// RA-L 2017, for N rotors): the largest fraction of (τ_x, τ_y), in its
    /// direction, that some collective allows, then the largest fraction of
    /// τ_z, then the collective nearest F_T that both leave.
    AttitudeFirst,
    /// As `AttitudeFirst`, but only where the collective asked is below the
    /// least that leaves the roll and pitch torque within reach: the
    /// collective is raised for the attitude, never lowered for it (the
    /// "airmode" of multirotor autopilots such as PX4, which keeps attitude
    /// authority at zero throttle). Above that, redistribution's answer stands.
    Airmode,
    /// When redistribution misses v: the u within the bounds nearest v in a
    /// norm that weights roll and pitch far above the collective and the
    /// collective far above yaw ([`crate::control::allocation_lsq`]). Unlike
    /// redistribution it does not answer a torque with its opposite (tested),
    /// and it moves the collective only as far as the torque needs. The
    /// default.
    #[default]
    LeastSquares,
}

impl Saturation {
    /// True for the default, `least_squares`.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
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
    saturation: Saturation,
    least_squares: LeastSquaresAllocation,
}

/// (Ḡ Ḡᵀ)⁻¹ if Ḡ has rank 4 to working precision: det(Ḡ Ḡᵀ) above
/// [`RANK_TOLERANCE`] times the product of its diagonal (Hadamard's bound,
/// reached when Ḡ's rows are orthogonal; the ratio ignores the rows'
/// units). Three free rotors or fewer give a rank-deficient Ḡ Ḡᵀ whose
/// determinant is rounding, not zero, and whose "inverse" is noise.
fn well_posed_inverse(ggt: &Matrix4<f64>) -> Option<Matrix4<f64>> {
    let hadamard = ggt[(0, 0)] * ggt[(1, 1)] * ggt[(2, 2)] * ggt[(3, 3)];
    if !(determinant4(ggt) > RANK_TOLERANCE * hadamard) {
        return None;
    }
    ggt.try_inverse()
}

/// det M by Laplace expansion in the 2 × 2 minors of its first two rows
/// and of its last two: 30 multiplications, where nalgebra's
/// `determinant` runs a general LU (this is in every allocation).
#[inline]
fn determinant4(m: &Matrix4<f64>) -> f64 {
    let minor =
        |r: usize, a: usize, b: usize| m[(r, a)] * m[(r + 1, b)] - m[(r, b)] * m[(r + 1, a)];
    minor(0, 0, 1) * minor(2, 2, 3) - minor(0, 0, 2) * minor(2, 1, 3)
        + minor(0, 0, 3) * minor(2, 1, 2)
        + minor(0, 1, 2) * minor(2, 0, 3)
        - minor(0, 1, 3) * minor(2, 0, 2)
        + minor(0, 2, 3) * minor(2, 0, 1)
}

/// Smallest det(Ḡ Ḡᵀ)/Π diag accepted as rank 4. Measured on the default
/// layout: below 1e-16 in magnitude, of either sign, for two or three free
/// rotors; 1.6e-2 for four adjacent outer rotors; 1 for four outer rotors
/// 90° apart, for the inner ring alone and for all 18.
const RANK_TOLERANCE: f64 = 1e-9;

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
            least_squares: LeastSquaresAllocation::new(&g),
            g,
            columns,
            u_min,
            u_max,
            free: vec![true; n],
            saturation: Saturation::default(),
        }
    }

    /// The same allocator with `saturation` for a v out of reach.
    pub fn with_saturation(mut self, saturation: Saturation) -> Self {
        self.saturation = saturation;
        self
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
    /// or fewer than four free rotors remain. If v is still missed, the
    /// [`Saturation`] policy decides. Writes `u`; returns true if v is met.
    pub fn allocate(&mut self, v: &Vector4<f64>, alpha: &[f64], u: &mut [f64]) -> bool {
        let met = self.redistribute(v, alpha, u);
        match self.saturation {
            Saturation::Redistribute => {}
            _ if met => {}
            Saturation::AttitudeFirst => self.attitude_first(v, alpha, u, false),
            Saturation::Airmode => self.attitude_first(v, alpha, u, true),
            Saturation::LeastSquares => {
                for j in 0..u.len() {
                    self.free[j] = alpha[j] > LOST_ROTOR_ALPHA;
                }
                self.least_squares.solve(
                    &self.columns,
                    alpha,
                    &self.free,
                    v,
                    (self.u_min, self.u_max),
                    u,
                );
            }
        }
        met
    }

    /// The redistributed pseudo-inverse of [`Allocator::allocate`].
    fn redistribute(&mut self, v: &Vector4<f64>, alpha: &[f64], u: &mut [f64]) -> bool {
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
            let Some(inv) = well_posed_inverse(&ggt) else {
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

    /// [`Saturation::AttitudeFirst`]: with P = Ḡᵀ(Ḡ Ḡᵀ)⁻¹ over the working
    /// rotors, u = F P e₁ + s P (0, τ_x, τ_y, 0) + s_z P (0, 0, 0, τ_z). Each
    /// rotor's bounds make the F that fit an interval for given (s, s_z); the
    /// set of feasible (F, s, s_z) is convex and holds (0, 0, 0) when
    /// u_min ≤ 0 ≤ u_max, so the largest s ∈ [0, 1] (then s_z) with a
    /// non-empty interval is found by bisection, and F is F_T clamped to it.
    /// Leaves `u` as redistribution wrote it when Ḡ has rank < 4 or even
    /// zero torque has no collective within the bounds, and, with
    /// `raise_only`, when F_T is not below that interval.
    fn attitude_first(&self, v: &Vector4<f64>, alpha: &[f64], u: &mut [f64], raise_only: bool) {
        let n = u.len();
        let working = |j: usize| alpha[j] > LOST_ROTOR_ALPHA;
        let mut ggt = Matrix4::zeros();
        for j in (0..n).filter(|&j| working(j)) {
            let col = self.columns[j] * alpha[j];
            ggt += col * col.transpose();
        }
        let Some(inv) = well_posed_inverse(&ggt) else {
            return;
        };
        // Per working rotor: its share of a unit collective (a), of the
        // commanded roll–pitch torque (b) and of the commanded yaw (c).
        let (ka, kb, kc) = (
            inv * Vector4::new(1.0, 0.0, 0.0, 0.0),
            inv * Vector4::new(0.0, v[1], v[2], 0.0),
            inv * Vector4::new(0.0, 0.0, 0.0, v[3]),
        );
        let shares: Vec<(usize, f64, f64, f64)> = (0..n)
            .filter(|&j| working(j))
            .map(|j| {
                let col = self.columns[j] * alpha[j];
                (j, col.dot(&ka), col.dot(&kb), col.dot(&kc))
            })
            .collect();
        let (lo, hi) = (self.u_min, self.u_max);
        // The collectives F with every rotor within its bounds, if any.
        let collectives = |s: f64, s_z: f64| -> Option<(f64, f64)> {
            let (mut f_lo, mut f_hi) = (f64::NEG_INFINITY, f64::INFINITY);
            for &(_, a, b, c) in &shares {
                let x = s * b + s_z * c;
                if a.abs() > 1e-12 {
                    let (p, q) = ((lo - x) / a, (hi - x) / a);
                    f_lo = f_lo.max(p.min(q));
                    f_hi = f_hi.min(p.max(q));
                } else if x < lo || x > hi {
                    return None;
                }
            }
            (f_lo <= f_hi).then_some((f_lo, f_hi))
        };
        // Largest fraction in [0, 1] that `fits`, given that 0 fits.
        let largest = |fits: &dyn Fn(f64) -> bool| -> f64 {
            if fits(1.0) {
                return 1.0;
            }
            let (mut ok, mut bad) = (0.0, 1.0);
            for _ in 0..60 {
                let mid = 0.5 * (ok + bad);
                if fits(mid) {
                    ok = mid;
                } else {
                    bad = mid;
                }
            }
            ok
        };
        if collectives(0.0, 0.0).is_none() {
            return;
        }
        let s = largest(&|s| collectives(s, 0.0).is_some());
        let s_z = largest(&|s_z| collectives(s, s_z).is_some());
        let Some((f_lo, f_hi)) = collectives(s, s_z) else {
            return;
        };
        if raise_only && v[0] >= f_lo {
            return;
        }
        let f = v[0].clamp(f_lo, f_hi);
        u.fill(0.0); // lost rotors
        for &(j, a, b, c) in &shares {
            // Clamped for rounding only: the interval keeps every rotor within.
            u[j] = (f * a + s * b + s_z * c).clamp(lo, hi);
        }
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
        // Redistribution alone: the tests name any other policy they use.
        Allocator::new(allocation_matrix(&plant), 0.0, 589.0)
            .with_saturation(Saturation::Redistribute)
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

    /// The default layout's Σ y_j² and max |y_j| by hand: 12 rotors at
    /// 3.675 m, azimuths 15° + 30°k, and 6 at 1.95 m, 60°k (vehicle.rs), so
    /// Σ y² = 12 · 3.675²/2 + 6 · 1.95²/2 and max |y| = 3.675 sin 75°.
    fn roll_arms() -> (f64, f64) {
        let sum_y2 = 12.0 * 3.675f64.powi(2) / 2.0 + 6.0 * 1.95f64.powi(2) / 2.0;
        (sum_y2, 3.675 * 75f64.to_radians().sin())
    }

    #[test]
    fn attitude_first_raises_the_collective_just_enough_for_the_torque() {
        // F_T = 0 with a roll torque: no u ≥ 0 meets it. The layout's rows are
        // orthogonal, so each rotor takes F/18 of the collective and
        // τ_x y_j/Σy² of the torque (up to sign); u ≥ 0 at the outermost
        // rotor needs F = 18 τ_x max|y| / Σy².
        let mut a = allocator().with_saturation(Saturation::AttitudeFirst);
        let alpha = vec![1.0; 18];
        let v = Vector4::new(0.0, 1000.0, 0.0, 0.0);
        let mut u = vec![0.0; 18];
        assert!(!a.allocate(&v, &alpha, &mut u), "v is out of reach");
        let (sum_y2, max_y) = roll_arms();
        let f_min = 18.0 * 1000.0 * max_y / sum_y2;
        let applied = a.virtual_control(&alpha, &u);
        assert!(
            (applied - Vector4::new(f_min, 1000.0, 0.0, 0.0)).norm() < 1e-6,
            "{applied}"
        );
        assert!(u.iter().all(|&x| (0.0..=589.0).contains(&x)));
        // Redistribution, on the same v, does not give the torque asked.
        let mut r = allocator();
        let mut u_r = vec![0.0; 18];
        r.allocate(&v, &alpha, &mut u_r);
        assert!((r.virtual_control(&alpha, &u_r)[1] - 1000.0).abs() > 100.0);
    }

    #[test]
    fn attitude_first_keeps_the_torque_direction_at_the_bounds() {
        // A roll torque beyond reach: at the largest fraction s the outermost
        // rotors sit at 0 and 589 N, so F/18 = 589/2 and s τ_x max|y|/Σy² = 589/2:
        // F = 5301 N whatever F_T asked, τ_x = 294.5 Σy²/max|y|, and no pitch or yaw.
        let mut a = allocator().with_saturation(Saturation::AttitudeFirst);
        let alpha = vec![1.0; 18];
        let v = Vector4::new(4400.0, 1.0e5, 0.0, 0.0);
        let mut u = vec![0.0; 18];
        assert!(!a.allocate(&v, &alpha, &mut u));
        let (sum_y2, max_y) = roll_arms();
        let expected = Vector4::new(18.0 * 294.5, 294.5 * sum_y2 / max_y, 0.0, 0.0);
        let applied = a.virtual_control(&alpha, &u);
        assert!(
            (applied - expected).norm() < 1e-6 * expected.norm(),
            "{applied} vs {expected}"
        );
    }

    #[test]
    fn attitude_first_gives_up_yaw_before_roll_and_pitch() {
        let mut a = allocator().with_saturation(Saturation::AttitudeFirst);
        let mut alpha = vec![1.0; 18];
        alpha[0] = 0.0;
        alpha[5] = 0.5;
        let v = Vector4::new(4400.0, 1500.0, -800.0, 5000.0);
        let mut u = vec![0.0; 18];
        assert!(!a.allocate(&v, &alpha, &mut u));
        let applied = a.virtual_control(&alpha, &u);
        assert!(
            (applied[1] - 1500.0).abs() < 1e-6 && (applied[2] + 800.0).abs() < 1e-6,
            "{applied}"
        );
        assert!(
            applied[3] > 0.0 && applied[3] < 5000.0,
            "yaw {}",
            applied[3]
        );
        assert_eq!(u[0], 0.0, "a lost rotor gets nothing");
        assert!(u.iter().all(|&x| (0.0..=589.0).contains(&x)));
    }

    #[test]
    fn a_v_within_reach_is_allocated_alike_by_both_policies() {
        let alpha = vec![1.0; 18];
        let v = Vector4::new(4500.0, 150.0, -220.0, 40.0);
        let (mut u, mut u_af) = (vec![0.0; 18], vec![0.0; 18]);
        assert!(allocator().allocate(&v, &alpha, &mut u));
        let mut af = allocator().with_saturation(Saturation::AttitudeFirst);
        assert!(af.allocate(&v, &alpha, &mut u_af));
        assert_eq!(u, u_af);
    }

    #[test]
    fn too_few_free_rotors_are_not_reported_as_meeting_v() {
        // F_T = 0 with a roll torque cannot be met by u ≥ 0. Redistribution
        // fixes rotors at 0 until two remain; their Ḡ Ḡᵀ has rank 2 and a
        // determinant of rounding (−3e-32 of its diagonal's product), whose
        // "inverse" once gave two rotors 15.85 N each and reported v met.
        let mut a = allocator();
        let alpha = vec![1.0; 18];
        let v = Vector4::new(0.0, 1000.0, 0.0, 0.0);
        let mut u = vec![0.0; 18];
        assert!(!a.allocate(&v, &alpha, &mut u));
        assert!(u.iter().all(|&x| (0.0..=589.0).contains(&x)));
    }

    #[test]
    fn airmode_raises_the_collective_for_the_torque_and_never_lowers_it() {
        let alpha = vec![1.0; 18];
        let (sum_y2, max_y) = roll_arms();
        // Below the least collective for the torque: as attitude first.
        let mut a = allocator().with_saturation(Saturation::Airmode);
        let v = Vector4::new(0.0, 1000.0, 0.0, 0.0);
        let mut u = vec![0.0; 18];
        assert!(!a.allocate(&v, &alpha, &mut u));
        let f_min = 18.0 * 1000.0 * max_y / sum_y2;
        let applied = a.virtual_control(&alpha, &u);
        assert!(
            (applied - Vector4::new(f_min, 1000.0, 0.0, 0.0)).norm() < 1e-6,
            "{applied}"
        );
        // A collective above it, with a torque beyond reach: redistribution's answer.
        let v = Vector4::new(9000.0, 6000.0, 0.0, 0.0);
        let (mut u_air, mut u_red) = (vec![0.0; 18], vec![0.0; 18]);
        assert!(!a.allocate(&v, &alpha, &mut u_air));
        assert!(!allocator().allocate(&v, &alpha, &mut u_red));
        assert_eq!(u_air, u_red);
    }

    /// ½‖W(Ḡu − v)‖² + ½ε‖u‖², the least-squares policy's objective.
    fn lsq_objective(a: &Allocator, alpha: &[f64], v: &Vector4<f64>, u: &[f64]) -> f64 {
        let e = a.virtual_control(alpha, u) - v;
        let w = a.least_squares.weights();
        0.5 * (0..4).map(|r| w[r] * e[r] * e[r]).sum::<f64>()
            + 0.5
                * crate::control::allocation_lsq::NORM_WEIGHT
                * u.iter().map(|x| x * x).sum::<f64>()
    }

    #[test]
    fn least_squares_raises_the_collective_only_as_far_as_the_torque_needs() {
        // F_T = 100 N with τ_x = 1000 N m: u ≥ 0 gives τ_x ≤ F max|y|, so the
        // torque needs F ≥ 1000/max|y| ≈ 282 N, reached by the two outer rotors
        // at ±75° from the x axis (azimuths 75° and 105°: equal y, opposite x,
        // so no pitch). Attitude first, confined to the pseudo-inverse's
        // shares, needs 18 τ_x max|y|/Σy² ≈ 691 N.
        let mut a = allocator().with_saturation(Saturation::LeastSquares);
        let alpha = vec![1.0; 18];
        let v = Vector4::new(100.0, 1000.0, 0.0, 0.0);
        let mut u = vec![0.0; 18];
        assert!(!a.allocate(&v, &alpha, &mut u), "v is out of reach");
        let applied = a.virtual_control(&alpha, &u);
        let (sum_y2, max_y) = roll_arms();
        assert!((applied[1] - 1000.0).abs() < 1.0, "{applied}");
        assert!(applied[2].abs() < 1.0, "{applied}");
        assert!(applied[0] >= applied[1] / max_y - 1e-9, "{applied}");
        assert!(
            applied[0] < 0.5 * 18.0 * 1000.0 * max_y / sum_y2,
            "{applied}"
        );
        assert!(u.iter().all(|&x| (0.0..=589.0).contains(&x)));
    }

    #[test]
    fn least_squares_gives_the_roll_torque_the_bounds_allow() {
        // A roll torque beyond reach: every rotor with y > 0 at 589 N and the
        // rest at 0 gives the most, τ_x = 589 Σ_{y>0} y (the six outer rotors
        // at 15°…165° and the inner ones at 60° and 120°; their x cancel in
        // pairs, so no pitch), and a collective of 8 · 589 N.
        let mut a = allocator().with_saturation(Saturation::LeastSquares);
        let alpha = vec![1.0; 18];
        let v = Vector4::new(4400.0, 1.0e5, 0.0, 0.0);
        let mut u = vec![0.0; 18];
        assert!(!a.allocate(&v, &alpha, &mut u));
        let outer: f64 = (0..6)
            .map(|k| (15.0 + 30.0 * k as f64).to_radians().sin())
            .sum();
        let inner = 2.0 * 60f64.to_radians().sin();
        let tau_max = 589.0 * (3.675 * outer + 1.95 * inner);
        let applied = a.virtual_control(&alpha, &u);
        assert!(
            (applied[1] - tau_max).abs() < 1e-3 * tau_max,
            "{applied} vs {tau_max}"
        );
        assert!(applied[2].abs() < 1.0, "{applied}");
        assert!(
            (applied[0] - 8.0 * 589.0).abs() < 0.01 * 8.0 * 589.0,
            "{applied}"
        );
    }

    #[test]
    fn least_squares_is_nearer_v_than_redistribution_and_never_reverses_the_torque() {
        // Random v out of reach on a vehicle with faults: the policy's answer is
        // the minimiser, so its objective is no larger than at redistribution's
        // answer (a point of the same box); and where redistribution gives a
        // roll–pitch torque pointing away from the one asked, it does not.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut missed, mut reversed) = (0, 0);
        for _ in 0..2000 {
            // One rotor lost and one weakened, a collective near the top
            // (campaigns/rare/hover-gust's lost vehicles) or anywhere.
            let mut alpha = vec![1.0; 18];
            alpha[rng.gen_range(0..18)] = 0.0;
            alpha[rng.gen_range(0..18)] = rng.gen_range(0.2..0.8);
            let v = Vector4::new(
                rng.gen_range(-500.0..7000.0),
                rng.gen_range(-3000.0..3000.0),
                rng.gen_range(-3000.0..3000.0),
                rng.gen_range(-300.0..300.0),
            );
            let (mut u_r, mut u_l) = (vec![0.0; 18], vec![0.0; 18]);
            if allocator().allocate(&v, &alpha, &mut u_r) {
                continue;
            }
            missed += 1;
            let mut l = allocator().with_saturation(Saturation::LeastSquares);
            l.allocate(&v, &alpha, &mut u_l);
            // The solve itself succeeded (a failed one would leave u_r).
            let working: Vec<bool> = alpha.iter().map(|&a| a > LOST_ROTOR_ALPHA).collect();
            let mut again = vec![0.0; 18];
            let columns = l.columns.clone();
            assert!(l.least_squares.solve(
                &columns,
                &alpha,
                &working,
                &v,
                (0.0, 589.0),
                &mut again
            ));
            assert_eq!(again, u_l);
            assert!(u_l.iter().all(|&x| (0.0..=589.0).contains(&x)));
            assert!(
                (0..18).all(|j| alpha[j] > 0.0 || u_l[j] == 0.0),
                "lost rotors get nothing"
            );
            let (j_r, j_l) = (
                lsq_objective(&l, &alpha, &v, &u_r),
                lsq_objective(&l, &alpha, &v, &u_l),
            );
            assert!(j_l <= j_r * (1.0 + 1e-6) + 1e-6, "{v}: {j_l} > {j_r}");
            let dot = |u: &[f64]| {
                let t = l.virtual_control(&alpha, u);
                t[1] * v[1] + t[2] * v[2]
            };
            if dot(&u_r) < 0.0 {
                reversed += 1;
            }
            assert!(
                dot(&u_l) >= 0.0,
                "{v}: reversed to {}",
                l.virtual_control(&alpha, &u_l)
            );
        }
        assert!(
            missed > 100 && reversed > 0,
            "missed {missed}, reversed {reversed}"
        );
    }

    #[test]
    fn least_squares_updated_in_place_answers_as_one_set_up_afresh() {
        // One allocator through a sequence (its solver set up once, then
        // updated) against a new one per v: the same bits, so a flight does
        // not depend on when the solver was set up.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut alpha = vec![1.0; 18];
        alpha[3] = 0.0;
        let mut kept = allocator().with_saturation(Saturation::LeastSquares);
        let mut solved = 0;
        for step in 0..200 {
            alpha[8] = 0.3 + 0.5 * (step as f64 / 200.0); // α̂ moving
            let v = Vector4::new(
                rng.gen_range(4000.0..8000.0),
                rng.gen_range(-8000.0..8000.0),
                rng.gen_range(-8000.0..8000.0),
                rng.gen_range(-400.0..400.0),
            );
            let (mut u_kept, mut u_new) = (vec![0.0; 18], vec![0.0; 18]);
            if kept.allocate(&v, &alpha, &mut u_kept) {
                continue;
            }
            solved += 1;
            let mut fresh = allocator().with_saturation(Saturation::LeastSquares);
            fresh.allocate(&v, &alpha, &mut u_new);
            assert_eq!(u_kept, u_new, "step {step}");
        }
        assert!(solved > 100, "{solved}");
    }

    #[test]
    fn the_closed_form_determinant_is_nalgebras() {
        let a = Matrix4::new(
            4.0, -2.0, 1.0, 3.0, 0.5, 7.0, -1.5, 2.0, 1.0, 0.0, 3.0, -4.0, 2.5, 1.0, 0.0, 6.0,
        );
        for m in [a, a * a.transpose(), Matrix4::identity() * 3.0] {
            let (ours, theirs) = (determinant4(&m), m.determinant());
            assert!(
                (ours - theirs).abs() < 1e-10 * theirs.abs().max(1.0),
                "{ours} vs {theirs}"
            );
        }
    }
}
