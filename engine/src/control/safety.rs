//! Adaptive CBF safety filter (paper §3.4, eqs. 55–65), NED frame.
//!
//! The filter minimally modifies the rotor thrust commands of the control
//! allocation, u_nom ∈ Rᴺ \[N\], so that four (optionally five) barrier
//! conditions hold (QP 65):
//!
//! ```text
//!   minimise ‖u − u_nom‖²   s.t.  A_SF u ≤ b_SF (64),   u_min ≤ u ≤ u_max.
//! ```
//!
//! Barriers (eq. 60, with docs/design-choices.md §3.10 for NED; altitude = −z,
//! v_d = ż is positive DOWN):
//!
//! | barrier | definition | kind | condition (63) |
//! |---|---|---|---|
//! | h1, corridor | d_m² − ‖e⊥‖², e⊥ = P⊥(p − p_d) (61) | HOCBF | ḧ1 + k2p ḣ1 + k1p h1 ≥ ε1 |
//! | h2, ceiling | z − z_min, z_min = −h_max | HOCBF | ḧ2 + k2z ḣ2 + k1z h2 ≥ ε2 |
//! | h3, climb rate | v_d − v_d,min, v_d,min = −(max climb rate) | CBF | ḣ3 + k3 h3 ≥ ε3 |
//! | h4, descent rate | v_d,max − v_d | CBF | ḣ4 + k4 h4 ≥ ε4 |
//! | h5, floor (optional) | z_max − z, z_max = −h_min | HOCBF | ḧ5 + k2z ḣ5 + k1z h5 ≥ ε5 |
//!
//! The accelerations come from the adaptive translational model (62):
//! p̈ = F_t + G_t u + Û_t with F_t = \[0, 0, g\]ᵀ (62b) and, because only the
//! thrust row of G L̂ enters (62c), G_t u = −(1/m) r₃ Σⱼ α̂ⱼ uⱼ, r₃ being the
//! third column of the body→NED rotation. Every condition is therefore linear
//! in the *effective thrust* s = Σⱼ α̂ⱼ uⱼ \[N\], and row i of A_SF is
//! cᵢ α̂ᵀ ([`SafetyConstraints`]). The estimates Û_t (ESO for x, y; NN + DO for
//! z, paper §3.4) enter the drift term exactly as in eq. 62a, which is what
//! makes the CBFs "adaptive".
//!
//! # Modelling choices
//! * **P⊥ is held constant over the step** (its derivative is dropped in ḣ1 and
//!   ḧ1). Including Ṗ⊥ in ḧ1 needs P̈⊥, i.e. the reference jerk, which the
//!   filter does not receive; on the default trajectory |Ṗ⊥| ≤ 2|χ̇| ≈ 0.24 s⁻¹
//!   and the dropped terms are products of the along-track and cross-track
//!   errors. With P⊥ constant: ḣ1 = −2 e⊥ᵀ ė and
//!   ḧ1 = −2 ‖P⊥ ė‖² − 2 e⊥ᵀ (p̈ − p̈_d), ė = v − ṗ_d (from eqs. 60a, 61, 62a).
//!   When ‖ṗ_d‖ is below [`SafetyConfig::projection_min_speed_m_s`] (0.1 m/s,
//!   docs/design-choices.md §3.10) P⊥ = I, so h1 bounds the full position error
//!   in hover.
//! * **Robustness margins (Assumption 3.2).** With ‖Ũ_t‖ ≤ δ1 and |Ũ_z| ≤ δ2
//!   the true ḧ (or ḣ) differs from the modelled one by at most |∂ḧ/∂U|·δ:
//!   ∂ḧ1/∂U = −2 e⊥ᵀ, ∂ḧ2/∂U_z = ∂ḣ3/∂U_z = 1, ∂ḣ4/∂U_z = ∂ḧ5/∂U_z = −1. So
//!   ε1 = 2‖e⊥‖δ1 + ε1,0 and ε2..ε5 = δ2 + ε_z,0, with small constants
//!   ε·,0 > 0 keeping ε > 0 as the paper requires. With these margins the
//!   modelled condition implies the true one whenever the estimation error
//!   is within its bound. Errors of α̂ are not covered by Assumption 3.2; fold
//!   them into δ if needed (|Δα|·Σu/m).
//! * **Solver.** One clarabel solver per flight, built in [`SafetyFilter::new`]
//!   with presolve, zero-dropping and equilibration off; each step only the
//!   values of A (fixed pattern) and b are overwritten. The variable is
//!   Δu = u − u_nom, so P = I and q = 0 never change; each barrier row is
//!   scaled to unit norm (a positive row scaling, which leaves the feasible
//!   set unchanged) so the data are well conditioned without equilibration.
//!   Tolerances are tightened to 1e-13 (gap, feasibility): one or two more
//!   interior-point iterations than clarabel's defaults, and the solution
//!   then matches the exact projection to ≈ 1e-7 N instead of ≈ 1e-3 N.
//! * **No solve when not needed.** If u_nom satisfies every condition and the
//!   bounds, it is returned unchanged ([`FilterOutcome::Inactive`]). If only
//!   the bounds are violated and the clamped u_nom satisfies every condition,
//!   the clamp is the QP's exact optimum ([`FilterOutcome::Clipped`]). Since
//!   all rows are multiples of α̂ᵀ, feasibility is decided exactly before the
//!   solve by intersecting intervals of s; an infeasible QP applies u_nom
//!   ([`FilterOutcome::Infeasible`], paper §3.4).

use std::fmt;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::config_error::{finite, non_negative, positive, ConfigError};

/// Maximum number of barrier conditions (h1..h4 and the optional floor h5).
pub const MAX_BARRIERS: usize = 5;

/// Row index of the corridor condition h1 (63a) in [`SafetyConstraints`].
pub const CORRIDOR: usize = 0;
/// Row index of the ceiling condition h2 (63b).
pub const CEILING: usize = 1;
/// Row index of the climb-rate condition h3 (63c).
pub const CLIMB_RATE: usize = 2;
/// Row index of the descent-rate condition h4 (63d).
pub const DESCENT_RATE: usize = 3;
/// Row index of the optional floor condition h5 (present only when
/// [`SafetyConfig::floor_altitude_m`] is set).
pub const FLOOR: usize = 4;

/// Parameters of the safety filter. Defaults: Table 1 gains; limits and
/// margins are our engineering choices for the default trajectory (50–100 m
/// altitude, |v_d| ≤ 2.6 m/s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Filter on (true) or pass u_nom through (false; barriers are still
    /// reported). Default true.
    pub enabled: bool,
    /// d_m, the corridor half-width around the reference path (60a) \[m\].
    /// Default 10 m.
    pub corridor_half_width_m: f64,
    /// h_max, the altitude ceiling; z_min = −h_max (60b, docs/design-choices.md
    /// §3.10) \[m\]. Default 110 m (10 m above the trajectory's 100 m cruise).
    pub ceiling_altitude_m: f64,
    /// h_min, an optional altitude floor; z_max = −h_min, barrier
    /// h5 = z_max − z (not in the paper; docs/design-choices.md §3.10) \[m\].
    /// Default off.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub floor_altitude_m: Option<f64>,
    /// Maximum climb rate; v_d,min = −this (60c) \[m/s\]. Default 3.5 m/s
    /// (the trajectory climbs at ≤ 2.6 m/s).
    pub max_climb_rate_m_s: f64,
    /// Maximum descent rate v_d,max (60d) \[m/s\]. Default 3.5 m/s.
    pub max_descent_rate_m_s: f64,
    /// k1p, gain on h1 in (63a) \[1/s²\]. Table 1: 2.
    pub k1p: f64,
    /// k2p, gain on ḣ1 in (63a) \[1/s\]. Table 1: 3.
    pub k2p: f64,
    /// k1z, gain on h2 (and h5) in (63b) \[1/s²\]. Table 1: 2.
    pub k1z: f64,
    /// k2z, gain on ḣ2 (and ḣ5) in (63b) \[1/s\]. Table 1: 3.
    pub k2z: f64,
    /// k3, gain on h3 in (63c) \[1/s\]. Table 1: 3.
    pub k3: f64,
    /// k4, gain on h4 in (63d) \[1/s\]. Table 1: 3.
    pub k4: f64,
    /// δ1 of Assumption 3.2: bound on ‖Ũ_t‖, the error of the translational
    /// uncertainty estimate \[m/s²\]. Enters ε1 = 2‖e⊥‖δ1 + ε1,0. Default 0.5
    /// (≈ 15 % of the ≈ 3 m/s² a 34 m/s gust causes; the paper's NMAUEE is
    /// ≈ 11–12 %).
    pub uncertainty_bound_m_s2: f64,
    /// δ2 of Assumption 3.2: bound on |Ũ_z| \[m/s²\]. Enters ε2..ε5 = δ2 + ε_z,0.
    /// Default 0.3.
    pub vertical_uncertainty_bound_m_s2: f64,
    /// ε1,0 > 0, the constant part of ε1 (63a) \[m²/s²\]. Default 0.1.
    pub corridor_margin_m2_s2: f64,
    /// ε_z,0 > 0, the constant part of ε2..ε5 (63b–d) \[m/s²\]. Default 0.05.
    pub vertical_margin_m_s2: f64,
    /// Below this reference speed ‖ṗ_d‖ the corridor uses P⊥ = I (61c,
    /// docs/design-choices.md §3.10) \[m/s\]. Default 0.1.
    pub projection_min_speed_m_s: f64,
    /// Keep the nominal torques: add G_τ L̂ (u − u_nom) = 0 to the QP (ours,
    /// on by default). Model (62) sees only the total thrust, so (65) alone
    /// moves every rotor by the same α̂-weighted amount, which in a faulted
    /// vehicle (asymmetric α̂) creates roll and pitch moments the attitude loop
    /// did not ask for; in the §4.5 experiment that diverges. With the
    /// equalities the filter changes the thrust and nothing else, and the
    /// optimum is the minimum-norm reallocation of [T, τ_nom].
    pub preserve_torques: bool,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            corridor_half_width_m: 10.0,
            ceiling_altitude_m: 110.0,
            floor_altitude_m: None,
            max_climb_rate_m_s: 3.5,
            max_descent_rate_m_s: 3.5,
            k1p: 2.0,
            k2p: 3.0,
            k1z: 2.0,
            k2z: 3.0,
            k3: 3.0,
            k4: 3.0,
            uncertainty_bound_m_s2: 0.5,
            vertical_uncertainty_bound_m_s2: 0.3,
            corridor_margin_m2_s2: 0.1,
            vertical_margin_m_s2: 0.05,
            projection_min_speed_m_s: 0.1,
            preserve_torques: true,
        }
    }
}

