//! Two-stage fault detection and diagnosis (FDD) of the rotors' loss of
//! effectiveness, paper §3.3 (eqs. 47–54, Algorithm 1), as read in
//! docs/design-choices.md §3.7–3.8.
//!
//! **Stage 1** (eqs. 47–50, Algorithm 1 lines 7–19): one adaptive EKF (aEKF)
//! per motor on x_m = [ω, x2], where x2 = α_j d_j is the rotor's *effective*
//! drag coefficient \[N m s²\] (the plant's load torque is α_j d_j ω²,
//! docs/design-choices.md §3.8). Then d̄ = median over rotors of x̂2
//! (Algorithm 1 line 20), the "equivalent drag coefficient".
//!
//! **Stage 2** (eqs. 51–54): recursive least squares with forgetting λ_f on
//! ȳ = Φ α, Φ = Mᵀ = [B G diag(u_c); −k2 d̄ diag(ω²)] (a (4+N)×N matrix). The
//! four attitude/altitude rows are optional (the caller supplies them); the N
//! motor rows come from Stage 1. The batch update (53)–(54) is carried out in
//! its exactly equivalent information form (see [`Fdd::update`]).
//!
//! Everything is preallocated in [`Fdd::new`]; [`Fdd::update`] does not
//! allocate.

use nalgebra::{DMatrix, Vector4};
use serde::{Deserialize, Serialize};

use crate::config_error::{finite, non_negative, positive, ConfigError};
use crate::linalg::{
    cholesky_solve, dot, forget_and_add_rows, inverse_diagonal_entry, jacobi_solve, jacobi_sweeps,
    measure_dominance, with_const_n, Dominance,
};
use crate::vehicle::MotorParams;

/// d̄ is floored at this fraction of the initial drag `drag_init`, so the motor
/// rows of Φ (eq. 52b) keep their sign even if most aEKFs read zero drag (a
/// vehicle in that state is lost anyway; the floor only keeps the numbers sane).
const MEDIAN_DRAG_FLOOR_REL: f64 = 1e-3;

/// Tuning of the two-stage FDD. `Default` is Table 1 of the paper for the two
/// forgetting factors; the paper gives no initial covariances, so those are
/// engineering choices for the motor and sensors of docs/design-choices.md §2
/// (documented per field).
///
/// Process-noise values are per FDD step (the paper's Q(k) is a discrete-time
/// covariance), drag values relative to the `drag_init` passed to [`Fdd::new`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FddConfig {
    /// λ_m, forgetting factor of the adaptive R and Q (eqs. 50d–e), in (0, 1]
    /// (Table 1: 0.956) \[–\].
    pub lambda_m: f64,
    /// λ_f, forgetting factor of the RLS (eqs. 53–54), in (0, 1]
    /// (Table 1: 0.985) \[–\].
    pub lambda_f: f64,
    /// 1σ of the initial speed estimate, √P⁺(0)₁₁ \[rad/s\] (default 1, twice the
    /// sensor's 0.5 rad/s: the first estimate is one measurement).
    pub p0_speed_rad_s: f64,
    /// 1σ of the initial drag estimate relative to `drag_init`,
    /// √P⁺(0)₂₂ / d_init \[–\] (default 0.3: a healthy rotor's drag is known
    /// to tens of per cent before flight).
    pub p0_drag_rel: f64,
    /// Initial process noise on ω, √Q(0)₁₁ per step \[rad/s\] (default 0.05;
    /// current noise of 0.2 A alone gives K_t/I_R · 0.2 A · 10 ms ≈ 0.01 rad/s,
    /// the rest covers model error; eq. 50e adapts it).
    pub q0_speed_rad_s: f64,
    /// Initial process noise on x2 relative to `drag_init`, √Q(0)₂₂ / d_init per
    /// step \[–\] (default 0.01; eq. 50e adapts it).
    pub q0_drag_rel: f64,
    /// Initial measurement noise of ω, √R(0) \[rad/s\] (default 0.5, the rotor
    /// speed sensor's 1σ, docs/design-choices.md §2; eq. 50d adapts it).
    pub r0_speed_rad_s: f64,
    /// Floor on √Q₁₁ per step \[rad/s\] after each eq. 50e update (default
    /// 1e-3: tiny; keeps the speed filter from locking onto its model).
    pub q_floor_speed_rad_s: f64,
    /// Floor on √Q₂₂ / d_init per step \[–\] after each eq. 50e update (default
    /// 1e-3, i.e. a drag random walk of ≈ 1 %/√s at 100 Hz). Eq. 50e alone lets
    /// Q₂₂ decay geometrically while the drag is steady, which would put the
    /// drag filter to sleep before a fault; this floor keeps it awake.
    pub q_floor_drag_rel: f64,
    /// Floor on √R after each eq. 50d update \[rad/s\] (default 1e-3: tiny;
    /// keeps R > 0 so the gain (50b) is defined).
    pub r_floor_speed_rad_s: f64,
    /// Ceiling on √R after each eq. 50d update \[rad/s\] (default 2, four times
    /// the sensor's 1σ). R is the speed *sensor's* noise, known to a small
    /// factor; after an abrupt fault eq. 50d reads the model mismatch in the
    /// residual as sensor noise, R grows, the gain shrinks, the residual grows,
    /// and the filter stops listening to its measurement (ω̂ drifts away from
    /// the measured speed). The ceiling leaves that mismatch to Q (eq. 50e).
    pub r_ceiling_speed_rad_s: f64,
    /// n0 in N(0) = n0 I (eq. 54) \[s⁴/rad², the inverse square of ȳ's unit\]
    /// (default 1e-7). N is the covariance of α̂ per unit ȳ variance, so 1/n0 is
    /// the weight of the prior α̂(0) = 1. A hover motor row weighs
    /// (k2 d̄ ω²)² ≈ 9.3e4 and under λ_f = 0.985 the RLS remembers ≈ 1/(1 − λ_f)
    /// ≈ 67 steps, so its steady N_jj ≈ (1 − λ_f)/(k2 d̄ ω²)² ≈ 1.6e-7: n0 = 1e-7
    /// makes the prior "healthy at take-off" worth one memory length of data,
    /// decaying as λ_f^k, which rides out the aEKFs' first-second transient
    /// (a weak prior, n0 ≫ 1e-7, lets the first noisy drag estimates go
    /// straight into α̂ and pull healthy rotors' α̂ well below 1).
    pub rls_n0: f64,
    /// Wind-up guard: upper bound on each diagonal entry of N (eq. 54), same unit
    /// as `rls_n0` (default 1e-3; this also bounds trace N ≤ N_R · rls_n_max).
    /// Under forgetting an unexcited direction (a stopped rotor: ω = 0 zeroes
    /// its motor row and u_c = 0 its attitude column) grows as λ_f^{−k} without
    /// bound. 1e-3 is the steady N_jj of a rotor turning at ≈ 23 rad/s, below
    /// which a rotor makes no useful force, so the guard never acts on a working
    /// rotor, and a restarted rotor's first row still resets its α̂ (c² N_jj ≥ 1).
    pub rls_n_max: f64,
}

impl Default for FddConfig {
    fn default() -> Self {
        Self {
            lambda_m: 0.956,
            lambda_f: 0.985,
            p0_speed_rad_s: 1.0,
            p0_drag_rel: 0.3,
            q0_speed_rad_s: 0.05,
            q0_drag_rel: 0.01,
            r0_speed_rad_s: 0.5,
            q_floor_speed_rad_s: 1e-3,
            q_floor_drag_rel: 1e-3,
            r_floor_speed_rad_s: 1e-3,
            r_ceiling_speed_rad_s: 2.0,
            rls_n0: 1e-7,
            rls_n_max: 1e-3,
        }
    }
}

impl FddConfig {
    /// Checks every field, naming the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, v) in [("lambda_m", self.lambda_m), ("lambda_f", self.lambda_f)] {
            finite(name, v)?;
            if !(v > 0.0 && v <= 1.0) {
                return Err(ConfigError::new(
                    name,
                    format!("must be in (0, 1], got {v}"),
                ));
            }
        }
        positive("p0_speed_rad_s", self.p0_speed_rad_s)?;
        positive("p0_drag_rel", self.p0_drag_rel)?;
        non_negative("q0_speed_rad_s", self.q0_speed_rad_s)?;
        non_negative("q0_drag_rel", self.q0_drag_rel)?;
        positive("r0_speed_rad_s", self.r0_speed_rad_s)?;
        non_negative("q_floor_speed_rad_s", self.q_floor_speed_rad_s)?;
        non_negative("q_floor_drag_rel", self.q_floor_drag_rel)?;
        positive("r_floor_speed_rad_s", self.r_floor_speed_rad_s)?;
        positive("r_ceiling_speed_rad_s", self.r_ceiling_speed_rad_s)?;
        if self.r_ceiling_speed_rad_s < self.r_floor_speed_rad_s {
            return Err(ConfigError::new(
                "r_ceiling_speed_rad_s",
                format!(
                    "must be >= r_floor_speed_rad_s ({}), got {}",
                    self.r_floor_speed_rad_s, self.r_ceiling_speed_rad_s
                ),
            ));
        }
        positive("rls_n0", self.rls_n0)?;
        positive("rls_n_max", self.rls_n_max)?;
        Ok(())
    }
}

