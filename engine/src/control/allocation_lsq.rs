//! Prioritised least-squares allocation for a v out of reach (ours; eq. 46
//! is silent on rotor bounds, docs/design-choices.md §7): the u within the
//! bounds whose virtual control is nearest v in a weighted norm that puts the
//! roll and pitch torques far above the collective and the collective far
//! above yaw,
//!
//!   min ½‖W (Ḡ u − v)‖² + ½ ε ‖u‖²   s.t.   u_min ≤ u ≤ u_max,
//!
//! the weighted least-squares allocation of Härkegård (2002, "Efficient
//! active set algorithms for solving constrained least squares problems in
//! aircraft control allocation", IEEE CDC) with the priorities of a
//! multirotor mixer. Unlike the redistributed pseudo-inverse it searches the
//! whole box of thrusts for the nearest answer, which with these weights
//! does not give the roll–pitch torque with its opposite sign (in none of
//! 2 000 random cases; redistribution did in 25), and unlike the
//! attitude-first scaling it
//! is not confined to the pseudo-inverse's shares, so it raises or lowers
//! the collective only as far as the torque needs. ε is the paper's own
//! objective (45), min ‖u‖², as a tie-break. Solved by clarabel; a solve
//! that does not converge leaves the caller's u.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector, Vector4};

/// Weight of the roll and pitch torques' error, per (N m / ℓ)², against the
/// collective's per N²; ℓ is the layout's RMS roll–pitch arm.
pub const ROLL_PITCH_WEIGHT: f64 = 1e4;
/// Weight of the yaw torque's error, per (N m / κ)², κ the RMS yaw moment
/// per newton of thrust: yaw gives way before the collective.
pub const YAW_WEIGHT: f64 = 1e-2;
/// Weight of ‖u‖² (eq. 45) relative to the collective's error.
pub const NORM_WEIGHT: f64 = 1e-4;

/// The weighted least-squares problem of one vehicle layout. Its clarabel
/// solver is set up once per set of working rotors and updated in place
/// after (a fresh set-up gives the same iterates: clarabel starts every
/// solve cold, tested).
pub struct LeastSquaresAllocation {
    /// W² of the module doc, diagonal: [1, w/ℓ², w/ℓ², w_z/κ²].
    weights: Vector4<f64>,
    /// The working rotors the solver was set up for, and the solver.
    solver: Option<(Vec<usize>, DefaultSolver<f64>)>,
}

impl std::fmt::Debug for LeastSquaresAllocation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LeastSquaresAllocation")
            .field("weights", &self.weights)
            .finish_non_exhaustive()
    }
}

impl Clone for LeastSquaresAllocation {
    /// The weights; the clone sets up its own solver when first used.
    fn clone(&self) -> Self {
        Self {
            weights: self.weights,
            solver: None,
        }
    }
}

impl LeastSquaresAllocation {
    /// Weights from the layout's effectiveness matrix G (4 × N, eq. 42).
    pub fn new(g: &DMatrix<f64>) -> Self {
        let n = g.ncols() as f64;
        let rms = |rows: &[usize]| -> f64 {
            let s: f64 = rows
                .iter()
                .map(|&r| g.row(r).iter().map(|x| x * x).sum::<f64>())
                .sum();
            (s / (n * rows.len() as f64)).sqrt()
        };
        let arm = rms(&[1, 2]);
        let yaw = rms(&[3]);
        Self {
            weights: Vector4::new(
                1.0,
                ROLL_PITCH_WEIGHT / (arm * arm),
                ROLL_PITCH_WEIGHT / (arm * arm),
                YAW_WEIGHT / (yaw * yaw),
            ),
            solver: None,
        }
    }

    /// W², the diagonal of the norm: collective, τ_x, τ_y, τ_z.
    pub fn weights(&self) -> &Vector4<f64> {
        &self.weights
    }

    /// Writes into `u` the minimiser for v, with Ḡ's columns `columns[j] ·
    /// alpha[j]` over the rotors `working` (the others get 0). Returns false,
    /// leaving `u`, if clarabel does not solve it.
    pub fn solve(
        &mut self,
        columns: &[Vector4<f64>],
        alpha: &[f64],
        working: &[bool],
        v: &Vector4<f64>,
        bounds: (f64, f64),
        u: &mut [f64],
    ) -> bool {
        let index: Vec<usize> = (0..u.len()).filter(|&j| working[j]).collect();
        let m = index.len();
        if m == 0 {
            return false;
        }
        let gbar = DMatrix::from_fn(4, m, |r, k| columns[index[k]][r] * alpha[index[k]]);
        let w = DMatrix::from_diagonal(&DVector::from_column_slice(self.weights.as_slice()));
        // ½ uᵀ P u + qᵀ u with P = Ḡᵀ W² Ḡ + ε I, q = −Ḡᵀ W² v.
        let p = gbar.transpose() * &w * &gbar + DMatrix::identity(m, m) * NORM_WEIGHT;
        let q = -(gbar.transpose() * &w * DVector::from_column_slice(v.as_slice()));
        let p_upper = upper_triangle_csc(&p);
        let (lo, hi) = bounds;
        let reusable = matches!(&self.solver, Some((set, _)) if *set == index);
        if reusable {
            let (_, solver) = self.solver.as_mut().expect("checked above");
            if solver.update_P(&p_upper.nzval).is_err()
                || solver.update_q(&q.as_slice().to_vec()).is_err()
            {
                self.solver = None;
            }
        }
        if !reusable || self.solver.is_none() {
            // u ≤ u_max and −u ≤ −u_min, as A u + s = b with s ≥ 0.
            let a = CscMatrix::new(
                2 * m,
                m,
                (0..=m).map(|k| 2 * k).collect(),
                (0..m).flat_map(|k| [k, m + k]).collect(),
                (0..m).flat_map(|_| [1.0, -1.0]).collect(),
            );
            let b: Vec<f64> = (0..2 * m).map(|r| if r < m { hi } else { -lo }).collect();
            let cones = [SupportedConeT::NonnegativeConeT(2 * m)];
            match DefaultSolver::new(&p_upper, q.as_slice(), &a, &b, &cones, settings()) {
                Ok(solver) if solver.is_data_update_allowed() => {
                    self.solver = Some((index.clone(), solver));
                }
                _ => return false,
            }
        }
        let (_, solver) = self.solver.as_mut().expect("set up above");
        solver.solve();
        if !matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) {
            return false;
        }
        u.fill(0.0);
        for (k, &j) in index.iter().enumerate() {
            // Clamped for the interior-point method's last digits only.
            u[j] = solver.solution.x[k].clamp(lo, hi);
        }
        true
    }
}

/// The upper triangle of the symmetric `p`, column by column (clarabel's
/// form for P), every entry kept: `CscMatrix::from(..).to_triu()` drops
/// zeros, and a sparsity pattern that moved with the values would refuse
/// the in-place `update_P`.
fn upper_triangle_csc(p: &DMatrix<f64>) -> CscMatrix<f64> {
    let n = p.ncols();
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for c in 0..n {
        for r in 0..=c {
            rowval.push(r);
            nzval.push(p[(r, c)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false) // keeps data updates allowed
        .equilibrate_enable(false) // scaled at set-up, updates would differ
        .max_iter(100)
        .build()
        .expect("constant clarabel settings are valid")
}