impl SafetyConfig {
    /// Checks every field; the error names the offending one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("corridor_half_width_m", self.corridor_half_width_m)?;
        finite("ceiling_altitude_m", self.ceiling_altitude_m)?;
        if let Some(floor) = self.floor_altitude_m {
            finite("floor_altitude_m", floor)?;
            if floor >= self.ceiling_altitude_m {
                return Err(ConfigError::new(
                    "floor_altitude_m",
                    format!(
                        "must be below ceiling_altitude_m ({}), got {floor}",
                        self.ceiling_altitude_m
                    ),
                ));
            }
        }
        positive("max_climb_rate_m_s", self.max_climb_rate_m_s)?;
        positive("max_descent_rate_m_s", self.max_descent_rate_m_s)?;
        positive("k1p", self.k1p)?;
        positive("k2p", self.k2p)?;
        positive("k1z", self.k1z)?;
        positive("k2z", self.k2z)?;
        positive("k3", self.k3)?;
        positive("k4", self.k4)?;
        non_negative("uncertainty_bound_m_s2", self.uncertainty_bound_m_s2)?;
        non_negative(
            "vertical_uncertainty_bound_m_s2",
            self.vertical_uncertainty_bound_m_s2,
        )?;
        positive("corridor_margin_m2_s2", self.corridor_margin_m2_s2)?;
        positive("vertical_margin_m_s2", self.vertical_margin_m_s2)?;
        positive("projection_min_speed_m_s", self.projection_min_speed_m_s)?;
        Ok(())
    }

    /// Number of barrier conditions: 4, or 5 with the floor.
    pub fn barrier_count(&self) -> usize {
        if self.floor_altitude_m.is_some() {
            5
        } else {
            4
        }
    }
}

/// Barrier values (eq. 60). Negative means the constraint is violated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Barriers {
    /// h1 = d_m² − ‖e⊥‖² (60a) \[m²\].
    pub corridor_m2: f64,
    /// h2 = z − z_min = h_max − altitude (60b) \[m\].
    pub ceiling_m: f64,
    /// h3 = v_d − v_d,min = v_d + max climb rate (60c) \[m/s\].
    pub climb_rate_m_s: f64,
    /// h4 = v_d,max − v_d (60d) \[m/s\].
    pub descent_rate_m_s: f64,
    /// h5 = z_max − z = altitude − h_min, when a floor is configured \[m\].
    pub floor_m: Option<f64>,
}

impl Barriers {
    /// True when every barrier is ≥ 0 (the state is in the safe set).
    pub fn all_safe(&self) -> bool {
        self.corridor_m2 >= 0.0
            && self.ceiling_m >= 0.0
            && self.climb_rate_m_s >= 0.0
            && self.descent_rate_m_s >= 0.0
            && self.floor_m.into_iter().all(|h| h >= 0.0)
    }

    /// Cross-track error ‖e⊥‖ = √(d_m² − h1) implied by h1 \[m\], given d_m.
    pub fn cross_track_m(&self, corridor_half_width_m: f64) -> f64 {
        (corridor_half_width_m * corridor_half_width_m - self.corridor_m2)
            .max(0.0)
            .sqrt()
    }
}

/// One flag per barrier condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct BarrierFlags {
    /// Corridor, h1.
    pub corridor: bool,
    /// Ceiling, h2.
    pub ceiling: bool,
    /// Climb rate, h3.
    pub climb_rate: bool,
    /// Descent rate, h4.
    pub descent_rate: bool,
    /// Floor, h5 (always false without a floor).
    pub floor: bool,
}

impl BarrierFlags {
    /// True if any flag is set.
    pub fn any(&self) -> bool {
        self.corridor || self.ceiling || self.climb_rate || self.descent_rate || self.floor
    }

    /// The flags in row order ([`CORRIDOR`], [`CEILING`], …, [`FLOOR`]).
    pub fn as_array(&self) -> [bool; MAX_BARRIERS] {
        [
            self.corridor,
            self.ceiling,
            self.climb_rate,
            self.descent_rate,
            self.floor,
        ]
    }

    fn from_array(a: [bool; MAX_BARRIERS]) -> Self {
        Self {
            corridor: a[CORRIDOR],
            ceiling: a[CEILING],
            climb_rate: a[CLIMB_RATE],
            descent_rate: a[DESCENT_RATE],
            floor: a[FLOOR],
        }
    }
}

/// What the filter did in one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FilterOutcome {
    /// The filter is configured off: u_nom returned.
    Disabled,
    /// u_nom satisfies every condition and bound: returned unchanged, no solve.
    Inactive,
    /// u_nom violated only the rotor bounds and its clamp satisfies every
    /// condition: the clamp (the QP's exact optimum) returned, no solve.
    Clipped,
    /// The QP (65) was solved; its solution returned.
    Solved,
    /// No u within the bounds satisfies every condition (paper §3.4): u_nom
    /// returned.
    Infeasible,
    /// The solver stopped without a solution (iteration limit, numerical
    /// error): u_nom returned.
    SolverFailed,
    /// An input was NaN or infinite (or the mass not positive): u_nom returned.
    NonFiniteInput,
}

impl FilterOutcome {
    /// True when the returned u differs from u_nom because of the filter.
    pub fn modified(&self) -> bool {
        matches!(self, Self::Clipped | Self::Solved)
    }

    /// True when the filter wanted to act but could not (u_nom applied).
    pub fn failed(&self) -> bool {
        matches!(
            self,
            Self::Infeasible | Self::SolverFailed | Self::NonFiniteInput
        )
    }
}

/// Result of one filter step (the safe u itself goes to the caller's buffer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterStep {
    /// What happened.
    pub outcome: FilterOutcome,
    /// Barrier values at the step's state (eq. 60).
    pub barriers: Barriers,
    /// Conditions binding at the returned u (only for [`FilterOutcome::Solved`];
    /// binding = dual multiplier larger than the slack).
    pub active: BarrierFlags,
    /// Conditions (63) that u_nom violates (all false when disabled or on
    /// non-finite input).
    pub violated_by_nominal: BarrierFlags,
    /// Interior-point iterations spent (0 without a solve).
    pub iterations: u32,
}

/// Per-step inputs of the filter. All vectors in NED.
#[derive(Debug, Clone, Copy)]
pub struct SafetyInputs<'a> {
    /// p, position (measured/estimated) \[m\].
    pub position_ned: Vector3<f64>,
    /// v = ṗ, velocity \[m/s\]; v.z = v_d is positive down.
    pub velocity_ned: Vector3<f64>,
    /// p_d, reference position \[m\].
    pub ref_position_ned: Vector3<f64>,
    /// ṗ_d, reference velocity \[m/s\].
    pub ref_velocity_ned: Vector3<f64>,
    /// p̈_d, reference acceleration \[m/s²\].
    pub ref_acceleration_ned: Vector3<f64>,
    /// Euler angles \[φ, θ, ψ\] (ZYX, body FRD → NED) \[rad\].
    pub euler_rad: Vector3<f64>,
    /// m, the controller's nominal mass \[kg\].
    pub mass_kg: f64,
    /// g \[m/s²\].
    pub gravity_m_s2: f64,
    /// Û_t = \[Û_x, Û_y, Û_z\], uncertainty estimates as accelerations (62a)
    /// \[m/s²\].
    pub uncertainty_ned: Vector3<f64>,
    /// α̂ⱼ, the FDD's effectiveness estimates (L̂ = diag α̂, 62c) \[–\], N long.
    pub alpha_hat: &'a [f64],
    /// u_nom, nominal rotor thrust commands from the allocation \[N\], N long.
    pub u_nom: &'a [f64],
    /// u_min, per-rotor lower thrust bounds \[N\], N long.
    pub u_min: &'a [f64],
    /// u_max, per-rotor upper thrust bounds \[N\], N long.
    pub u_max: &'a [f64],
    /// Rows τ_x, τ_y, τ_z of G (eq. 42) for each rotor \[m\], N long; used
    /// when `preserve_torques` is on (may be empty otherwise).
    pub torque_rows: &'a [[f64; 3]],
}