/// The four attitude/altitude rows of the regression (eqs. 51–52), computed by
/// the caller from the inner-loop model (eq. 25).
#[derive(Debug, Clone, Copy)]
pub struct AttitudeRows<'a> {
    /// B(x) G diag(u_c), a 4×N_R matrix: row i, column j is the contribution of
    /// rotor j at full effectiveness to ẍ_i \[rad/s² per unit α for φ, θ, ψ;
    /// m/s² for z\].
    pub regressor: &'a DMatrix<f64>,
    /// ẍ − F(ẋ) (eq. 52a, upper block), same units as the rows of `regressor`.
    pub target: Vector4<f64>,
}

/// What the FDD sees at one sample. A non-finite speed leaves that rotor's aEKF
/// unchanged for the sample (a non-finite current also keeps the previous
/// I_m(k−1)); a non-finite attitude row is skipped.
#[derive(Debug, Clone, Copy)]
pub struct FddInputs<'a> {
    /// T_s, time since the previous sample \[s\], > 0.
    pub dt_s: f64,
    /// Measured rotor speeds ω_j (noisy) \[rad/s\], rotor 1 first, length N_R.
    pub rotor_speed_rad_s: &'a [f64],
    /// Measured motor currents I_m,j at this sample (noisy) \[A\], length N_R.
    pub current_a: &'a [f64],
    /// The attitude/altitude rows of eq. 52, or `None` to run the RLS on the
    /// motor rows only.
    pub attitude_rows: Option<AttitudeRows<'a>>,
}

/// Covariances of the motors' aEKFs (symmetric 2×2, upper triangle stored),
/// one array per entry so the loop over the motors vectorises.
#[derive(Debug, Clone)]
struct MotorCovs {
    /// P⁺ (eq. 50g) \[rad²/s², rad/s · N m s², (N m s²)²\].
    p11: Vec<f64>,
    p12: Vec<f64>,
    p22: Vec<f64>,
    /// Q (eq. 50e), per step, same units as P.
    q11: Vec<f64>,
    q12: Vec<f64>,
    q22: Vec<f64>,
    /// R (eq. 50d) \[rad²/s²\].
    r: Vec<f64>,
}

/// Stage 1: the bank of one aEKF per motor (eqs. 47–50) and the median of
/// their drag estimates (Algorithm 1 line 20).
#[derive(Debug, Clone)]
struct EkfBank {
    /// The aEKFs' constants (k1, k2, k3 of eq. 47, λ_m, the floors).
    gains: EkfGains,
    /// ω̂⁺_j \[rad/s\].
    omega: Vec<f64>,
    /// x̂2⁺_j = α_j d_j \[N m s²\].
    x2: Vec<f64>,
    cov: MotorCovs,
    /// I_m,j(k−1), the input of the next prediction (Algorithm 1 line 9) \[A\].
    current_prev: Vec<f64>,
    /// d̄ \[N m s²\], and the floor it is kept above (see `MEDIAN_DRAG_FLOOR_REL`).
    median_drag: f64,
    median_floor: f64,
}

/// Stage 2: the RLS with forgetting (eqs. 51–54) on α̂, in information form.
#[derive(Debug, Clone)]
struct Rls {
    /// λ_f.
    lambda_f: f64,
    /// n0 of N(0) = n0 I, also the restart value.
    n0: f64,
    /// The wind-up guard's ceiling on N_jj.
    n_max: f64,
    /// α̂_j, in \[0, 1\].
    alpha: Vec<f64>,
    /// Y = N⁻¹, the information matrix of eq. 54, N_R×N_R column-major,
    /// exactly symmetric: the RLS runs in information form (see [`Fdd::update`]).
    y_mat: Vec<f64>,
}

/// Buffers [`Fdd::update`] works in, preallocated so it does not allocate;
/// nothing in them outlives one update.
#[derive(Debug, Clone)]
struct Scratch {
    /// Y's Cholesky factor L (lower, column-major).
    l: Vec<f64>,
    /// The gradient Σ φ_i e_i, then the step of α̂ solved from it.
    g: Vec<f64>,
    /// The finite attitude rows φ, row after row.
    rows: Vec<f64>,
    /// A right-hand side, a solution and a product vector of the solvers.
    rhs: Vec<f64>,
    x: Vec<f64>,
    work: Vec<f64>,
    /// Y's diagonal dominance.
    dominance: Dominance,
    /// The rotors the wind-up screen could not clear.
    screened: Vec<bool>,
    /// The flagged rotors with their exact N_jj.
    flagged: Vec<(usize, f64)>,
    /// The median's sort keys and two rank counts, n each.
    median: Vec<i64>,
}

/// The two-stage FDD of paper §3.3 for N_R rotors.
#[derive(Debug, Clone)]
pub struct Fdd {
    bank: EkfBank,
    rls: Rls,
    scratch: Scratch,
}

impl Fdd {
    /// A filter for `rotor_count` rotors of one motor type.
    ///
    /// `drag_init` is the nominal drag coefficient d_s \[N m s²\] (x̂2⁺(0) for every
    /// rotor, and the scale of the relative drag settings), `omega_init` the
    /// initial speeds ω̂⁺(0) \[rad/s\] (e.g. the first measurement). α̂(0) = 1 and
    /// N(0) = n0 I. The first prediction uses the steady-state current of
    /// (`omega_init`, `drag_init`) as I_m(0).
    pub fn new(
        cfg: &FddConfig,
        motor: &MotorParams,
        rotor_count: usize,
        drag_init: f64,
        omega_init: &[f64],
    ) -> Result<Self, ConfigError> {
        cfg.validate()?;
        if rotor_count == 0 {
            return Err(ConfigError::new("rotor_count", "must be at least 1"));
        }
        positive("drag_init", drag_init)?;
        if omega_init.len() != rotor_count {
            return Err(ConfigError::new(
                "omega_init",
                format!("must have {rotor_count} entries, got {}", omega_init.len()),
            ));
        }
        for (j, &w) in omega_init.iter().enumerate() {
            finite(&format!("omega_init[{j}]"), w)?;
        }
        positive("motor.rotor_inertia_kg_m2", motor.rotor_inertia_kg_m2)?;
        positive("motor.kt_nm_per_a", motor.kt_nm_per_a)?;
        non_negative("motor.damping_nm_s", motor.damping_nm_s)?;

        let i_r = motor.rotor_inertia_kg_m2;
        let (k1, k2, k3) = (motor.damping_nm_s / i_r, 1.0 / i_r, motor.kt_nm_per_a / i_r);
        let sq = |x: f64| x * x;
        let n = rotor_count;
        let cov = MotorCovs {
            p11: vec![sq(cfg.p0_speed_rad_s); n],
            p12: vec![0.0; n],
            p22: vec![sq(cfg.p0_drag_rel * drag_init); n],
            q11: vec![sq(cfg.q0_speed_rad_s); n],
            q12: vec![0.0; n],
            q22: vec![sq(cfg.q0_drag_rel * drag_init); n],
            r: vec![sq(cfg.r0_speed_rad_s); n],
        };
        // Steady-state current of eq. 47 at the initial state: ω̇ = 0.
        let current_prev = omega_init
            .iter()
            .map(|&w| (k1 * w + k2 * drag_init * w * w) / k3)
            .collect();
        let mut y_mat = vec![0.0; n * n];
        for j in 0..n {
            y_mat[j * n + j] = 1.0 / cfg.rls_n0;
        }
        Ok(Self {
            bank: EkfBank {
                gains: EkfGains {
                    k1,
                    k2,
                    k3,
                    lambda_m: cfg.lambda_m,
                    q11_floor: sq(cfg.q_floor_speed_rad_s),
                    q22_floor: sq(cfg.q_floor_drag_rel * drag_init),
                    r_floor: sq(cfg.r_floor_speed_rad_s),
                    r_ceiling: sq(cfg.r_ceiling_speed_rad_s),
                },
                omega: omega_init.to_vec(),
                x2: vec![drag_init; n],
                cov,
                current_prev,
                median_drag: drag_init,
                median_floor: MEDIAN_DRAG_FLOOR_REL * drag_init,
            },
            rls: Rls {
                lambda_f: cfg.lambda_f,
                n0: cfg.rls_n0,
                n_max: cfg.rls_n_max,
                alpha: vec![1.0; n],
                y_mat,
            },
            scratch: Scratch {
                l: vec![0.0; n * n],
                g: vec![0.0; n],
                rows: vec![0.0; 4 * n],
                rhs: vec![0.0; n],
                x: vec![0.0; n],
                work: vec![0.0; n],
                dominance: Dominance::new(n),
                screened: vec![false; n],
                flagged: Vec::with_capacity(n),
                median: vec![0; 3 * n],
            },
        })
    }

    /// Number of rotors N_R.
    pub fn rotor_count(&self) -> usize {
        self.rls.alpha.len()
    }

    /// α̂_j, the estimated effectiveness of each rotor, in \[0, 1\] \[–\].
    pub fn alpha_hat(&self) -> &[f64] {
        &self.rls.alpha
    }

    /// x̂2_j = α_j d_j, each aEKF's effective drag coefficient \[N m s²\].
    pub fn drag_estimates(&self) -> &[f64] {
        &self.bank.x2
    }

    /// d̄, the median of [`Self::drag_estimates`] (Algorithm 1 line 20; floored at
    /// 1e-3 · `drag_init`) \[N m s²\].
    pub fn median_drag(&self) -> f64 {
        self.bank.median_drag
    }

    /// ω̂⁺_j, each aEKF's filtered rotor speed \[rad/s\].
    pub fn speed_estimates(&self) -> &[f64] {
        &self.bank.omega
    }

    /// √R_j, each aEKF's adapted speed-measurement noise (eq. 50d) \[rad/s\].
    pub fn speed_noise_estimate(&self, rotor: usize) -> f64 {
        self.bank.cov.r[rotor].sqrt()
    }

    crate::isa::kernel! {
        /// One FDD sample (Algorithm 1, lines 7–23).
        ///
        /// Stage 2 applies the batch RLS (53)–(54) in information form. With
        /// N̄ = N(k−1)/λ, eq. 54 reads N(k) = N̄ − N̄ M (I + Mᵀ N̄ M)⁻¹ Mᵀ N̄ (pull λ out
        /// of the inverse), i.e. by the matrix inversion lemma
        /// N(k)⁻¹ = λ N(k−1)⁻¹ + Σ_i φ_i φ_iᵀ over the rows φ_iᵀ of Φ = Mᵀ; and eq. 53
        /// gives N(k)⁻¹ α̂(k) = λ N(k−1)⁻¹ α̂(k−1) + Σ_i φ_i ȳ_i, i.e.
        /// α̂(k) = α̂(k−1) + N(k) Σ_i φ_i (ȳ_i − φ_iᵀ α̂(k−1)). So the filter keeps
        /// Y = N⁻¹: Y ← λ Y, Y += φ φᵀ per attitude row, Y_jj += c² per motor row
        /// (c e_jᵀ with c = −k2 d̄ ω̂_j², so one entry), then one solve for the
        /// step of α̂: Jacobi sweeps when Y is strongly diagonally dominant (in
        /// flight it is, ρ ≈ 1e-4: 3–4 sweeps to the rounding level, see
        /// [`Dominance`] and `screen_windup`), Cholesky otherwise. That is the
        /// batch (53)–(54) to rounding, at the cost of one n² update and a solve
        /// per sample instead of the 22 n² of a rank-1 update per row. α̂ is
        /// clamped to \[0, 1\] after the step.
        ///
        /// # Panics
        /// If a slice is not N_R long, the attitude regressor is not 4×N_R, or
        /// `dt_s` is not positive.
        ///
        /// A kernel of `crate::isa`: the widest vectors the CPU has, the same bits.
        pub fn update / update_wide => update_portable(&mut self, inputs: &FddInputs<'_>)
    }

    /// [`Self::update`] as written, for whichever build inlines it.
    #[inline(always)]
    fn update_portable(&mut self, inputs: &FddInputs<'_>) {
        let n = self.rotor_count();
        assert_eq!(
            inputs.rotor_speed_rad_s.len(),
            n,
            "rotor_speed_rad_s length"
        );
        assert_eq!(inputs.current_a.len(), n, "current_a length");
        assert!(inputs.dt_s > 0.0, "dt_s must be > 0, got {}", inputs.dt_s);
        if let Some(rows) = &inputs.attitude_rows {
            assert_eq!(rows.regressor.shape(), (4, n), "attitude regressor shape");
        }
        let (bank, rls, scratch) = (&mut self.bank, &mut self.rls, &mut self.scratch);

        // ---- Stage 1: one aEKF per motor (Algorithm 1 lines 7–19).
        with_const_n!(
            n,
            motor_ekf_steps(
                inputs.dt_s,
                inputs.rotor_speed_rad_s,
                inputs.current_a,
                &mut *bank
            )
        );

        // ---- Algorithm 1 line 20: d̄ = median_j x̂2_j.
        bank.median_drag =
            with_const_n!(n, median(&bank.x2, &mut scratch.median)).max(bank.median_floor);

        // ---- Stage 2: RLS (eqs. 51–54), Algorithm 1 lines 21–23, in information form.
        scratch.g.fill(0.0);
        let mut rows = 0;
        if let Some(att) = &inputs.attitude_rows {
            for i in 0..4 {
                let phi = &mut scratch.rows[rows * n..(rows + 1) * n];
                for (j, v) in phi.iter_mut().enumerate() {
                    *v = att.regressor[(i, j)];
                }
                let y = att.target[i];
                if phi.iter().all(|v| v.is_finite()) && y.is_finite() {
                    let e = y - dot(phi, &rls.alpha);
                    for (g, &p) in scratch.g.iter_mut().zip(phi.iter()) {
                        *g += p * e;
                    }
                    rows += 1;
                }
            }
        }
        let lambda = rls.lambda_f;
        with_const_n!(
            n,
            forget_and_add_rows(&mut rls.y_mat, lambda, &scratch.rows[..rows * n])
        );
        let d_bar = bank.median_drag;
        let k2 = bank.gains.k2;
        for j in 0..n {
            let w = bank.omega[j];
            // Motor row j of eq. 52: φ = −k2 d̄ ω_j² e_j, ȳ_j = ω̇_j + k1 ω_j − k3 I_m,j,
            // with ω_j = ω̂⁺_j and ω̇_j the model derivative (47) at the posterior
            // x̂⁺_j with this sample's current: ω̇ = −k1 ω̂ − k2 x̂2 ω̂² + k3 I_m, so
            // ȳ_j = −k2 x̂2_j ω̂_j² exactly (written so; the current noise cancels).
            // A difference of successive posteriors would add K₁ d/T_s, noise of
            // several rad/s² (≈ a few % of the drag term k2 d ω² ≈ 300 rad/s²)
            // whose drag information the aEKF has already folded into x̂2.
            let c = -k2 * d_bar * w * w;
            let y = -k2 * bank.x2[j] * w * w;
            if c != 0.0 && c.is_finite() && y.is_finite() {
                rls.y_mat[j * n + j] += c * c;
                scratch.g[j] += c * (y - c * rls.alpha[j]);
            }
        }
        // Y's diagonal dominance picks the solver and screens the wind-up guard.
        with_const_n!(n, measure_dominance(&mut scratch.dominance, &rls.y_mat));
        screen_windup(
            &scratch.dominance,
            WINDUP_SCREEN_MARGIN * rls.n_max,
            &mut scratch.screened[..n],
        );
        let jacobi = jacobi_sweeps(scratch.dominance.rho);
        let solved = match jacobi {
            Some(sweeps) => {
                scratch.rhs.copy_from_slice(&scratch.g);
                with_const_n!(
                    n,
                    jacobi_solve(
                        &rls.y_mat,
                        &scratch.dominance.inv_diag,
                        &scratch.rhs,
                        &mut scratch.g,
                        &mut scratch.work,
                        sweeps
                    )
                );
                true
            }
            None => with_const_n!(
                n,
                cholesky_solve(&rls.y_mat, &mut scratch.g, &mut scratch.l)
            ),
        };
        scratch.flagged.clear();
        if solved {
            for (a, &d) in rls.alpha.iter_mut().zip(&scratch.g) {
                *a += d;
            }
            // The wind-up guard needs N_jj only where it could exceed n_max;
            // the screen's bound clears the others (every rotor of a working
            // vehicle), and only the flagged ones are computed exactly.
            for j in 0..n {
                if !scratch.screened[j] {
                    continue;
                }
                let njj = match jacobi {
                    Some(sweeps) => {
                        scratch.rhs.fill(0.0);
                        scratch.rhs[j] = 1.0;
                        with_const_n!(
                            n,
                            jacobi_solve(
                                &rls.y_mat,
                                &scratch.dominance.inv_diag,
                                &scratch.rhs,
                                &mut scratch.x,
                                &mut scratch.work,
                                sweeps
                            )
                        );
                        scratch.x[j]
                    }
                    None => {
                        with_const_n!(n, inverse_diagonal_entry(&scratch.l, j, &mut scratch.x))
                    }
                };
                scratch.flagged.push((j, njj));
            }
        } else {
            // Y not positive definite (a numerical safety net): restart from
            // N = n0 I, keeping α̂.
            rls.y_mat.fill(0.0);
            for k in 0..n {
                rls.y_mat[k * n + k] = 1.0 / rls.n0;
                scratch.flagged.push((k, rls.n0));
            }
        }
        rls.guard_n(&scratch.flagged);
        // The paper clamps the estimates (after the whole step, so the step itself
        // is the exact batch RLS above).
        for a in &mut rls.alpha {
            *a = if a.is_finite() {
                a.clamp(0.0, 1.0)
            } else {
                1.0
            };
        }
    }

    /// Y = N⁻¹, for tests and diagnostics.
    pub fn information_matrix(&self) -> DMatrix<f64> {
        let n = self.rotor_count();
        DMatrix::from_column_slice(n, n, &self.rls.y_mat)
    }

    /// N = Y⁻¹ (for tests and diagnostics; the filter itself never forms it).
    pub fn covariance(&self) -> DMatrix<f64> {
        let n = self.rotor_count();
        self.information_matrix()
            .try_inverse()
            .unwrap_or_else(|| DMatrix::from_element(n, n, f64::NAN))
    }
}

impl Rls {
    /// Wind-up guard on N: a diagonal entry above `n_max` is brought back to
    /// it by the congruence N ← S N S, S = diag(1, …, s, …, 1), which keeps N
    /// symmetric positive definite and only touches that rotor's row and column;
    /// on Y = N⁻¹ it is Y ← S⁻¹ Y S⁻¹. The congruence leaves every other N_kk
    /// as it was, so the N_jj of `flagged`, all from one Y, stay valid while
    /// the rotors are treated in turn.
    fn guard_n(&mut self, flagged: &[(usize, f64)]) {
        let n = self.alpha.len();
        for &(j, njj) in flagged {
            if njj > self.n_max {
                let inv_s = (njj / self.n_max).sqrt();
                for k in 0..n {
                    self.y_mat[j * n + k] *= inv_s; // column j
                    self.y_mat[k * n + j] *= inv_s; // row j (Y_jj gets 1/s²)
                }
            }
        }
    }
}

/// The wind-up screen flags a rotor when its bound on N_jj exceeds this
/// fraction of `rls_n_max`: the bound is rigorous in exact arithmetic, and the
/// factor 2 leaves room for its own rounding.
const WINDUP_SCREEN_MARGIN: f64 = 0.5;

/// Flags every rotor j whose bound on N_jj (from Y's dominance `dom`, see
/// [`Dominance`]) is above `level` or undefined: only those need an exact
/// N_jj for the wind-up guard. In flight Y's diagonal is the motor rows'
/// (≈ 6e6 at hover) and its off-diagonals the attitude rows' (≈ 1e2), so
/// ρ ≈ 1e-4 … 1e-3, also with a stopped rotor, whose Y_jj has decayed to
/// ≈ 1/rls_n_max: the scaled bound clears every working rotor.
#[inline(always)]
fn screen_windup(dom: &Dominance, level: f64, flagged: &mut [bool]) {
    for (j, f) in flagged.iter_mut().enumerate() {
        // A NaN fails the test and flags the rotor.
        *f = !dom.inverse_diagonal_below(j, level);
    }
}

/// The constants of the motors' aEKFs (Algorithm 1, eqs. 47–50): k1 = B_m/I_R
/// \[1/s\], k2 = 1/I_R \[1/(kg m²)\], k3 = K_t/I_R \[rad/(s² A)\], λ_m, and the
/// floors (squared, absolute units) on Q₁₁, Q₂₂ and R and the ceiling on R.
#[derive(Debug, Clone)]
struct EkfGains {
    k1: f64,
    k2: f64,
    k3: f64,
    lambda_m: f64,
    q11_floor: f64,
    q22_floor: f64,
    r_floor: f64,
    r_ceiling: f64,
}

/// Algorithm 1 lines 8–18 for the first `n` motors, with speeds `z` and
/// currents `current` measured. Branch-free over the motors (a filter whose
/// update is not finite keeps its state, by a select), so the loop vectorises.
#[inline(always)] // into the update kernel (crate::isa)
fn motor_ekf_steps(n: usize, ts: f64, z: &[f64], current: &[f64], bank: &mut EkfBank) {
    let g = &bank.gains;
    let (k1, k2, k3, lm) = (g.k1, g.k2, g.k3, g.lambda_m);
    let (z, current) = (&z[..n], &current[..n]);
    let (omega, x2, current_prev) = (
        &mut bank.omega[..n],
        &mut bank.x2[..n],
        &mut bank.current_prev[..n],
    );
    let c = &mut bank.cov;
    let (p11, p12, p22) = (&mut c.p11[..n], &mut c.p12[..n], &mut c.p22[..n]);
    let (q11, q12, q22, r) = (
        &mut c.q11[..n],
        &mut c.q12[..n],
        &mut c.q22[..n],
        &mut c.r[..n],
    );
    for j in 0..n {
        let w = omega[j];
        let x2_prev = x2[j];
        // Prediction (line 9): Euler on eq. 47 with I_m(k−1).
        let f1 = -k1 * w - k2 * x2_prev * w * w + k3 * current_prev[j];
        let w_pred = w + ts * f1;
        let x2_pred = x2_prev;
        // Line 10: P⁻ = F_d P⁺ F_dᵀ + Q(k−1), F_d = I + T_s F_m, F_m of eq. 48 at
        // x̂⁺(k−1): F_d = [[a11, a12], [0, 1]].
        let a11 = 1.0 + ts * (-k1 - 2.0 * k2 * x2_prev * w);
        let a12 = -ts * k2 * w * w;
        let r1 = a11 * p11[j] + a12 * p12[j]; // (F_d P)₁₁
        let r2 = a11 * p12[j] + a12 * p22[j]; // (F_d P)₁₂
        let m11 = r1 * a11 + r2 * a12 + q11[j];
        let m12 = r2 + q12[j];
        let m22 = p22[j] + q22[j];

        // Correction, H = [1 0] (docs/design-choices.md §3.7). Gain (50b) with R(k−1).
        let r_prev = r[j];
        let s = m11 + r_prev;
        let kg1 = m11 / s;
        let kg2 = m12 / s;
        // Innovation (50a).
        let d = z[j] - w_pred;
        // State update (50f).
        let w_post = w_pred + kg1 * d;
        let x2_post = x2_pred + kg2 * d;
        // Joseph form (50g) with the R that computed K (docs/design-choices.md
        // §3.7): (I − K H) = [[1 − K₁, 0], [−K₂, 1]].
        let gm = 1.0 - kg1;
        let p11_post = gm * gm * m11 + r_prev * kg1 * kg1;
        let p12_post = gm * (m12 - kg2 * m11) + r_prev * kg1 * kg2;
        let p22_post = m22 - 2.0 * kg2 * m12 + kg2 * kg2 * m11 + r_prev * kg2 * kg2;
        // Residual (50c) after the update.
        let eps = z[j] - w_post;
        // Adaptive R (50d) with H P⁻ Hᵀ = P⁻₁₁; floored so R > 0, and capped (see
        // `FddConfig::r_ceiling_speed_rad_s`).
        let r_post = (lm * r_prev + (1.0 - lm) * (eps * eps + m11)).clamp(g.r_floor, g.r_ceiling);
        // Adaptive Q (50e): a convex combination of PSD matrices, so PSD; raising
        // the diagonal to its floor adds a nonnegative diagonal matrix: still PSD.
        let kd1 = kg1 * d;
        let kd2 = kg2 * d;
        let q11_post = (lm * q11[j] + (1.0 - lm) * kd1 * kd1).max(g.q11_floor);
        let q12_post = lm * q12[j] + (1.0 - lm) * kd1 * kd2;
        let q22_post = (lm * q22[j] + (1.0 - lm) * kd2 * kd2).max(g.q22_floor);

        // A filter whose update is not finite keeps its previous state.
        let ok = w_post.is_finite()
            && x2_post.is_finite()
            && p11_post.is_finite()
            && p22_post.is_finite();
        let keep = |new: f64, old: f64| if ok { new } else { old };
        omega[j] = keep(w_post, w);
        x2[j] = keep(x2_post, x2_prev);
        p11[j] = keep(p11_post, p11[j]);
        p12[j] = keep(p12_post, p12[j]);
        p22[j] = keep(p22_post, p22[j]);
        q11[j] = keep(q11_post, q11[j]);
        q12[j] = keep(q12_post, q12[j]);
        q22[j] = keep(q22_post, q22[j]);
        r[j] = keep(r_post, r_prev);
        current_prev[j] = if current[j].is_finite() {
            current[j]
        } else {
            current_prev[j]
        };
    }
}

/// Median of `x` (mean of the two middle values for an even count), by
/// rank counting: x_i fills the sorted positions [#{x_j < x_i}, #{x_j ≤ x_i})
/// in `f64::total_cmp` order, so the middle positions are found with n²
/// branch-free comparisons, where a sort's data-dependent branches
/// mispredict (the drags of healthy rotors differ by noise only and change
/// places every sample). The counts of all the i are advanced together, one
/// pass per x_j (fewer instructions than a count per i). `x` is n long,
/// `scratch` 3n.
#[inline(always)] // into the update kernel (crate::isa)
fn median(n: usize, x: &[f64], scratch: &mut [i64]) -> f64 {
    let x = &x[..n];
    let (keys, counts) = scratch[..3 * n].split_at_mut(n);
    let (below, up_to) = counts.split_at_mut(n);
    for (k, v) in keys.iter_mut().zip(x) {
        *k = total_order_key(*v);
    }
    below.fill(0);
    up_to.fill(0);
    for &kj in keys.iter() {
        for ((b, u), &ki) in below.iter_mut().zip(up_to.iter_mut()).zip(keys.iter()) {
            *b += i64::from(kj < ki);
            *u += i64::from(kj <= ki);
        }
    }
    let (lo, hi) = ((n - 1) / 2, n / 2);
    let (lo, hi) = (lo as i64, hi as i64);
    let (mut v_lo, mut v_hi) = (f64::NAN, f64::NAN);
    for ((&xi, &below), &up_to) in x.iter().zip(below.iter()).zip(up_to.iter()) {
        if below <= lo && lo < up_to {
            v_lo = xi;
        }
        if below <= hi && hi < up_to {
            v_hi = xi;
        }
    }
    if lo == hi {
        v_hi
    } else {
        0.5 * (v_lo + v_hi)
    }
}

/// An integer whose order is `f64::total_cmp`'s (the same transform it uses).
#[inline(always)]
fn total_order_key(v: f64) -> i64 {
    let bits = v.to_bits() as i64;
    bits ^ (((bits >> 63) as u64) >> 1) as i64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    const D_S: f64 = 3.336e-4; // N m s², docs/design-choices.md §2
    const B_S: f64 = 5.957e-3; // N s²
    const HOVER_THRUST: f64 = 245.2; // N per rotor
    const DT: f64 = 0.01; // FDD period, s
    const SUB: usize = 10; // 1 ms RK4 substeps per FDD sample
    const SIGMA_W: f64 = 0.5; // rad/s
    const SIGMA_I: f64 = 0.2; // A

    fn median_of(x: &[f64], keys: &mut [i64]) -> f64 {
        median(x.len(), x, keys)
    }

    #[test]
    fn median_is_the_sorted_middle() {
        // Hand cases (ties, signed zeros, negatives), then random vectors with
        // ties against a full sort.
        let mut keys = vec![0; 3 * 18]; // the median's scratch, 3n
        assert_eq!(median_of(&[3.0, 1.0, 2.0], &mut keys), 2.0);
        assert_eq!(median_of(&[4.0, -1.0, 2.0, 3.0], &mut keys), 2.5);
        assert_eq!(median_of(&[2.0, 2.0, 2.0, 1.0], &mut keys), 2.0);
        assert_eq!(median_of(&[5.0, 1.0, 5.0, 1.0, 5.0], &mut keys), 5.0);
        assert_eq!(median_of(&[7.5], &mut keys), 7.5);
        assert!(median_of(&[0.0, -0.0, -0.0], &mut keys).is_sign_negative());
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for n in [1usize, 2, 7, 18] {
            for trial in 0..300 {
                let x: Vec<f64> = (0..n)
                    .map(|_| {
                        let v = rng.gen::<f64>() - 0.5;
                        if trial % 3 == 0 {
                            (v * 4.0).round()
                        } else {
                            v
                        }
                    })
                    .collect();
                let mut sorted = x.clone();
                sorted.sort_by(f64::total_cmp);
                let expected = if n % 2 == 1 {
                    sorted[n / 2]
                } else {
                    0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
                };
                assert_eq!(
                    median_of(&x, &mut keys).to_bits(),
                    expected.to_bits(),
                    "n {n} trial {trial}: {x:?}"
                );
            }
        }
    }

    fn rk4_motor(p: &MotorParams, omega: f64, throttle: f64, x2: f64, h: f64) -> f64 {
        let f = |w: f64| {
            crate::motor::omega_dot(p, crate::motor::current(p, throttle, w), w, x2 * w * w)
        };
        let k1 = f(omega);
        let k2 = f(omega + 0.5 * h * k1);
        let k3 = f(omega + 0.5 * h * k2);
        let k4 = f(omega + h * k3);
        omega + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    }

    /// Synthetic motors: true speed, throttle schedule and drag. Throttle is held
    /// over each 10 ms sample (ZOH); the current is measured, like the plant's
    /// `measure`, with the throttle applied over the last interval at ω(t_k).
    struct Bench {
        p: MotorParams,
        omega: Vec<f64>,
        throttle: Vec<f64>,
        sigma_hover: Vec<f64>,
        phase: Vec<f64>,
    }

    impl Bench {
        fn new(drags: &[f64]) -> Self {
            let p = MotorParams::default();
            let sigma_hover: Vec<f64> = drags
                .iter()
                .map(|&d| crate::motor::throttle_for_thrust(&p, HOVER_THRUST, B_S, d))
                .collect();
            let omega = vec![(HOVER_THRUST / B_S).sqrt(); drags.len()];
            let phase = (0..drags.len()).map(|j| 0.7 * j as f64).collect();
            Self {
                p,
                omega,
                throttle: sigma_hover.clone(),
                sigma_hover,
                phase,
            }
        }

        /// Gently varying throttle: ±3 % of full scale, periods 3 s and 1.1 s.
        fn set_throttle(&mut self, t: f64) {
            use std::f64::consts::TAU;
            for j in 0..self.omega.len() {
                let ph = self.phase[j];
                self.throttle[j] = self.sigma_hover[j]
                    + 0.02 * (TAU * t / 3.0 + ph).sin()
                    + 0.01 * (TAU * t / 1.1 + 2.0 * ph).sin();
            }
        }

        /// Advances one FDD period with the true drags `x2`.
        fn advance(&mut self, x2: &[f64]) {
            for ((w, &sigma), &x2) in self.omega.iter_mut().zip(&self.throttle).zip(x2) {
                for _ in 0..SUB {
                    *w = rk4_motor(&self.p, *w, sigma, x2, DT / SUB as f64);
                }
            }
        }

        fn measure(&self, rng: &mut ChaCha8Rng, w: &mut [f64], i: &mut [f64]) {
            for j in 0..self.omega.len() {
                let cur = crate::motor::current(&self.p, self.throttle[j], self.omega[j]);
                w[j] = self.omega[j] + SIGMA_W * rng.sample::<f64, _>(StandardNormal);
                i[j] = cur + SIGMA_I * rng.sample::<f64, _>(StandardNormal);
            }
        }
    }

    #[test]
    fn aekf_tracks_a_drag_step() {
        // One motor, x2 = d then 0.5 d from t = 5 s; noise on. Claim: within 5 % of
        // the truth over the whole last second (t ∈ [9, 10] s), i.e. within 4–5 s of
        // the step, and also before the step (t ∈ [4, 5] s). Five seeds.
        let mut worst_pre: f64 = 0.0;
        let mut worst_post: f64 = 0.0;
        let mut settle: f64 = 0.0;
        for seed in 0..5 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut bench = Bench::new(&[D_S]);
            let (mut w, mut i) = ([0.0], [0.0]);
            bench.measure(&mut rng, &mut w, &mut i);
            let mut fdd = Fdd::new(&FddConfig::default(), &bench.p, 1, D_S, &w).unwrap();
            let mut last_out = 0.0; // last time the estimate was outside 5 % after the step
            for k in 1..=1000 {
                let t_prev = (k - 1) as f64 * DT;
                bench.set_throttle(t_prev);
                let x2 = if t_prev < 5.0 { D_S } else { 0.5 * D_S };
                bench.advance(&[x2]);
                let t = k as f64 * DT;
                bench.measure(&mut rng, &mut w, &mut i);
                fdd.update(&FddInputs {
                    dt_s: DT,
                    rotor_speed_rad_s: &w,
                    current_a: &i,
                    attitude_rows: None,
                });
                let err = (fdd.drag_estimates()[0] / x2 - 1.0).abs();
                if (4.0..=5.0).contains(&t) {
                    worst_pre = worst_pre.max(err);
                }
                if t >= 9.0 - 1e-9 {
                    worst_post = worst_post.max(err);
                }
                if t > 5.0 && err > 0.05 {
                    last_out = t;
                }
                // the median of one rotor is that rotor
                assert_eq!(fdd.median_drag(), fdd.drag_estimates()[0]);
            }
            settle = settle.max(last_out - 5.0);
        }
        eprintln!(
            "aekf step: worst rel err before step {worst_pre:.4}, in last second {worst_post:.4}, \
             settle to 5 % {settle:.2} s"
        );
        assert!(worst_pre < 0.05, "before step {worst_pre}");
        assert!(worst_post < 0.05, "after step {worst_post}");
        assert!(settle < 5.0, "settle {settle}");
    }