/// The conditions (63) in the factored form of (64): row i of A_SF is
/// `thrust_coeff[i] · α̂ᵀ` and b_SF,i = `rhs[i]`, i.e. condition i reads
/// `thrust_coeff[i] · s ≤ rhs[i]` with s = Σⱼ α̂ⱼ uⱼ \[N\].
///
/// Units: row [`CORRIDOR`] has c in m²/(s² N) and b in m²/s²; the other rows
/// c in 1/kg and b in m/s². Rows at and beyond `rows` are unused (c = 0,
/// b = +∞).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConstraints {
    /// cᵢ, sensitivity of condition i to the effective thrust.
    pub thrust_coeff: [f64; MAX_BARRIERS],
    /// bᵢ, right-hand side (margins εᵢ already subtracted).
    pub rhs: [f64; MAX_BARRIERS],
    /// εᵢ, the robustness margins used (Assumption 3.2).
    pub margins: [f64; MAX_BARRIERS],
    /// Number of rows in use: 4, or 5 with the floor.
    pub rows: usize,
}

impl SafetyConstraints {
    /// bᵢ − cᵢ s: the slack of condition i at effective thrust s \[N\]
    /// (≥ 0 means satisfied).
    pub fn slack(&self, i: usize, effective_thrust_n: f64) -> f64 {
        self.rhs[i] - self.thrust_coeff[i] * effective_thrust_n
    }
}

/// The corridor's projection P⊥ (61b–c): I − T Tᵀ with T = ṗ_d/‖ṗ_d‖, or I
/// when ‖ṗ_d‖ < `min_speed` \[m/s\].
pub fn cross_track_projection(ref_velocity_ned: &Vector3<f64>, min_speed: f64) -> Matrix3<f64> {
    let speed = ref_velocity_ned.norm();
    if speed < min_speed || !speed.is_finite() {
        Matrix3::identity()
    } else {
        let t = ref_velocity_ned / speed;
        Matrix3::identity() - t * t.transpose()
    }
}

/// Barrier values h1..h4 (and h5 with a floor) of eq. 60 at a state. Pure, so
/// the caller can log them whether or not the filter is on.
///
/// Positions in m, velocities in m/s, NED.
pub fn barriers(
    cfg: &SafetyConfig,
    position_ned: &Vector3<f64>,
    velocity_ned: &Vector3<f64>,
    ref_position_ned: &Vector3<f64>,
    ref_velocity_ned: &Vector3<f64>,
) -> Barriers {
    let p_perp = cross_track_projection(ref_velocity_ned, cfg.projection_min_speed_m_s);
    let e_perp = p_perp * (position_ned - ref_position_ned); // (61a)
    let d = cfg.corridor_half_width_m;
    let z = position_ned.z;
    let v_d = velocity_ned.z;
    Barriers {
        corridor_m2: d * d - e_perp.norm_squared(),       // (60a)
        ceiling_m: z + cfg.ceiling_altitude_m,            // (60b), z_min = −h_max
        climb_rate_m_s: v_d + cfg.max_climb_rate_m_s,     // (60c), v_d,min = −climb
        descent_rate_m_s: cfg.max_descent_rate_m_s - v_d, // (60d)
        floor_m: cfg.floor_altitude_m.map(|h_min| -h_min - z), // z_max = −h_min
    }
}

/// r₃, the third column of the body→NED rotation (62c): the body z axis in NED.
#[inline]
fn thrust_axis(euler_rad: &Vector3<f64>) -> Vector3<f64> {
    let (sphi, cphi) = euler_rad.x.sin_cos();
    let (sth, cth) = euler_rad.y.sin_cos();
    let (spsi, cpsi) = euler_rad.z.sin_cos();
    Vector3::new(
        cpsi * sth * cphi + spsi * sphi,
        spsi * sth * cphi - cpsi * sphi,
        cphi * cth,
    )
}

/// The conditions (63a–d, and the floor) as rows of (64) at the inputs' state.
/// Uses the state, reference, attitude, mass, g and Û of `inp`; α̂ only
/// enters as the common row factor (see [`SafetyConstraints`]).
pub fn constraints(cfg: &SafetyConfig, inp: &SafetyInputs<'_>) -> SafetyConstraints {
    let m = inp.mass_kg;
    let r3 = thrust_axis(&inp.euler_rad);
    // (62): p̈ = a0 + b s, a0 = F_t + Û_t, b = −r₃/m (per N of effective thrust).
    let a0 = Vector3::new(0.0, 0.0, inp.gravity_m_s2) + inp.uncertainty_ned;
    let bvec = -r3 / m;

    let mut c = [0.0; MAX_BARRIERS];
    let mut rhs = [f64::INFINITY; MAX_BARRIERS];
    let mut eps = [0.0; MAX_BARRIERS];

    // h1 (60a, 61), HOCBF (63a), P⊥ constant over the step:
    //   ḣ1 = −2 e⊥ᵀ ė,  ḧ1 = −2‖P⊥ė‖² − 2 e⊥ᵀ(a0 + b s − p̈_d).
    let p_perp = cross_track_projection(&inp.ref_velocity_ned, cfg.projection_min_speed_m_s);
    let e = inp.position_ned - inp.ref_position_ned;
    let e_dot = inp.velocity_ned - inp.ref_velocity_ned;
    let e_perp = p_perp * e;
    let e_perp_dot = p_perp * e_dot;
    let d = cfg.corridor_half_width_m;
    let h1 = d * d - e_perp.norm_squared();
    let h1_dot = -2.0 * e_perp.dot(&e_dot);
    let h1_ddot_drift =
        -2.0 * e_perp_dot.norm_squared() - 2.0 * e_perp.dot(&(a0 - inp.ref_acceleration_ned));
    eps[CORRIDOR] = 2.0 * e_perp.norm() * cfg.uncertainty_bound_m_s2 + cfg.corridor_margin_m2_s2;
    // ḧ1 drift − 2(e⊥·b) s + k2p ḣ1 + k1p h1 ≥ ε1  ⇔  2(e⊥·b) s ≤ …
    c[CORRIDOR] = 2.0 * e_perp.dot(&bvec);
    rhs[CORRIDOR] = h1_ddot_drift + cfg.k2p * h1_dot + cfg.k1p * h1 - eps[CORRIDOR];

    // Vertical: p̈_z = a0_z + b_z s with b_z = −r₃z/m.
    let z = inp.position_ned.z;
    let v_d = inp.velocity_ned.z;
    let bz = bvec.z;
    let eps_z = cfg.vertical_uncertainty_bound_m_s2 + cfg.vertical_margin_m_s2;

    // h2 = z + h_max (60b), HOCBF (63b): a0_z + b_z s + k2z v_d + k1z h2 ≥ ε2.
    let h2 = z + cfg.ceiling_altitude_m;
    eps[CEILING] = eps_z;
    c[CEILING] = -bz;
    rhs[CEILING] = a0.z + cfg.k2z * v_d + cfg.k1z * h2 - eps_z;

    // h3 = v_d + climb (60c), CBF (63c): a0_z + b_z s + k3 h3 ≥ ε3.
    let h3 = v_d + cfg.max_climb_rate_m_s;
    eps[CLIMB_RATE] = eps_z;
    c[CLIMB_RATE] = -bz;
    rhs[CLIMB_RATE] = a0.z + cfg.k3 * h3 - eps_z;

    // h4 = descent − v_d (60d), CBF (63d): −a0_z − b_z s + k4 h4 ≥ ε4.
    let h4 = cfg.max_descent_rate_m_s - v_d;
    eps[DESCENT_RATE] = eps_z;
    c[DESCENT_RATE] = bz;
    rhs[DESCENT_RATE] = -a0.z + cfg.k4 * h4 - eps_z;

    // h5 = −h_min − z (floor), HOCBF with k1z, k2z: −a0_z − b_z s − k2z v_d + k1z h5 ≥ ε5.
    let rows = if let Some(h_min) = cfg.floor_altitude_m {
        let h5 = -h_min - z;
        eps[FLOOR] = eps_z;
        c[FLOOR] = bz;
        rhs[FLOOR] = -a0.z - cfg.k2z * v_d + cfg.k1z * h5 - eps_z;
        5
    } else {
        4
    };

    SafetyConstraints {
        thrust_coeff: c,
        rhs,
        margins: eps,
        rows,
    }
}