    #[test]
    fn update_kernel_builds_agree_bit_for_bit() {
        // `crate::isa`: the AVX2 build of the update kernel against the
        // portable one, sample by sample, with attitude rows, through a
        // healthy phase, a total failure (rotor 5 stops: the wind-up guard and
        // its exact N_jj) and a partial one.
        if !crate::isa::wide_vectors() {
            eprintln!("this CPU has no AVX2: only the portable build exists here");
            return;
        }
        let n = 18;
        let drags: Vec<f64> = (0..n).map(|j| D_S * (1.0 + 0.002 * j as f64)).collect();
        let phi_att = attitude_regressor(n);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut bench = Bench::new(&drags);
        let (mut w, mut i) = (vec![0.0; n], vec![0.0; n]);
        bench.measure(&mut rng, &mut w, &mut i);
        let mut portable = Fdd::new(&FddConfig::default(), &bench.p, n, D_S, &w).unwrap();
        let mut wide = portable.clone();
        let mut alpha_true = vec![1.0; n];
        let mut x2 = drags.clone();
        let mut guarded = 0;
        for k in 1..=2500 {
            let t = k as f64 * DT;
            if t > 5.0 {
                alpha_true[4] = 0.0;
            }
            if t > 15.0 {
                alpha_true[11] = 0.5;
            }
            for j in 0..n {
                x2[j] = alpha_true[j] * drags[j];
            }
            bench.set_throttle(t - DT);
            bench.advance(&x2);
            bench.measure(&mut rng, &mut w, &mut i);
            if t > 5.0 {
                // Rotor 5 stopped: its motor rows carry no information, so
                // its N_jj winds up until the guard acts.
                (w[4], i[4]) = (0.0, 0.0);
            }
            let target = Vector4::from_fn(|r, _| {
                (0..n).map(|j| phi_att[(r, j)] * alpha_true[j]).sum::<f64>()
                    + 0.05 * rng.sample::<f64, _>(StandardNormal)
            });
            let inputs = FddInputs {
                dt_s: DT,
                rotor_speed_rad_s: &w,
                current_a: &i,
                attitude_rows: Some(AttitudeRows {
                    regressor: &phi_att,
                    target,
                }),
            };
            portable.update_portable(&inputs);
            // SAFETY: `wide_vectors()` checked above.
            unsafe { wide.update_wide(&inputs) };
            assert_eq!(format!("{wide:?}"), format!("{portable:?}"), "sample {k}");
            guarded += usize::from(!portable.scratch.flagged.is_empty());
        }
        assert!(
            guarded > 0,
            "the wind-up guard's exact N_jj path was never taken"
        );
        assert!(
            portable.alpha_hat()[4] < 0.2,
            "the failure was not diagnosed"
        );
    }

    // Synthetic attitude rows consistent with α (the benchmark's, so the two
    // exercise the same rows): ȳ_att = Φ_att α + noise.
    use crate::bench_cases::attitude_regressor;

    #[test]
    fn rotors_with_faults_are_diagnosed() {
        // 18 rotors, healthy drags d_j = d_s (1 + 0.03 u_j), u_j spread over [−1, 1];
        // rotor 3 (index 2) fails to α = 0 at 10 s, rotor 10 (index 9) to α = 0.5 at
        // 20 s; run to 30 s with attitude rows (noise 0.05 rad/s²) and without.
        // Claims: d̄ within 2 % of the median of the true healthy drags for t ≥ 1 s;
        // faulted α̂ within 0.2 of α from 5 s after its fault on; every rotor while
        // healthy ≥ 0.8 except in the 2 s after a fault. Three seeds each.
        let n = 18;
        let drags: Vec<f64> = (0..n)
            .map(|j| D_S * (1.0 + 0.03 * (2.0 * j as f64 / (n - 1) as f64 - 1.0)))
            .collect();
        let faults = [(2usize, 10.0, 0.0), (9usize, 20.0, 0.5)];
        let mut healthy_sorted: Vec<f64> = (0..n)
            .filter(|j| faults.iter().all(|f| f.0 != *j))
            .map(|j| drags[j])
            .collect();
        healthy_sorted.sort_by(f64::total_cmp);
        let healthy_median = 0.5 * (healthy_sorted[7] + healthy_sorted[8]);
        let phi_att = attitude_regressor(n);

        let mut worst_median: f64 = 0.0;
        let mut worst_fault: f64 = 0.0;
        let mut min_healthy: f64 = 1.0;
        let mut detect = [0.0f64; 2]; // last time out of the 0.2 band after each fault
        for with_att in [false, true] {
            for seed in 0..3 {
                let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
                let mut bench = Bench::new(&drags);
                let mut w = vec![0.0; n];
                let mut i = vec![0.0; n];
                bench.measure(&mut rng, &mut w, &mut i);
                let mut fdd = Fdd::new(&FddConfig::default(), &bench.p, n, D_S, &w).unwrap();
                let mut alpha_true = vec![1.0; n];
                let mut x2 = drags.clone();
                for k in 1..=3000 {
                    let t_prev = (k - 1) as f64 * DT;
                    for &(j, tf, a) in &faults {
                        if t_prev >= tf {
                            alpha_true[j] = a;
                        }
                    }
                    for j in 0..n {
                        x2[j] = alpha_true[j] * drags[j];
                    }
                    bench.set_throttle(t_prev);
                    bench.advance(&x2);
                    let t = k as f64 * DT;
                    bench.measure(&mut rng, &mut w, &mut i);
                    let target = Vector4::from_fn(|r, _| {
                        (0..n).map(|j| phi_att[(r, j)] * alpha_true[j]).sum::<f64>()
                            + 0.05 * rng.sample::<f64, _>(StandardNormal)
                    });
                    let att = AttitudeRows {
                        regressor: &phi_att,
                        target,
                    };
                    fdd.update(&FddInputs {
                        dt_s: DT,
                        rotor_speed_rad_s: &w,
                        current_a: &i,
                        attitude_rows: if with_att { Some(att) } else { None },
                    });
                    let ah = fdd.alpha_hat();
                    assert!(ah.iter().all(|a| (0.0..=1.0).contains(a)));
                    if t >= 1.0 {
                        worst_median =
                            worst_median.max((fdd.median_drag() / healthy_median - 1.0).abs());
                    }
                    let after_fault = faults.iter().any(|f| t >= f.1 && t < f.1 + 2.0);
                    for (j, &aj) in ah.iter().enumerate() {
                        let faulted = faults.iter().find(|f| f.0 == j && t >= f.1);
                        match faulted {
                            Some(&(_, tf, a)) => {
                                let err = (aj - a).abs();
                                if t >= tf + 5.0 {
                                    worst_fault = worst_fault.max(err);
                                }
                                let slot = if j == faults[0].0 { 0 } else { 1 };
                                if err > 0.2 {
                                    detect[slot] = detect[slot].max(t - tf);
                                }
                            }
                            None => {
                                if !after_fault {
                                    min_healthy = min_healthy.min(aj);
                                }
                            }
                        }
                    }
                }
            }
        }
        eprintln!(
            "faults: worst |d̄/healthy median − 1| {worst_median:.4}; worst faulted |α̂ − α| \
             from +5 s {worst_fault:.3}; into the 0.2 band after {:.2} s (α=0), {:.2} s (α=0.5); \
             min healthy α̂ {min_healthy:.3}",
            detect[0], detect[1]
        );
        assert!(worst_median < 0.02, "median {worst_median}");
        assert!(worst_fault < 0.2, "fault {worst_fault}");
        assert!(detect[0] < 5.0 && detect[1] < 5.0, "{detect:?}");
        assert!(min_healthy >= 0.8, "healthy {min_healthy}");
    }