/// Errors building a [`SafetyFilter`].
#[derive(Debug, thiserror::Error)]
pub enum SafetyFilterError {
    /// A configuration value (or the rotor count) is out of range.
    #[error("invalid safety filter configuration: {0}")]
    Config(#[from] ConfigError),
    /// clarabel refused the problem (a bug: the data are ours).
    #[error("the safety QP solver could not be built: {0}")]
    Solver(String),
}

/// The adaptive CBF safety filter: one per flight (it owns the QP solver).
pub struct SafetyFilter {
    cfg: SafetyConfig,
    n: usize,
    nb: usize,
    /// Equality rows ahead of the inequalities: 3 with `preserve_torques`, else 0.
    neq: usize,
    /// None when the filter is disabled.
    solver: Option<DefaultSolver<f64>>,
    /// Values of A in CSC order: column j holds neq torque entries (rows
    /// 0..neq), nb barrier entries, then +1 (row neq + nb + j) and −1 (row
    /// neq + nb + N + j).
    a_values: Vec<f64>,
    /// b: neq zeros, nb barrier rows, u_max − u_nom (N), u_nom − u_min (N).
    b_values: Vec<f64>,
    solves: u64,
    /// Decide infeasibility exactly before calling the solver (always on
    /// outside tests, where it is switched off to exercise clarabel's own
    /// infeasibility detection).
    precheck: bool,
}

impl fmt::Debug for SafetyFilter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SafetyFilter")
            .field("cfg", &self.cfg)
            .field("rotor_count", &self.n)
            .field("barrier_rows", &self.nb)
            .field("solves", &self.solves)
            .finish_non_exhaustive()
    }
}

fn qp_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .equilibrate_enable(false)
        .max_iter(100)
        .tol_gap_abs(1e-13)
        .tol_gap_rel(1e-13)
        .tol_feas(1e-13)
        .tol_ktratio(1e-10) // see the module doc: accuracy ≈ 1e-7 N
        .build()
        .expect("constant clarabel settings are valid")
}

impl SafetyFilter {
    /// Validates `cfg` and, when enabled, builds the QP solver for
    /// `rotor_count` rotors (the only allocation of the filter's life).
    pub fn new(cfg: &SafetyConfig, rotor_count: usize) -> Result<Self, SafetyFilterError> {
        cfg.validate()?;
        if rotor_count == 0 {
            return Err(ConfigError::new("rotor_count", "must be at least 1").into());
        }
        let n = rotor_count;
        let nb = cfg.barrier_count();
        let neq = if cfg.preserve_torques { 3 } else { 0 };
        let m = neq + nb + 2 * n;

        // Fixed CSC pattern of A (m × n): every column has neq + nb + 2 entries.
        let per_col = neq + nb + 2;
        let colptr: Vec<usize> = (0..=n).map(|j| j * per_col).collect();
        let mut rowval = Vec::with_capacity(n * per_col);
        let mut a_values = Vec::with_capacity(n * per_col);
        let placeholder = 1.0 / (n as f64).sqrt(); // a unit-norm barrier row
        for j in 0..n {
            for i in 0..neq {
                rowval.push(i);
                a_values.push(if (j + i) % 2 == 0 {
                    placeholder
                } else {
                    -placeholder
                });
            }
            for i in 0..nb {
                rowval.push(neq + i);
                a_values.push(placeholder);
            }
            rowval.push(neq + nb + j);
            a_values.push(1.0);
            rowval.push(neq + nb + n + j);
            a_values.push(-1.0);
        }
        let mut b_values = vec![1.0; m];
        for b in b_values.iter_mut().take(neq) {
            *b = 0.0;
        }
        for (i, b) in b_values.iter_mut().enumerate().skip(neq).take(nb) {
            *b = 1.0 + i as f64;
        }

        let solver = if cfg.enabled {
            let a = CscMatrix::new(m, n, colptr, rowval, a_values.clone());
            let p = CscMatrix::<f64>::identity(n); // ½‖Δu‖², same minimiser as (65)
            let q = vec![0.0; n];
            let mut cones = Vec::with_capacity(2);
            if neq > 0 {
                cones.push(SupportedConeT::ZeroConeT(neq));
            }
            cones.push(SupportedConeT::NonnegativeConeT(m - neq));
            let solver = DefaultSolver::new(&p, &q, &a, &b_values, &cones, qp_settings())
                .map_err(|e| SafetyFilterError::Solver(e.to_string()))?;
            if !solver.is_data_update_allowed() {
                return Err(SafetyFilterError::Solver(
                    "clarabel does not allow data updates".into(),
                ));
            }
            Some(solver)
        } else {
            None
        };

        Ok(Self {
            cfg: cfg.clone(),
            n,
            nb,
            neq,
            solver,
            a_values,
            b_values,
            solves: 0,
            precheck: true,
        })
    }

    /// The configuration the filter was built with.
    pub fn config(&self) -> &SafetyConfig {
        &self.cfg
    }

    /// N, the number of rotors.
    pub fn rotor_count(&self) -> usize {
        self.n
    }

    /// How many times the QP solver has been called since [`Self::new`].
    pub fn solve_count(&self) -> u64 {
        self.solves
    }

    /// One filter step: writes the safe thrust commands \[N\] into `u_out`
    /// (N long) and reports what happened. Whenever the outcome is not
    /// `Clipped` or `Solved`, `u_out` is a copy of u_nom.
    ///
    /// # Panics
    /// If `u_out` or a slice of `inp` is not N long (a programming error).
    pub fn filter(&mut self, inp: &SafetyInputs<'_>, u_out: &mut [f64]) -> FilterStep {
        let n = self.n;
        assert_eq!(u_out.len(), n, "u_out must have one entry per rotor");
        assert_eq!(
            inp.alpha_hat.len(),
            n,
            "alpha_hat must have one entry per rotor"
        );
        assert_eq!(inp.u_nom.len(), n, "u_nom must have one entry per rotor");
        assert_eq!(inp.u_min.len(), n, "u_min must have one entry per rotor");
        assert_eq!(inp.u_max.len(), n, "u_max must have one entry per rotor");
        assert!(
            self.neq == 0 || inp.torque_rows.len() == n,
            "torque_rows must have one entry per rotor when preserve_torques is on"
        );

        u_out.copy_from_slice(inp.u_nom);
        let cfg = &self.cfg;
        let bar = barriers(
            cfg,
            &inp.position_ned,
            &inp.velocity_ned,
            &inp.ref_position_ned,
            &inp.ref_velocity_ned,
        );
        let mut step = FilterStep {
            outcome: FilterOutcome::Inactive,
            barriers: bar,
            active: BarrierFlags::default(),
            violated_by_nominal: BarrierFlags::default(),
            iterations: 0,
        };
        let Some(solver) = self.solver.as_mut() else {
            step.outcome = FilterOutcome::Disabled;
            return step;
        };
        if !inputs_finite(inp) {
            step.outcome = FilterOutcome::NonFiniteInput;
            return step;
        }

        let con = constraints(cfg, inp);
        let nb = self.nb;
        let s_nom: f64 = inp
            .alpha_hat
            .iter()
            .zip(inp.u_nom)
            .map(|(a, u)| a * u)
            .sum();
        let mut violated = [false; MAX_BARRIERS];
        for (i, v) in violated.iter_mut().enumerate().take(nb) {
            *v = con.thrust_coeff[i] * s_nom > con.rhs[i];
        }
        step.violated_by_nominal = BarrierFlags::from_array(violated);
        let in_box = (0..n).all(|j| inp.u_min[j] <= inp.u_nom[j] && inp.u_nom[j] <= inp.u_max[j]);
        if in_box && !violated.iter().any(|&v| v) {
            return step; // Inactive: u_nom returned exactly, no solve.
        }

        // Exact feasibility: every row is cᵢ α̂ᵀ, so the QP is feasible iff the
        // interval of s allowed by (64) meets the range of s over the box.
        let mut s_lo = 0.0;
        let mut s_hi = 0.0;
        let mut feasible = true;
        for j in 0..n {
            let (lo, hi) = (inp.u_min[j], inp.u_max[j]);
            feasible &= lo <= hi;
            let (x, y) = (inp.alpha_hat[j] * lo, inp.alpha_hat[j] * hi);
            s_lo += x.min(y);
            s_hi += x.max(y);
        }
        for i in 0..nb {
            let (ci, bi) = (con.thrust_coeff[i], con.rhs[i]);
            if ci > 0.0 {
                s_hi = s_hi.min(bi / ci);
            } else if ci < 0.0 {
                s_lo = s_lo.max(bi / ci);
            } else if bi < 0.0 {
                feasible = false; // 0 ≤ bᵢ < 0: no u helps.
            }
        }
        if !feasible || (self.precheck && s_lo > s_hi) {
            step.outcome = FilterOutcome::Infeasible;
            return step;
        }

        // Bounds violated only: the clamp is the exact optimum if it satisfies
        // (64) — unless torques must be kept, which a clamp would change.
        if !in_box && self.neq == 0 {
            let mut s_clamped = 0.0;
            for (j, u) in u_out.iter_mut().enumerate() {
                *u = inp.u_nom[j].clamp(inp.u_min[j], inp.u_max[j]);
                s_clamped += inp.alpha_hat[j] * *u;
            }
            if (0..nb).all(|i| con.thrust_coeff[i] * s_clamped <= con.rhs[i]) {
                step.outcome = FilterOutcome::Clipped;
                return step;
            }
            u_out.copy_from_slice(inp.u_nom);
        }

        // QP in Δu = u − u_nom: min ½‖Δu‖² s.t. rows·Δu ≤ bᵢ − cᵢ s_nom, box.
        let alpha_norm = inp.alpha_hat.iter().map(|a| a * a).sum::<f64>().sqrt();
        // |row·Δu| ≤ ‖Δu‖ ≤ r_cap − 1 over the box, so capping a unit row's
        // right-hand side at r_cap leaves the feasible set unchanged.
        let r_cap = 1.0
            + (0..n)
                .map(|j| {
                    let w = (inp.u_max[j] - inp.u_nom[j])
                        .abs()
                        .max((inp.u_nom[j] - inp.u_min[j]).abs());
                    w * w
                })
                .sum::<f64>()
                .sqrt();
        let neq = self.neq;
        let per_col = neq + nb + 2;
        // Torque rows: (G_τ L̂)_k · Δu = 0, each scaled to unit norm (b = 0).
        for k in 0..neq {
            let norm = (0..n)
                .map(|j| (inp.torque_rows[j][k] * inp.alpha_hat[j]).powi(2))
                .sum::<f64>()
                .sqrt();
            let scale = if norm > 0.0 { 1.0 / norm } else { 0.0 };
            for j in 0..n {
                self.a_values[j * per_col + k] = scale * inp.torque_rows[j][k] * inp.alpha_hat[j];
            }
        }
        for i in 0..nb {
            let ci = con.thrust_coeff[i];
            let g = ci.abs() * alpha_norm;
            let (scale, rhs) = if g > 0.0 {
                (
                    ci.signum() / alpha_norm,
                    ((con.rhs[i] - ci * s_nom) / g).min(r_cap),
                )
            } else {
                (0.0, r_cap) // cᵢ α̂ = 0 and bᵢ ≥ 0 (checked above): never binding.
            };
            for j in 0..n {
                self.a_values[j * per_col + neq + i] = scale * inp.alpha_hat[j];
            }
            self.b_values[neq + i] = rhs;
        }
        for j in 0..n {
            self.b_values[neq + nb + j] = inp.u_max[j] - inp.u_nom[j];
            self.b_values[neq + nb + n + j] = inp.u_nom[j] - inp.u_min[j];
        }
        if solver.update_A(&self.a_values).is_err() || solver.update_b(&self.b_values).is_err() {
            step.outcome = FilterOutcome::SolverFailed;
            return step;
        }
        solver.solve();
        self.solves += 1;
        let sol = &solver.solution;
        step.iterations = sol.iterations;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                for (j, u) in u_out.iter_mut().enumerate() {
                    *u = (inp.u_nom[j] + sol.x[j]).clamp(inp.u_min[j], inp.u_max[j]);
                }
                let mut active = [false; MAX_BARRIERS];
                for (i, a) in active.iter_mut().enumerate().take(nb) {
                    *a = sol.z[neq + i] > sol.s[neq + i];
                }
                step.active = BarrierFlags::from_array(active);
                step.outcome = FilterOutcome::Solved;
            }
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                step.outcome = FilterOutcome::Infeasible;
            }
            _ => step.outcome = FilterOutcome::SolverFailed,
        }
        step
    }
}