    /// Batch eqs. (54) then (53) with M = Φᵀ (docs/design-choices.md §3.8).
    fn batch_rls(
        n_prev: &DMatrix<f64>,
        alpha_prev: &nalgebra::DVector<f64>,
        phi: &DMatrix<f64>,
        y: &nalgebra::DVector<f64>,
        lambda: f64,
    ) -> (DMatrix<f64>, nalgebra::DVector<f64>) {
        let m = phi.transpose();
        let rows = phi.nrows();
        let inner = DMatrix::<f64>::identity(rows, rows) * lambda + m.transpose() * n_prev * &m;
        let inv = inner.try_inverse().unwrap();
        let n_new = n_prev / lambda - (n_prev / lambda) * &m * inv * m.transpose() * n_prev;
        let alpha = alpha_prev + &n_new * &m * (y - m.transpose() * alpha_prev);
        (n_new, alpha)
    }

    /// One step of the information-form RLS core as `update` runs it (forget,
    /// 4 dense rows, N unit rows, solve), with the Cholesky solver (the
    /// Jacobi one is checked in `jacobi_sweeps_solve_dominant_systems_to_rounding`
    /// and `update_runs_the_batch_rls`), without clamp or guard.
    fn information_step(
        y_mat: &mut [f64],
        alpha: &mut [f64],
        phi_att: &DMatrix<f64>,
        y_att: &[f64],
        c: &[f64],
        y_m: &[f64],
        lambda: f64,
    ) {
        let n = alpha.len();
        let mut g = vec![0.0; n];
        let (mut l, mut x) = (vec![0.0; n * n], vec![0.0; n]);
        // Φ_att row after row, and the gradient of the dense rows.
        let rows: Vec<f64> = phi_att.transpose().as_slice().to_vec();
        for (r, phi) in rows.chunks_exact(n).enumerate() {
            let e = y_att[r] - dot(phi, alpha);
            for (ga, &pa) in g.iter_mut().zip(phi) {
                *ga += pa * e;
            }
        }
        with_const_n!(n, forget_and_add_rows(y_mat, lambda, &rows));
        for j in 0..n {
            y_mat[j * n + j] += c[j] * c[j];
            g[j] += c[j] * (y_m[j] - c[j] * alpha[j]);
        }
        assert!(with_const_n!(n, cholesky_solve(y_mat, &mut g, &mut l)));
        let nd: Vec<f64> = (0..n)
            .map(|j| with_const_n!(n, inverse_diagonal_entry(&l, j, &mut x)))
            .collect();
        for (a, d) in alpha.iter_mut().zip(&g) {
            *a += d;
        }
        // diag(Y⁻¹) from L⁻¹ against nalgebra's inverse.
        let ym = DMatrix::from_column_slice(n, n, y_mat);
        let inv = ym.clone().try_inverse().unwrap();
        for j in 0..n {
            assert!((nd[j] / inv[(j, j)] - 1.0).abs() < 1e-10, "N_jj {j}");
        }
    }