fn inputs_finite(inp: &SafetyInputs<'_>) -> bool {
    let vec_ok = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
    let slice_ok = |s: &[f64]| s.iter().all(|x| x.is_finite());
    vec_ok(&inp.position_ned)
        && vec_ok(&inp.velocity_ned)
        && vec_ok(&inp.ref_position_ned)
        && vec_ok(&inp.ref_velocity_ned)
        && vec_ok(&inp.ref_acceleration_ned)
        && vec_ok(&inp.euler_rad)
        && vec_ok(&inp.uncertainty_ned)
        && inp.mass_kg.is_finite()
        && inp.mass_kg > 0.0
        && inp.gravity_m_s2.is_finite()
        && slice_ok(inp.alpha_hat)
        && slice_ok(inp.u_nom)
        && slice_ok(inp.u_min)
        && slice_ok(inp.u_max)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const N: usize = 18;
    const MASS: f64 = 450.0;
    const G: f64 = 9.81;

    /// The paper's QP (65) exactly: no torque equalities.
    fn paper_cfg() -> SafetyConfig {
        SafetyConfig {
            preserve_torques: false,
            ..SafetyConfig::default()
        }
    }

    /// Unequal effectiveness estimates, rotor 3 failed (α̂ = 0).
    fn alpha_hat() -> Vec<f64> {
        vec![
            1.0, 0.95, 0.0, 0.8, 1.0, 0.7, 1.0, 0.9, 0.85, 1.0, 0.6, 1.0, 0.75, 1.0, 0.9, 1.0, 0.5,
            0.95,
        ]
    }

    #[derive(Clone)]
    struct Case {
        p: Vector3<f64>,
        v: Vector3<f64>,
        pd: Vector3<f64>,
        vd: Vector3<f64>,
        ad: Vector3<f64>,
        euler: Vector3<f64>,
        unc: Vector3<f64>,
        alpha: Vec<f64>,
        u_nom: Vec<f64>,
        u_min: Vec<f64>,
        u_max: Vec<f64>,
    }

    impl Case {
        fn inputs(&self) -> SafetyInputs<'_> {
            SafetyInputs {
                position_ned: self.p,
                velocity_ned: self.v,
                ref_position_ned: self.pd,
                ref_velocity_ned: self.vd,
                ref_acceleration_ned: self.ad,
                euler_rad: self.euler,
                mass_kg: MASS,
                gravity_m_s2: G,
                uncertainty_ned: self.unc,
                alpha_hat: &self.alpha,
                u_nom: &self.u_nom,
                u_min: &self.u_min,
                u_max: &self.u_max,
                torque_rows: &[],
            }
        }

        fn r33(&self) -> f64 {
            self.euler.x.cos() * self.euler.y.cos()
        }

        /// Σ α̂ⱼ uⱼ.
        fn s(&self, u: &[f64]) -> f64 {
            self.alpha.iter().zip(u).map(|(a, u)| a * u).sum()
        }

        /// Vertical acceleration of model (62) for thrusts u, written out by hand.
        fn accel_z(&self, u: &[f64]) -> f64 {
            G + self.unc.z - self.r33() / MASS * self.s(u)
        }

        /// Scales u_nom so its effective thrust gives p̈_z = G + Û_z − frac·g·…:
        /// fraction 1 = exactly cancels gravity.
        fn scale_nominal_to(&mut self, fraction_of_hover: f64) {
            let target = fraction_of_hover * MASS * G / self.r33();
            let k = target / self.s(&self.u_nom.clone());
            for u in &mut self.u_nom {
                *u *= k;
            }
        }
    }

    /// Near-hover on a north-going leg at 50 m, everything benign.
    fn base_case() -> Case {
        let u_nom: Vec<f64> = (0..N)
            .map(|j| 260.0 + 40.0 * (j as f64 * 1.3).sin())
            .collect();
        let mut c = Case {
            p: Vector3::new(101.0, 0.6, -50.3),
            v: Vector3::new(10.0, 0.2, 0.1),
            pd: Vector3::new(100.0, 0.0, -50.0),
            vd: Vector3::new(10.0, 0.0, 0.0),
            ad: Vector3::new(0.2, 0.0, 0.0),
            euler: Vector3::new(0.05, -0.03, 0.7),
            unc: Vector3::new(0.3, -0.2, 0.2),
            alpha: alpha_hat(),
            u_nom,
            u_min: vec![0.0; N],
            u_max: vec![595.0; N],
        };
        c.scale_nominal_to(1.0);
        c
    }

    fn filter_new(cfg: &SafetyConfig) -> SafetyFilter {
        SafetyFilter::new(cfg, N).expect("valid config")
    }

    /// Exact solution of QP (65) computed without clarabel: all rows are
    /// cᵢ α̂ᵀ, so the feasible set is {s_lo ≤ α̂ᵀu ≤ s_hi} ∩ box and the
    /// projection is u(λ) = clamp(u_nom − λ α̂) with λ found by bisection.
    fn reference_solution(case: &Case, con: &SafetyConstraints) -> Vec<f64> {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..con.rows {
            let c = con.thrust_coeff[i];
            if c > 0.0 {
                hi = hi.min(con.rhs[i] / c);
            } else if c < 0.0 {
                lo = lo.max(con.rhs[i] / c);
            }
        }
        let u_of = |lam: f64| -> Vec<f64> {
            (0..N)
                .map(|j| (case.u_nom[j] - lam * case.alpha[j]).clamp(case.u_min[j], case.u_max[j]))
                .collect()
        };
        let s0 = case.s(&u_of(0.0));
        let target = if s0 > hi {
            hi
        } else if s0 < lo {
            lo
        } else {
            return u_of(0.0);
        };
        // s(λ) is non-increasing in λ.
        let (mut a, mut b) = if s0 > target { (0.0, 1.0) } else { (-1.0, 0.0) };
        while case.s(&u_of(b)) > target {
            b *= 2.0;
        }
        while case.s(&u_of(a)) < target {
            a *= 2.0;
        }
        for _ in 0..200 {
            let mid = 0.5 * (a + b);
            if case.s(&u_of(mid)) > target {
                a = mid;
            } else {
                b = mid;
            }
        }
        u_of(0.5 * (a + b))
    }

    /// KKT of (65) for one active scalar condition  c α̂ᵀu ≤ b  plus the box,
    /// checked without clarabel: λ from least squares on the free rotors
    /// (nalgebra SVD), bound multipliers from stationarity. Returns
    /// (λ, max stationarity residual, min bound multiplier).
    fn kkt_check(case: &Case, u: &[f64], c: f64, b: f64) -> (f64, f64, f64) {
        let tol = 1e-6;
        let grad_row: Vec<f64> = case.alpha.iter().map(|a| c * a).collect();
        let free: Vec<usize> = (0..N)
            .filter(|&j| u[j] > case.u_min[j] + tol && u[j] < case.u_max[j] - tol)
            .collect();
        let a_f = DMatrix::from_iterator(free.len(), 1, free.iter().map(|&j| grad_row[j]));
        let r_f = DVector::from_iterator(
            free.len(),
            free.iter().map(|&j| -2.0 * (u[j] - case.u_nom[j])),
        );
        let lam = a_f.clone().svd(true, true).solve(&r_f, 1e-15).expect("svd")[0];
        let mut worst_stat: f64 = 0.0;
        for &j in &free {
            worst_stat = worst_stat.max((2.0 * (u[j] - case.u_nom[j]) + lam * grad_row[j]).abs());
        }
        // Bound multipliers: 2(u−u_nom) + λ a + μ_up − μ_lo = 0.
        let mut min_mu = f64::INFINITY;
        for j in 0..N {
            if free.contains(&j) {
                continue;
            }
            let g = 2.0 * (u[j] - case.u_nom[j]) + lam * grad_row[j];
            let mu = if u[j] <= case.u_min[j] + tol { g } else { -g };
            min_mu = min_mu.min(mu);
        }
        // Complementary slackness: λ > 0 requires the condition to bind.
        let slack = b - c * case.s(u);
        let objective: f64 = (0..N).map(|j| (u[j] - case.u_nom[j]).powi(2)).sum();
        assert!(
            lam * slack.abs() < 1e-8 * (1.0 + objective),
            "λ = {lam}, slack = {slack}, objective {objective}"
        );
        (lam, worst_stat, min_mu)
    }

    #[test]
    fn inactive_returns_nominal_exactly_without_solving() {
        let case = base_case();
        let mut f = filter_new(&paper_cfg());
        let mut u = vec![f64::NAN; N];
        let step = f.filter(&case.inputs(), &mut u);
        assert_eq!(step.outcome, FilterOutcome::Inactive);
        assert_eq!(u, case.u_nom, "bitwise u_nom");
        assert_eq!(f.solve_count(), 0);
        assert_eq!(step.iterations, 0);
        assert!(!step.violated_by_nominal.any() && !step.active.any());
        // And the conditions really hold at u_nom (by a margin: this is not a boundary case).
        let con = constraints(f.config(), &case.inputs());
        for i in 0..con.rows {
            assert!(con.slack(i, case.s(&case.u_nom)) > 0.1, "row {i}");
        }
        assert!(step.barriers.all_safe());
    }

    fn ceiling_case() -> Case {
        // 108 m altitude, climbing at 3 m/s: h2 = 2 m, so (63b) needs
        // p̈_z ≥ ε2 − k2z v_d − k1z h2 = 0.35 + 9 − 4 = 5.35 m/s² (down).
        let mut c = base_case();
        c.p = Vector3::new(101.0, 0.6, -108.0);
        c.pd = Vector3::new(100.0, 0.0, -107.5);
        c.v = Vector3::new(10.0, 0.2, -3.0);
        c.vd = Vector3::new(10.0, 0.0, -2.5);
        c.u_nom[5] = 60.0; // will hit u_min
        c.u_min[9] = 30.0;
        c.scale_nominal_to(1.0);
        c
    }

    fn descent_case() -> Case {
        // 60 m, descending at 3.4 m/s with 80 % of hover thrust:
        // (63d) needs p̈_z ≤ k4 h4 − ε4 = 0.3 − 0.35 m/s², i.e. more thrust.
        let mut c = base_case();
        c.p = Vector3::new(101.0, 0.6, -60.0);
        c.pd = Vector3::new(100.0, 0.0, -60.5);
        c.v = Vector3::new(10.0, 0.2, 3.4);
        c.vd = Vector3::new(10.0, 0.0, 3.0);
        c.scale_nominal_to(0.8);
        c.u_nom[7] = 585.0; // will hit u_max
        c.u_max[11] = 300.0;
        c
    }

    fn check_active_single(case: &Case, row: usize) {
        let cfg = paper_cfg();
        let mut f = filter_new(&cfg);
        let mut u = vec![0.0; N];
        let step = f.filter(&case.inputs(), &mut u);
        assert_eq!(step.outcome, FilterOutcome::Solved);
        assert_eq!(f.solve_count(), 1);
        let mut expect = [false; MAX_BARRIERS];
        expect[row] = true;
        assert_eq!(step.violated_by_nominal.as_array(), expect);
        assert_eq!(step.active.as_array(), expect);

        // Bounds.
        for j in 0..N {
            assert!(u[j] >= case.u_min[j] - 1e-9 && u[j] <= case.u_max[j] + 1e-9);
        }
        // The physical conditions, written out by hand from (62)–(63).
        let az = case.accel_z(&u);
        let eps_z = cfg.vertical_uncertainty_bound_m_s2 + cfg.vertical_margin_m_s2;
        let (z, vd) = (case.p.z, case.v.z);
        let lhs = [
            f64::NAN,
            az + cfg.k2z * vd + cfg.k1z * (z + cfg.ceiling_altitude_m),
            az + cfg.k3 * (vd + cfg.max_climb_rate_m_s),
            -az + cfg.k4 * (cfg.max_descent_rate_m_s - vd),
        ];
        for (i, l) in lhs.iter().enumerate().skip(1) {
            assert!(*l >= eps_z - 1e-6, "row {i}: {l} < {eps_z}");
        }
        assert!(
            (lhs[row] - eps_z).abs() < 1e-6,
            "binding row {row}: {}",
            lhs[row] - eps_z
        );
        // All rows of (64) as the module builds them, including the corridor.
        let con = constraints(&cfg, &case.inputs());
        for i in 0..con.rows {
            assert!(con.slack(i, case.s(&u)) >= -1e-6, "row {i}");
        }

        // Independent KKT with the hand-written row: row `row` as c s ≤ b.
        let (c, b) = match row {
            CEILING => (
                case.r33() / MASS,
                G + case.unc.z + cfg.k2z * vd + cfg.k1z * (z + cfg.ceiling_altitude_m) - eps_z,
            ),
            DESCENT_RATE => (
                -case.r33() / MASS,
                -(G + case.unc.z) + cfg.k4 * (cfg.max_descent_rate_m_s - vd) - eps_z,
            ),
            _ => unreachable!(),
        };
        let (lam, stat, min_mu) = kkt_check(case, &u, c, b);
        let scale = case.u_nom.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        assert!(lam > 0.0, "λ = {lam}");
        assert!(stat < 1e-6 * scale, "stationarity residual {stat}");
        assert!(min_mu > -1e-6 * scale, "bound multiplier {min_mu}");
        // The failed rotor (α̂ = 0) keeps its nominal command.
        assert!((u[2] - case.u_nom[2]).abs() < 1e-6);
        // And the exact projection agrees.
        let r = reference_solution(case, &con);
        let err = u
            .iter()
            .zip(&r)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-6, "max |u − u_ref| = {err}");
    }

    #[test]
    fn ceiling_active_meets_kkt() {
        let case = ceiling_case();
        check_active_single(&case, CEILING);
        // The case exercises a lower bound.
        let mut f = filter_new(&paper_cfg());
        let mut u = vec![0.0; N];
        f.filter(&case.inputs(), &mut u);
        assert!(
            (u[5] - case.u_min[5]).abs() < 1e-6,
            "rotor 6 at u_min: {}",
            u[5]
        );
    }

    #[test]
    fn descent_rate_active_meets_kkt() {
        let case = descent_case();
        check_active_single(&case, DESCENT_RATE);
        let mut f = filter_new(&paper_cfg());
        let mut u = vec![0.0; N];
        f.filter(&case.inputs(), &mut u);
        assert!(
            (u[7] - case.u_max[7]).abs() < 1e-6,
            "rotor 8 at u_max: {}",
            u[7]
        );
    }

    fn infeasible_case() -> Case {
        // Descending at 6 m/s (h4 = −2.5): (63d) needs p̈_z ≤ −7.85 m/s², i.e.
        // s ≥ m(g + Û_z + 7.85)/r₃z ≈ 8040 N; with u_max = 300 N, s ≤ 4620 N.
        let mut c = descent_case();
        c.v.z = 6.0;
        c.u_max = vec![300.0; N];
        c.u_nom = vec![250.0; N];
        c
    }

    #[test]
    fn infeasible_returns_nominal() {
        let case = infeasible_case();
        let max_s = case.s(&case.u_max);
        let need = MASS * (G + case.unc.z + 7.85) / case.r33();
        assert!(need > 1.5 * max_s);
        let mut f = filter_new(&paper_cfg());
        let mut u = vec![0.0; N];
        let step = f.filter(&case.inputs(), &mut u);
        assert_eq!(step.outcome, FilterOutcome::Infeasible);
        assert!(step.outcome.failed());
        assert_eq!(u, case.u_nom);
        assert!(step.violated_by_nominal.descent_rate);
        assert!(step.barriers.descent_rate_m_s < 0.0);

        // clarabel's own infeasibility detection agrees when the exact
        // pre-check is bypassed.
        let mut f = filter_new(&paper_cfg());
        f.precheck = false;
        let step = f.filter(&case.inputs(), &mut u);
        assert_eq!(f.solve_count(), 1);
        assert_eq!(step.outcome, FilterOutcome::Infeasible);
        assert_eq!(u, case.u_nom);
    }

    #[test]
    fn zero_effectiveness_cannot_help() {
        let mut case = ceiling_case();
        case.alpha = vec![0.0; N];
        let mut f = filter_new(&paper_cfg());
        let mut u = vec![0.0; N];
        let step = f.filter(&case.inputs(), &mut u);
        // With no thrust at all p̈_z = g + Û_z ≥ 5.35 holds: nothing violated.
        assert_eq!(step.outcome, FilterOutcome::Inactive);
        // Climbing fast near the ceiling with no effective thrust: p̈_z = g + Û_z
        // is too little to stop in time; no u helps.
        case.v.z = -8.0;
        let step = f.filter(&case.inputs(), &mut u);
        assert_eq!(step.outcome, FilterOutcome::Infeasible);
        assert_eq!(u, case.u_nom);
        assert_eq!(f.solve_count(), 0);
    }

    #[test]
    fn barrier_values_by_hand() {
        let cfg = paper_cfg();
        let east = Vector3::new(0.0, 12.0, 0.0);
        let pd = Vector3::new(0.0, 100.0, -50.0);
        let z0 = Vector3::zeros();
        // 3 m north of a straight east-going path, 20 m ahead along it.
        let b = barriers(&cfg, &Vector3::new(3.0, 120.0, -50.0), &z0, &pd, &east);
        assert!((b.corridor_m2 - 91.0).abs() < 1e-12, "{}", b.corridor_m2);
        assert!((b.cross_track_m(10.0) - 3.0).abs() < 1e-12);
        // Plus 4 m above it: ‖e⊥‖ = 5.
        let b = barriers(&cfg, &Vector3::new(3.0, 120.0, -54.0), &z0, &pd, &east);
        assert!((b.corridor_m2 - 75.0).abs() < 1e-12);
        // Hovering reference (0.05 m/s < 0.1): P⊥ = I, the 20 m along-track error counts.
        let slow = Vector3::new(0.0, 0.05, 0.0);
        let b = barriers(&cfg, &Vector3::new(3.0, 104.0, -50.0), &z0, &pd, &slow);
        assert!((b.corridor_m2 - (100.0 - 25.0)).abs() < 1e-12);
        assert_eq!(cross_track_projection(&slow, 0.1), Matrix3::identity());
        let b = barriers(&cfg, &Vector3::new(3.0, 130.0, -50.0), &z0, &pd, &slow);
        assert!(b.corridor_m2 < 0.0);

        // NED signs: 120 m altitude under a 110 m ceiling.
        let b = barriers(&cfg, &Vector3::new(0.0, 0.0, -120.0), &z0, &pd, &east);
        assert!((b.ceiling_m + 10.0).abs() < 1e-12);
        let b = barriers(&cfg, &Vector3::new(0.0, 0.0, -100.0), &z0, &pd, &east);
        assert!((b.ceiling_m - 10.0).abs() < 1e-12);
        // Climbing at 4 m/s (v_d = −4) breaks the 3.5 m/s climb limit only.
        let p = Vector3::new(0.0, 100.0, -50.0);
        let b = barriers(&cfg, &p, &Vector3::new(0.0, 0.0, -4.0), &pd, &east);
        assert!((b.climb_rate_m_s + 0.5).abs() < 1e-12);
        assert!((b.descent_rate_m_s - 7.5).abs() < 1e-12);
        // Descending at 4 m/s breaks the descent limit only.
        let b = barriers(&cfg, &p, &Vector3::new(0.0, 0.0, 4.0), &pd, &east);
        assert!((b.climb_rate_m_s - 7.5).abs() < 1e-12);
        assert!((b.descent_rate_m_s + 0.5).abs() < 1e-12);
        assert!(b.floor_m.is_none());
        // Floor at 20 m, vehicle at 15 m.
        let cfg_f = SafetyConfig {
            floor_altitude_m: Some(20.0),
            ..paper_cfg()
        };
        let b = barriers(&cfg_f, &Vector3::new(0.0, 100.0, -15.0), &z0, &pd, &east);
        assert!((b.floor_m.unwrap() + 5.0).abs() < 1e-12);
        assert!(!b.all_safe());
    }

    /// The rows of (64) against finite differences of the barriers along the
    /// model (62)'s own trajectory: for any effective thrust s,
    /// ḧ + k2 ḣ + k1 h (or ḣ + k h) must equal bᵢ + εᵢ − cᵢ s.
    #[test]
    fn conditions_match_finite_differences() {
        let cfg = SafetyConfig {
            floor_altitude_m: Some(30.0),
            ..paper_cfg()
        };
        let mut case = base_case();
        case.p = Vector3::new(104.0, -3.0, -47.0);
        case.v = Vector3::new(8.0, 1.5, -0.7);
        case.vd = Vector3::new(9.0, 3.0, -1.0);
        case.ad = 0.3 * case.vd; // parallel to ṗ_d, so T (and P⊥) stay constant
        case.euler = Vector3::new(0.2, -0.15, 1.1);
        let inp = case.inputs();
        let con = constraints(&cfg, &inp);
        assert_eq!(con.rows, 5);
        for s in [0.0, 2500.0, 4400.0, 7000.0] {
            let r3 = thrust_axis(&case.euler);
            let a = Vector3::new(0.0, 0.0, G) + case.unc - r3 * (s / MASS);
            let h_at = |t: f64| -> [f64; 5] {
                let p = case.p + case.v * t + a * (0.5 * t * t);
                let v = case.v + a * t;
                let pd = case.pd + case.vd * t + case.ad * (0.5 * t * t);
                let vd = case.vd + case.ad * t;
                let b = barriers(&cfg, &p, &v, &pd, &vd);
                [
                    b.corridor_m2,
                    b.ceiling_m,
                    b.climb_rate_m_s,
                    b.descent_rate_m_s,
                    b.floor_m.unwrap(),
                ]
            };
            let tau = 1e-3;
            let (hm, h0, hp) = (h_at(-tau), h_at(0.0), h_at(tau));
            let d1 = |i: usize| (hp[i] - hm[i]) / (2.0 * tau);
            let d2 = |i: usize| (hp[i] - 2.0 * h0[i] + hm[i]) / (tau * tau);
            let lhs = [
                d2(0) + cfg.k2p * d1(0) + cfg.k1p * h0[0],
                d2(1) + cfg.k2z * d1(1) + cfg.k1z * h0[1],
                d1(2) + cfg.k3 * h0[2],
                d1(3) + cfg.k4 * h0[3],
                d2(4) + cfg.k2z * d1(4) + cfg.k1z * h0[4],
            ];
            for i in 0..5 {
                let model = con.rhs[i] + con.margins[i] - con.thrust_coeff[i] * s;
                assert!(
                    (lhs[i] - model).abs() < 1e-4 * (1.0 + model.abs()),
                    "row {i}, s = {s}: finite differences {} vs rows {model}",
                    lhs[i]
                );
            }
        }
        // Margins per Assumption 3.2.
        let e_perp = cross_track_projection(&case.vd, 0.1) * (case.p - case.pd);
        assert!((con.margins[0] - (2.0 * e_perp.norm() * 0.5 + 0.1)).abs() < 1e-12);
        for i in 1..5 {
            assert!((con.margins[i] - 0.35).abs() < 1e-12);
        }
    }

    fn random_case(rng: &mut ChaCha8Rng) -> Case {
        let mut c = base_case();
        let alt = rng.gen_range(85.0..112.0);
        c.p = Vector3::new(
            100.0 + rng.gen_range(-8.0..8.0),
            rng.gen_range(-9.0..9.0),
            -alt,
        );
        c.pd = Vector3::new(100.0, 0.0, -alt + rng.gen_range(-6.0..6.0));
        let speed = if rng.gen_bool(0.2) { 0.05 } else { 12.0 };
        let chi: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        c.vd = Vector3::new(
            speed * chi.cos(),
            speed * chi.sin(),
            rng.gen_range(-2.6..2.6),
        );
        c.v = c.vd
            + Vector3::new(
                rng.gen_range(-3.0..3.0),
                rng.gen_range(-3.0..3.0),
                rng.gen_range(-2.0..2.0),
            );
        c.ad = Vector3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-0.5..0.5),
        );
        c.euler = Vector3::new(rng.gen_range(-0.3..0.3), rng.gen_range(-0.3..0.3), chi);
        c.unc = Vector3::new(
            rng.gen_range(-2.0..2.0),
            rng.gen_range(-2.0..2.0),
            rng.gen_range(-1.0..1.0),
        );
        for a in &mut c.alpha {
            *a = if rng.gen_bool(0.1) {
                0.0
            } else {
                rng.gen_range(0.4..1.0)
            };
        }
        for u in &mut c.u_nom {
            *u = rng.gen_range(200.0..320.0);
        }
        c.scale_nominal_to(rng.gen_range(0.6..1.3));
        if rng.gen_bool(0.1) {
            c.u_nom[3] = 650.0; // outside u_max
        }
        c
    }

    #[test]
    fn reused_solver_matches_fresh_solver() {
        let cfg = paper_cfg();
        let mut reused = filter_new(&cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut solved, mut inactive, mut infeasible, mut clipped, mut almost) = (0, 0, 0, 0, 0);
        let mut worst: f64 = 0.0;
        let mut worst_ref: f64 = 0.0;
        let (mut u1, mut u2) = (vec![0.0; N], vec![0.0; N]);
        for _ in 0..600 {
            let case = random_case(&mut rng);
            let s1 = reused.filter(&case.inputs(), &mut u1);
            let s2 = filter_new(&cfg).filter(&case.inputs(), &mut u2);
            assert_eq!(s1.outcome, s2.outcome);
            assert_eq!(s1.active, s2.active);
            for j in 0..N {
                worst = worst.max((u1[j] - u2[j]).abs());
            }
            match s1.outcome {
                FilterOutcome::Solved => {
                    solved += 1;
                    let st = reused.solver.as_ref().unwrap().solution.status;
                    if st != SolverStatus::Solved {
                        almost += 1;
                    }
                    let con = constraints(&cfg, &case.inputs());
                    let r = reference_solution(&case, &con);
                    let mut e: f64 = 0.0;
                    for j in 0..N {
                        e = e.max((u1[j] - r[j]).abs());
                    }
                    worst_ref = worst_ref.max(e);
                    for i in 0..con.rows {
                        assert!(con.slack(i, case.s(&u1)) > -1e-6);
                    }
                }
                FilterOutcome::Inactive => inactive += 1,
                FilterOutcome::Infeasible => infeasible += 1,
                FilterOutcome::Clipped => clipped += 1,
                o => panic!("unexpected outcome {o:?}"),
            }
        }
        assert!(
            solved >= 80 && inactive >= 80 && clipped >= 10 && infeasible >= 10,
            "solved {solved}, inactive {inactive}, clipped {clipped}, infeasible {infeasible}"
        );
        assert_eq!(almost, 0, "every solve converged to full accuracy");
        assert!(worst < 1e-7, "reused vs fresh: {worst}");
        assert!(worst_ref < 1e-6, "vs exact projection: {worst_ref}");
        eprintln!(
            "almost {almost} solved {solved} inactive {inactive} clipped {clipped} infeasible {infeasible}; \
             reused−fresh {worst:.2e} N, vs exact {worst_ref:.2e} N"
        );
    }

    #[test]
    fn clipped_disabled_and_non_finite() {
        let mut case = base_case();
        case.u_nom[4] = 700.0;
        let mut f = filter_new(&paper_cfg());
        let mut u = vec![0.0; N];
        let step = f.filter(&case.inputs(), &mut u);
        assert_eq!(step.outcome, FilterOutcome::Clipped);
        assert_eq!(u[4], 595.0);
        assert_eq!(&u[..4], &case.u_nom[..4]);
        assert_eq!(f.solve_count(), 0);

        let off = SafetyConfig {
            enabled: false,
            ..paper_cfg()
        };
        let mut f = filter_new(&off);
        let case = ceiling_case();
        let step = f.filter(&case.inputs(), &mut u);
        assert_eq!(step.outcome, FilterOutcome::Disabled);
        assert_eq!(u, case.u_nom);
        assert!((step.barriers.ceiling_m - 2.0).abs() < 1e-12);

        let mut case = ceiling_case();
        case.unc.y = f64::NAN;
        let mut f = filter_new(&paper_cfg());
        let step = f.filter(&case.inputs(), &mut u);
        assert_eq!(step.outcome, FilterOutcome::NonFiniteInput);
        assert_eq!(u, case.u_nom);
    }

    #[test]
    fn validate_names_the_field() {
        assert!(paper_cfg().validate().is_ok());
        let bad = |f: fn(&mut SafetyConfig), field: &str| {
            let mut c = paper_cfg();
            f(&mut c);
            let e = c.validate().unwrap_err();
            assert_eq!(e.field, field, "{e}");
            match SafetyFilter::new(&c, N) {
                Err(SafetyFilterError::Config(e)) => assert_eq!(e.field, field),
                other => panic!("expected a config error, got {other:?}"),
            }
        };
        bad(|c| c.corridor_half_width_m = -1.0, "corridor_half_width_m");
        bad(|c| c.ceiling_altitude_m = f64::NAN, "ceiling_altitude_m");
        bad(|c| c.floor_altitude_m = Some(120.0), "floor_altitude_m");
        bad(|c| c.max_climb_rate_m_s = 0.0, "max_climb_rate_m_s");
        bad(|c| c.max_descent_rate_m_s = -3.0, "max_descent_rate_m_s");
        bad(|c| c.k1p = 0.0, "k1p");
        bad(|c| c.k2z = -1.0, "k2z");
        bad(|c| c.k4 = f64::INFINITY, "k4");
        bad(
            |c| c.uncertainty_bound_m_s2 = -0.1,
            "uncertainty_bound_m_s2",
        );
        bad(|c| c.vertical_margin_m_s2 = 0.0, "vertical_margin_m_s2");
        bad(
            |c| c.projection_min_speed_m_s = 0.0,
            "projection_min_speed_m_s",
        );
        match SafetyFilter::new(&paper_cfg(), 0) {
            Err(SafetyFilterError::Config(e)) => assert_eq!(e.field, "rotor_count"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn config_serde() {
        let cfg = SafetyConfig {
            floor_altitude_m: Some(25.0),
            ..paper_cfg()
        };
        let text = toml::to_string(&cfg).unwrap();
        assert_eq!(toml::from_str::<SafetyConfig>(&text).unwrap(), cfg);
        let partial: SafetyConfig = toml::from_str("ceiling_altitude_m = 90.0").unwrap();
        assert_eq!(partial.ceiling_altitude_m, 90.0);
        assert_eq!(partial.k2p, 3.0);
        assert_eq!(partial.floor_altitude_m, None);
        assert!(toml::to_string(&partial).is_ok());
        assert!(toml::from_str::<SafetyConfig>("ceiling = 90.0").is_err());
    }

    #[test]
    fn filter_is_send() {
        fn assert_send<T: Send>() {}
        assert_send::<SafetyFilter>();
    }

    #[test]
    fn preserving_torques_changes_only_the_thrust() {
        // The default layout's G (docs/design-choices.md §2); the ceiling case
        // needs less thrust. With the equalities the answer keeps
        // G_τ L̂ u = G_τ L̂ u_nom, meets the ceiling condition, and (no bound
        // active) equals the minimum-norm reallocation
        // u_nom + Ḡᵀ(ḠḠᵀ)⁻¹[ΔT, 0, 0, 0] computed here with nalgebra.
        let plant = crate::plant::Plant::new(
            crate::vehicle::Vehicle::new(crate::vehicle::VehicleParams::default()).unwrap(),
            crate::plant::PlantConfig::default(),
        )
        .unwrap();
        let g = crate::trim::allocation_matrix(&plant);
        let rows: Vec<[f64; 3]> = (0..N).map(|j| [g[(1, j)], g[(2, j)], g[(3, j)]]).collect();
        let mut case = ceiling_case();
        case.u_min = vec![0.0; N];
        case.u_max = vec![600.0; N];
        case.u_nom = vec![250.0; N];
        case.scale_nominal_to(1.0);
        let cfg = SafetyConfig::default();
        assert!(cfg.preserve_torques);
        let mut f = SafetyFilter::new(&cfg, N).unwrap();
        let mut u = vec![0.0; N];
        let mut inputs = case.inputs();
        inputs.torque_rows = &rows;
        let step = f.filter(&inputs, &mut u);
        assert_eq!(step.outcome, FilterOutcome::Solved);
        let torque = |u: &[f64]| -> [f64; 3] {
            let mut t = [0.0; 3];
            for j in 0..N {
                for k in 0..3 {
                    t[k] += rows[j][k] * case.alpha[j] * u[j];
                }
            }
            t
        };
        let (t0, t1) = (torque(&case.u_nom), torque(&u));
        for k in 0..3 {
            assert!(
                (t1[k] - t0[k]).abs() < 1e-5,
                "torque {k}: {} vs {}",
                t1[k],
                t0[k]
            );
        }
        let con = constraints(&cfg, &inputs);
        assert!(con.slack(CEILING, case.s(&u)) > -1e-6);
        let d_t = case.s(&u) - case.s(&case.u_nom);
        assert!(d_t < -1.0, "thrust must drop, ΔT = {d_t}");
        let gbar = nalgebra::DMatrix::from_fn(4, N, |r, j| g[(r, j)] * case.alpha[j]);
        let du = gbar.transpose()
            * (&gbar * gbar.transpose()).try_inverse().unwrap()
            * nalgebra::DVector::from_vec(vec![d_t, 0.0, 0.0, 0.0]);
        for j in 0..N {
            assert!(
                (u[j] - case.u_nom[j] - du[j]).abs() < 1e-5,
                "rotor {}",
                j + 1
            );
        }
    }
}