    #[test]
    fn the_windup_screen_clears_only_rotors_it_can_bound() {
        // Y as in flight: a large diagonal (the motor rows, ≈ 6e6), small dense
        // off-diagonals (attitude rows), and some rotors weakly informed (a
        // stopped rotor's Y_jj decays to ≈ 1/rls_n_max). Claims, against
        // nalgebra's inverse: every rotor the screen clears has N_jj below the
        // level; a well-informed rotor is cleared; a rotor whose N_jj exceeds
        // the level is flagged. At n = 5 (runtime size) and 18 (compile time).
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for n in [5, 18] {
            for trial in 0..200 {
                let weak = rng.gen_range(0..n);
                let scale = [1e-3, 0.1, 10.0, 1e3][trial % 4];
                let a = DMatrix::from_fn(4, n, |_, _| rng.gen_range(-3.0..3.0));
                let mut y = a.transpose() * &a * (scale / (1.0 - 0.985));
                for j in 0..n {
                    y[(j, j)] += if j == weak {
                        rng.gen_range(100.0..5000.0)
                    } else {
                        rng.gen_range(1e6..1e7)
                    };
                }
                let level = 5e-4;
                let (_, flagged) = screen(n, &y, level);
                let inv = y.clone().try_inverse().unwrap();
                for j in 0..n {
                    let njj = inv[(j, j)];
                    if !flagged[j] {
                        assert!(njj <= level, "n {n} trial {trial}: N_{j}{j} {njj} cleared");
                    }
                    if njj > level {
                        assert!(flagged[j], "n {n} trial {trial}: rotor {j}");
                    }
                    if j != weak && scale <= 10.0 {
                        assert!(!flagged[j], "n {n} trial {trial}: healthy {j} flagged");
                    }
                }
            }
        }
        // No bound at all when even the scaled Y is not diagonally dominant
        // (ρ = 1.4 here, an SPD Y with eigenvalues 2.4, 0.3, 0.3): all flagged.
        let y = DMatrix::from_fn(3, 3, |a, b| if a == b { 1.0 } else { 0.7 });
        let (dom, flagged) = screen(3, &y, 1e9);
        assert_eq!(flagged, vec![true, true, true]);
        assert!(dom.rho > 1.39 && jacobi_sweeps(dom.rho).is_none());
    }

    /// Y's dominance and the rotors the wind-up screen flags at `level`.
    fn screen(n: usize, y: &DMatrix<f64>, level: f64) -> (Dominance, Vec<bool>) {
        let mut dom = Dominance::new(n);
        with_const_n!(n, measure_dominance(&mut dom, y.as_slice()));
        let mut flagged = vec![false; n];
        screen_windup(&dom, level, &mut flagged);
        (dom, flagged)
    }

    #[test]
    fn information_form_rls_equals_batch() {
        // N = 3 (runtime size) and 18 (compile-time size), Φ = [dense 4×n; diag(c)],
        // random N(k−1) SPD (dense), α, ȳ; ten chained steps. Claim: N = Y⁻¹ and α̂
        // agree with eqs. (53)–(54) computed with explicit inverses to 1e-10
        // (relative to their size).
        for n in [3, 18] {
            let lambda = 0.985;
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            let mut g = || rng.gen_range(-1.0..1.0);
            let a0 = DMatrix::from_fn(n, n, |_, _| g());
            let mut n_b = &a0 * a0.transpose() + DMatrix::identity(n, n) * 0.5;
            let mut al_b = nalgebra::DVector::from_fn(n, |_, _| 0.5 + 0.5 * g());
            let mut y_s: Vec<f64> = n_b.clone().try_inverse().unwrap().as_slice().to_vec();
            let mut al_s: Vec<f64> = al_b.as_slice().to_vec();
            let mut worst: f64 = 0.0;
            for _ in 0..10 {
                let phi_att = DMatrix::from_fn(4, n, |_, _| 2.0 * g());
                let c: Vec<f64> = (0..n).map(|_| 1.5 + g()).collect();
                let y_att: Vec<f64> = (0..4).map(|_| g()).collect();
                let y_m: Vec<f64> = (0..n).map(|_| g()).collect();
                let mut phi = DMatrix::zeros(4 + n, n);
                phi.rows_mut(0, 4).copy_from(&phi_att);
                for j in 0..n {
                    phi[(4 + j, j)] = c[j];
                }
                let y = nalgebra::DVector::from_iterator(4 + n, y_att.iter().chain(&y_m).copied());
                (n_b, al_b) = batch_rls(&n_b, &al_b, &phi, &y, lambda);
                information_step(&mut y_s, &mut al_s, &phi_att, &y_att, &c, &y_m, lambda);
                let n_s = DMatrix::from_column_slice(n, n, &y_s)
                    .try_inverse()
                    .unwrap();
                let dn = (n_s - &n_b).amax() / n_b.amax();
                let da = (nalgebra::DVector::from_column_slice(&al_s) - &al_b).amax()
                    / al_b.amax().max(1.0);
                worst = worst.max(dn).max(da);
            }
            eprintln!(
                "rls n = {n}: worst relative difference information form vs batch {worst:.2e}"
            );
            assert!(worst < 1e-10, "n = {n}: {worst}");
        }
    }

    #[test]
    fn update_runs_the_batch_rls() {
        // Through the public path, N = 3 with attitude rows: one step from α̂ = 1,
        // N(0) = n0 I must equal clamp(batch (53)–(54)) on the rows rebuilt from the
        // aEKF outputs (ω̂⁺, x̂2, d̄) to 1e-10. At hover speeds the motor rows make
        // Y strongly diagonally dominant (the Jacobi solver runs); at a few rad/s
        // they are tiny, the attitude rows' couplings win and Cholesky runs. The
        // wind-up guard's ceiling is raised above n0 so it stays out of the step.
        let n = 3;
        let p = MotorParams::default();
        let cfg = FddConfig {
            rls_n0: 0.3,
            rls_n_max: 10.0,
            ..FddConfig::default()
        };
        for (w0, w_meas, jacobi) in [
            ([200.0, 203.0, 206.0], [201.0, 202.0, 207.0], true),
            ([2.0, 3.0, 4.0], [2.1, 2.9, 4.2], false),
        ] {
            let mut fdd = Fdd::new(&cfg, &p, n, D_S, &w0).unwrap();
            let phi_att = DMatrix::from_row_slice(
                4,
                n,
                &[
                    0.3, -0.2, 0.5, 0.1, 0.4, -0.3, 0.02, -0.02, 0.02, -0.5, -0.5, -0.5,
                ],
            );
            let target = Vector4::new(0.1, 0.1, 0.0, -1.2);
            let current: Vec<f64> = w_meas.iter().map(|w| 0.3 * w).collect();
            fdd.update(&FddInputs {
                dt_s: DT,
                rotor_speed_rad_s: &w_meas,
                current_a: &current,
                attitude_rows: Some(AttitudeRows {
                    regressor: &phi_att,
                    target,
                }),
            });
            assert_eq!(
                jacobi_sweeps(fdd.scratch.dominance.rho).is_some(),
                jacobi,
                "ρ {}",
                fdd.scratch.dominance.rho
            );
            let k2 = 1.0 / p.rotor_inertia_kg_m2;
            let (w, x2, db) = (
                fdd.speed_estimates(),
                fdd.drag_estimates(),
                fdd.median_drag(),
            );
            let mut phi = DMatrix::zeros(4 + n, n);
            phi.rows_mut(0, 4).copy_from(&phi_att);
            let mut y = nalgebra::DVector::zeros(4 + n);
            y.rows_mut(0, 4).copy_from(&target);
            for j in 0..n {
                phi[(4 + j, j)] = -k2 * db * w[j] * w[j];
                y[4 + j] = -k2 * x2[j] * w[j] * w[j];
            }
            let n0 = DMatrix::identity(n, n) * cfg.rls_n0;
            let (n_b, al_b) = batch_rls(
                &n0,
                &nalgebra::DVector::from_element(n, 1.0),
                &phi,
                &y,
                cfg.lambda_f,
            );
            let dn = (fdd.covariance() - &n_b).amax() / n_b.amax();
            let da = fdd
                .alpha_hat()
                .iter()
                .zip(al_b.iter())
                .map(|(a, b)| (a - b.clamp(0.0, 1.0)).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "update vs batch (Jacobi {jacobi}): dN {dn:.2e}, dα {da:.2e}; α̂ {:?}",
                fdd.alpha_hat()
            );
            assert!(dn < 1e-10 && da < 1e-10, "{dn} {da}");
            // the three rotors' drags differ, so the α̂ are not all 1: a real comparison
            assert!(fdd.alpha_hat().iter().any(|&a| a < 0.999));
        }
    }

    #[test]
    fn windup_guard_bounds_n_for_a_stopped_rotor() {
        // Rotor 2 stopped: ω = 0 zeroes its motor row and u_c = 0 its attitude
        // column, so nothing informs α_2. Under λ_f = 0.985 its N_jj would grow by
        // 1/λ_f per step, from n0 = 1e-7 to ≈ 0.37 in 10 s (and overflow within a
        // flight). Claims, after 10 s with attitude rows on every other step (N
        // dense): N_22 = rls_n_max (1e-3), Y = N⁻¹ exactly symmetric, N positive
        // definite, the spinning rotors' N_jj unaffected (< 1e-6, their steady
        // ≈ 1.6e-7), and α̂_2 still 1 (no information, no change).
        let p = MotorParams::default();
        let n = 3;
        let cfg = FddConfig::default();
        let w = [203.0, 0.0, 203.0];
        let i0 = (p.damping_nm_s * 203.0 + D_S * 203.0 * 203.0) / p.kt_nm_per_a;
        let cur = [i0, 0.0, i0];
        let mut fdd = Fdd::new(&cfg, &p, n, D_S, &w).unwrap();
        let mut phi_att = attitude_regressor(n);
        phi_att.column_mut(1).fill(0.0);
        let y = &phi_att * nalgebra::DVector::from_element(n, 1.0);
        for k in 0..1000 {
            let att = AttitudeRows {
                regressor: &phi_att,
                target: Vector4::from_iterator(y.iter().copied()),
            };
            fdd.update(&FddInputs {
                dt_s: DT,
                rotor_speed_rad_s: &w,
                current_a: &cur,
                attitude_rows: if k % 2 == 0 { Some(att) } else { None },
            });
        }
        let nm = fdd.covariance();
        eprintln!(
            "windup: N diag {:?}, α̂ {:?}",
            nm.diagonal().as_slice(),
            fdd.alpha_hat()
        );
        assert!((nm[(1, 1)] / cfg.rls_n_max - 1.0).abs() < 1e-12);
        assert!(nm[(0, 0)] < 1e-6 && nm[(2, 2)] < 1e-6);
        let ym = fdd.information_matrix();
        assert!((&ym - ym.transpose()).amax() == 0.0, "Y exactly symmetric");
        assert!(nm.cholesky().is_some(), "N positive definite");
        assert_eq!(fdd.alpha_hat()[1], 1.0);
    }

    #[test]
    fn validate_names_the_field() {
        assert_eq!(FddConfig::default().validate(), Ok(()));
        let bad = |c: FddConfig| c.validate().unwrap_err().field;
        assert_eq!(
            bad(FddConfig {
                lambda_m: 0.0,
                ..Default::default()
            }),
            "lambda_m"
        );
        assert_eq!(
            bad(FddConfig {
                lambda_m: 1.2,
                ..Default::default()
            }),
            "lambda_m"
        );
        assert_eq!(
            bad(FddConfig {
                lambda_f: f64::NAN,
                ..Default::default()
            }),
            "lambda_f"
        );
        assert_eq!(
            bad(FddConfig {
                r_floor_speed_rad_s: 0.0,
                ..Default::default()
            }),
            "r_floor_speed_rad_s"
        );
        assert_eq!(
            bad(FddConfig {
                q_floor_drag_rel: -1e-3,
                ..Default::default()
            }),
            "q_floor_drag_rel"
        );
        assert_eq!(
            bad(FddConfig {
                rls_n_max: 0.0,
                ..Default::default()
            }),
            "rls_n_max"
        );
        // λ = 1 (no forgetting) is allowed.
        assert!(FddConfig {
            lambda_m: 1.0,
            lambda_f: 1.0,
            ..Default::default()
        }
        .validate()
        .is_ok());
        let p = MotorParams::default();
        let e = Fdd::new(&FddConfig::default(), &p, 2, D_S, &[200.0]).unwrap_err();
        assert_eq!(e.field, "omega_init");
        let e = Fdd::new(&FddConfig::default(), &p, 1, 0.0, &[200.0]).unwrap_err();
        assert_eq!(e.field, "drag_init");
        // serde: defaults fill the gaps, unknown fields are refused.
        let c: FddConfig = toml::from_str("lambda_m = 0.9").unwrap();
        assert_eq!(
            c,
            FddConfig {
                lambda_m: 0.9,
                ..Default::default()
            }
        );
        assert!(toml::from_str::<FddConfig>("lambda = 0.9").is_err());
    }
}
