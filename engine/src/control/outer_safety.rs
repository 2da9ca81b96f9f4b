//! Acceleration-level safety filter (issue #15 item 4): the barriers of
//! eq. 60 enforced on the outer loop's commanded acceleration instead of on
//! the rotor thrusts, so that every barrier, the corridor included, has a
//! control input at its relative degree.
//!
//! # Why a second filter
//! The paper's filter ([`crate::control::safety`], eqs. 62–65) acts on the
//! rotor thrusts through model (62), in which the thrusts move the vehicle
//! only along the current thrust axis r₃. The corridor h1 (60a) needs
//! *lateral* acceleration, which the thrust QP can only give through the
//! current tilt: at its relative degree (two) h1's condition is usually
//! unmeetable (issue #15: 385 of the smoke campaign's 507 infeasible QPs).
//! Here the decision variable is the acceleration the outer loop asks for,
//! a = (u_x, u_y, a_z), before eq. 69 turns it into attitude commands and the
//! altitude row of eq. 36 into F_T. At that level all three components are
//! inputs and each barrier has its textbook relative degree.
//!
//! # Formulation
//! Model (the outer loop's, eq. 67b, and the fourth row of eq. 24):
//! p̈ = a + Û + Ũ, with a the controlled part of the acceleration
//! (gravity plus thrust: a = g e_z − (F_T/m) r₃ in NED), Û = [Û_x, Û_y, Û_z]
//! the estimates (the ESO's ĥ3 for x, y, eq. 67c; the inner loop's NN + DO
//! estimate for z, eq. 74c) and Ũ the estimation error, ‖Ũ‖ ≤ δ1 and
//! |Ũ_z| ≤ δ2 (Assumption 3.2). The conditions are the paper's (63a–d), now
//! linear in a:
//!
//! | barrier | kind | condition | row nᵀa ≤ r |
//! |---|---|---|---|
//! | h1 = d_m² − ‖e⊥‖² | HOCBF, rel. degree 2 | ḧ1 + k2p ḣ1 + k1p h1 ≥ ε1 | n = 2e⊥ |
//! | h2 = z − z_min | HOCBF, rel. degree 2 | ḧ2 + k2z ḣ2 + k1z h2 ≥ ε2 | n = −e_z |
//! | h3 = v_d − v_d,min | CBF, rel. degree 1 | ḣ3 + k3 h3 ≥ ε3 | n = −e_z |
//! | h4 = v_d,max − v_d | CBF, rel. degree 1 | ḣ4 + k4 h4 ≥ ε4 | n = e_z |
//! | h5 = z_max − z (optional floor) | HOCBF | ḧ5 + k2z ḣ5 + k1z h5 ≥ ε5 | n = e_z |
//!
//! with ḣ1 = −2e⊥ᵀė and ḧ1 = −2‖P⊥ė‖² − 2e⊥ᵀ(a + Û − p̈_d) (P⊥ held over the
//! step, exactly as in [`crate::control::safety`]; with `[safety]
//! corridor_projection = "moving"` eq. 61a's P⊥(t) is differentiated too,
//! ḣ1 gaining −eᵀṖ⊥e and ḧ1 −4eᵀṖ⊥ė − eᵀP̈⊥e, so that a turn of the path
//! that rotates along-track error into the corridor is in the row;
//! [`projection_derivatives`]). The second-order
//! conditions are the high-order CBFs of Xiao & Belta (ψ₀ = h,
//! ψ₁ = ψ̇₀ + λ₁ψ₀, ψ̇₁ + λ₂ψ₁ ≥ 0 with λ₁λ₂ = k1, λ₁ + λ₂ = k2: Table 1's
//! k1 = 2, k2 = 3 give λ = 1, 2, real poles, no overshoot of the boundary),
//! the first-order ones are Ames et al.'s CBF condition with a linear
//! class-K function. The margins are those of the paper's filter:
//! ε1 = 2‖e⊥‖δ1 + ε1,0 and ε2..5 = δ2 + εz,0, so the modelled condition
//! implies the true one whenever ‖Ũ‖ ≤ δ1, |Ũ_z| ≤ δ2 (the same argument as
//! in [`crate::control::safety`]: ∂ḧ1/∂U = −2e⊥ᵀ, the vertical rows have
//! |∂/∂U_z| = 1). That is the robust (and, through Û, adaptive) CBF of
//! Ames et al. 2019 §V, with the estimate entering the drift.
//!
//! # The QP and its bounds
//! Built once per flight ([`OuterSafetyFilter::new`]), variable
//! x = [Δa (3), σ (one per barrier)], Δa = a − a_nom:
//!
//! ```text
//!   minimise ½‖Δa‖² + ρ Σᵢ cᵢ σᵢ
//!   s.t.  n̂ᵢᵀ(a_nom + Δa) ≤ r̂ᵢ + σᵢ, σᵢ ≥ 0       (barrier rows, unit normals)
//!         ‖a_xy‖ ≤ a_h,max                        (tilt: eq. 69 unsaturated)
//!         ‖(a_x, a_y, g − a_z)‖ ≤ T_cap/m         (thrust capacity, a cone)
//!         g − a_z ≥ T_min/m                        (rotors only push)
//! ```
//!
//! * **Tilt.** a_h,max = tan θ_max · max(g − z̈_d, g/2), the largest
//!   ‖(u_x, u_y)‖ for which eq. 69 (with its F_T, outer.rs) does not
//!   saturate φ_d, θ_d at θ_max (30°): the tilt of eq. 69's thrust vector is
//!   atan(‖u‖/(g − z̈_d)) and both |φ_d| and |θ_d| are at most that tilt. A
//!   larger lateral command would be cut by the saturation, so the filter
//!   would believe in an acceleration the vehicle is never asked for.
//! * **Thrust.** T_cap = κ Σⱼ α̂ⱼ u_max,j · cos φ cos θ with
//!   κ = [`THRUST_HEADROOM`]: the effective thrust the (estimated) rotors
//!   can give, less a share kept for the attitude torques (at full
//!   collective no rotor has room for a moment), times the vertical share
//!   of the current thrust axis ([`AccelerationBounds::from_rotors`]); the
//!   controller also never lets the filter raise the collective above
//!   κ Σⱼ α̂ⱼ u_max,j. T_min = Σⱼ α̂ⱼ u_min,j. Both change with the FDD's α̂, so a
//!   failed rotor shrinks what the filter may ask for instead of leaving the
//!   QP to ask for thrust that is not there.
//! * **Relaxation, never silent.** The slack σᵢ of each barrier row makes
//!   the QP feasible whenever the bounds are (T_min < T_cap). The penalty is
//!   exact (an L1 penalty with ρ = [`SLACK_PENALTY`] above every multiplier
//!   the bounded problem can have, Fletcher's exact-penalty theorem): when
//!   the rows are jointly satisfiable within the bounds σ = 0 and the answer
//!   is the hard QP's; when not, the rows that can be met are met and the
//!   total (unit-normalised, so every row's slack is in m/s²) shortfall is
//!   minimised. All rows weigh the same (cᵢ = 1) unless
//!   `[safety] rate_priority` gives the rate rows (h3, h4) cᵢ > 1: then a
//!   rate row and a position row that exclude each other leave the
//!   position row's shortfall (after an updraft, the ceiling's HOCBF asks
//!   to sink faster than the descent limit allows). Weighting the position
//!   barriers (h1, h2) 10× the rates was tried on the §4.5 experiment and only
//!   traded a descent-rate violation for nothing (seed 1: h1 < 0 for 7.53 s
//!   instead of 7.51 s, h4 down to −0.49 m/s instead of ≥ 0). Each row's
//!   shortfall at the returned a, the rows that no a within the bounds
//!   meets even alone ([`OuterFilterStep::unmeetable`], decided exactly,
//!   [`min_over_bounds`]) and the unmet ones are reported.
//! * **An unmeetable row is released.** A row that no admissible a meets
//!   even alone is left out of the QP for the step (reported unmeetable and
//!   unmet with its shortfall, never hidden); the others are enforced. The
//!   first version pushed such a row as far as the bounds allowed (the least
//!   shortfall): full tilt toward a corridor already lost, all thrust
//!   against an updraft. On the safety-gust campaign that lost 6.8 % of the
//!   flights against 1.2 % without a filter — the commands swung at full
//!   tilt faster than the attitude loop could follow, in gusts and with
//!   faults — and released, the loss rate is that of no filter
//!   (docs/validation.md). Rows each meetable alone but not together are
//!   still relaxed by the exact penalty above.
//! * **A dwell before a released row returns** (`[safety]
//!   release_dwell_s`, ours, off by default). Near the edge of reach a
//!   row can turn meetable and unmeetable from one period to the next (the
//!   bounds move with the measured attitude). Enforced, it asks for the
//!   most the bounds allow; released, for nothing. So the answer jumps, the
//!   attitude command with it, and eq. 69's command filter turns each jump
//!   into a jump of the reference's angular acceleration. In the worst
//!   safety-gust flight the roll–pitch torque then alternated by 20 kN m
//!   every few periods, and the least-squares allocation paid for it in
//!   collective (docs/validation.md, "The corridor after a gust"). With a
//!   dwell, a row found unmeetable stays released until that long after
//!   the last period it was: dwell-time switching (Hespanha & Morse,
//!   "Stability of switched systems with average dwell-time", IEEE CDC
//!   1999), so it comes back at most once per dwell. It is reported as
//!   unmet while released, and [`OuterFilterStep::unmeetable`] keeps the
//!   exact test.
//! * **No solve when not needed.** If a_nom satisfies every barrier row,
//!   and so does what the vehicle's saturations make of it
//!   ([`AccelerationBounds::saturate`]: thrust clamped to the rotors', the
//!   horizontal part to the tilt bound), it is returned unchanged, bit for
//!   bit. The second test matters: in a strong updraft the altitude loop asks
//!   for negative thrust (a_z ≫ g), which meets the ceiling's condition on
//!   paper while the rotors, at zero thrust, cannot; the condition is then
//!   reported as needing the filter, and as unmeetable.
//!
//! The data of the QP are overwritten in place each solve (fixed sparsity,
//! P and q constant): no allocation per step.
//!
//! # Literature
//! * W. Xiao, C. Belta, "Control barrier functions for systems with high
//!   relative degree", IEEE CDC 2019, and "High-order control barrier
//!   functions", IEEE Trans. Automatic Control 67(7), 2022 (arXiv 2020).
//! * A. D. Ames, S. Coogan, M. Egerstedt, G. Notomista, K. Sreenath,
//!   P. Tabuada, "Control barrier functions: theory and applications",
//!   European Control Conference 2019.
//! * R. Fletcher, "Practical Methods of Optimization", 2nd ed., Wiley 1987,
//!   §14.3 (exact ℓ1 penalty) for the relaxation.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config_error::ConfigError;
use crate::control::safety::{
    barriers, cross_track_projection, BarrierFlags, Barriers, CorridorProjection, SafetyConfig,
    CEILING, CLIMB_RATE, CORRIDOR, DESCENT_RATE, FLOOR, MAX_BARRIERS,
};

/// Which safety filter(s) a flight runs (`[safety] filter`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FilterSelection {
    /// The paper's filter on the rotor thrusts (eqs. 62–65).
    Paper,
    /// This module's filter on the outer loop's acceleration command.
    Outer,
    /// Both: the outer filter shapes the acceleration, then the paper's
    /// filter checks the rotor thrusts that result.
    Both,
    /// No filter (barriers are still scored).
    Off,
}

impl FilterSelection {
    /// Every selection, in documentation order.
    pub const ALL: [FilterSelection; 4] = [Self::Paper, Self::Outer, Self::Both, Self::Off];

    /// True when the paper's thrust filter runs.
    pub fn paper(self) -> bool {
        matches!(self, Self::Paper | Self::Both)
    }

    /// True when the acceleration filter runs.
    pub fn outer(self) -> bool {
        matches!(self, Self::Outer | Self::Both)
    }

    /// The name used in TOML.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Outer => "outer",
            Self::Both => "both",
            Self::Off => "off",
        }
    }
}

impl SafetyConfig {
    /// The filter(s) to run. `filter` decides when it is given; without it
    /// the older switch decides (`enabled = true` ≡ "paper", `false` ≡
    /// "off"). `enabled = false` together with a `filter` other than "off"
    /// is refused by [`SafetyConfig::validate`].
    pub fn selected_filter(&self) -> FilterSelection {
        match (self.enabled, self.filter) {
            (false, _) => FilterSelection::Off,
            (true, Some(f)) => f,
            (true, None) => FilterSelection::Paper,
        }
    }

    /// Sets the selection so that both spellings agree (`filter = sel`,
    /// `enabled = sel != "off"`): what a campaign variant does.
    pub fn select_filter(&mut self, selection: FilterSelection) {
        self.filter = Some(selection);
        self.enabled = selection != FilterSelection::Off;
    }

    /// `enabled` and `filter` must not contradict each other.
    pub(crate) fn validate_filter_selection(&self) -> Result<(), ConfigError> {
        match self.filter {
            Some(f) if !self.enabled && f != FilterSelection::Off => Err(ConfigError::new(
                "filter",
                format!(
                    "filter = \"{}\" contradicts enabled = false (the older spelling of \
                     filter = \"off\"); remove `enabled` or set filter = \"off\"",
                    f.as_str()
                ),
            )),
            _ => Ok(()),
        }
    }
}

/// κ: the share of the effective thrust capacity Σ α̂ⱼ u_max,j the filter may
/// ask for; the rest is left to the attitude torques (at full collective no
/// rotor can add a moment). 0.9: the default allocation already stops at
/// 0.95 f_max, and 10 % of collective is ≈ 3× the differential thrust the
/// attitude loop uses in the §4.5 gusts (ours).
pub const THRUST_HEADROOM: f64 = 0.9;

/// ρ, the exact-penalty weight of the slacks \[m/s² per (m/s²)\]: well above
/// the largest multiplier of the hard QP, which for unit rows is of the size
/// of ‖Δa‖ (tens of m/s² at most within the thrust cone).
pub const SLACK_PENALTY: f64 = 1.0e3;

/// The slack weight of barrier row `i`: [`SLACK_PENALTY`], times
/// [`SafetyConfig::rate_priority`] for the rate rows (h3, h4).
fn slack_weight(cfg: &SafetyConfig, i: usize) -> f64 {
    if i == CLIMB_RATE || i == DESCENT_RATE {
        SLACK_PENALTY * cfg.rate_priority
    } else {
        SLACK_PENALTY
    }
}

/// A row's shortfall above this (in the row's units) counts as unmet: well
/// above the solver's accuracy (≈ 1e-9 in a unit row).
pub const OUTER_UNMET_TOLERANCE: f64 = 1e-6;

/// What the rotors (and eq. 69's saturation) let the filter ask for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccelerationBounds {
    /// T_cap/m, the largest thrust acceleration ‖g e_z − a‖ \[m/s²\].
    pub max_thrust_accel_m_s2: f64,
    /// T_min/m, the smallest vertical thrust acceleration g − a_z \[m/s²\].
    pub min_thrust_accel_m_s2: f64,
    /// The largest horizontal command ‖(u_x, u_y)‖ \[m/s²\] (see the module doc).
    pub max_horizontal_accel_m_s2: f64,
}

impl AccelerationBounds {
    /// What the downstream saturations would make of `a`: g − a_z clamped to
    /// [T_min/m, T_cap/m] (the allocation's thrust limits), then a_xy cut to
    /// the tilt bound and to what the thrust cone leaves (eq. 69's
    /// saturation). A model of the vehicle's own limits, not the Euclidean
    /// projection.
    pub fn saturate(&self, a: &Vector3<f64>, gravity_m_s2: f64) -> Vector3<f64> {
        let a_max = self.max_thrust_accel_m_s2.max(0.0);
        let w = (gravity_m_s2 - a.z)
            .min(a_max)
            .max(self.min_thrust_accel_m_s2.min(a_max));
        let r_max = self
            .max_horizontal_accel_m_s2
            .min((a_max * a_max - w * w).max(0.0).sqrt());
        let r = a.xy().norm();
        let xy = if r > r_max {
            a.xy() * (r_max / r)
        } else {
            a.xy()
        };
        Vector3::new(xy.x, xy.y, gravity_m_s2 - w)
    }

    /// The bounds of the module doc: κ Σ α̂ⱼ u_max,j · cos φ cos θ / m,
    /// Σ α̂ⱼ u_min,j / m, and tan θ_max · max(g − z̈_d, g/2).
    ///
    /// `thrust_axis_down` is cos φ cos θ of the measured attitude (−r₃·e_z,
    /// the thrust axis' vertical share): z̈ = g + B₄₄F_T + U_z with
    /// B₄₄ = −cos φ cos θ / m (eq. 25b), so at the current attitude the
    /// collective lifts by at most T_cap cos φ cos θ. Scaling the whole
    /// cone by it (conservative for the horizontal part, which eq. 69 only
    /// reaches after the attitude loop has turned the vehicle) keeps the
    /// filter from asking for vertical acceleration that the inner loop
    /// could only turn into a collective beyond the rotors' capacity: such a
    /// collective saturates the allocation, takes the attitude torques with
    /// it and, on the safety-gust campaign, tipped vehicles past 90° (see
    /// docs/validation.md).
    #[allow(clippy::too_many_arguments)]
    pub fn from_rotors(
        alpha_hat: &[f64],
        u_min: &[f64],
        u_max: &[f64],
        mass_kg: f64,
        gravity_m_s2: f64,
        ref_accel_down_m_s2: f64,
        max_tilt_rad: f64,
        thrust_axis_down: f64,
    ) -> Self {
        let cap = effective_thrust(alpha_hat, u_max);
        let floor = effective_thrust(alpha_hat, u_min);
        Self {
            max_thrust_accel_m_s2: THRUST_HEADROOM * cap * thrust_axis_down.clamp(0.0, 1.0)
                / mass_kg,
            min_thrust_accel_m_s2: floor / mass_kg,
            max_horizontal_accel_m_s2: max_tilt_rad.tan()
                * eq69_vertical(gravity_m_s2, ref_accel_down_m_s2),
        }
    }
}

/// Σⱼ max(α̂ⱼ, 0) uⱼ: the effective thrust of rotor commands `u` (u_max:
/// the capacity, u_min: the floor) under the FDD's estimates \[N\].
pub fn effective_thrust(alpha_hat: &[f64], u: &[f64]) -> f64 {
    let mut total = 0.0;
    for (a, uj) in alpha_hat.iter().zip(u) {
        total += a.max(0.0) * uj;
    }
    total
}

/// The vertical term of eq. 69 as [`crate::control::outer::OuterLoop`] forms
/// it: g − z̈_d, at least g/2 \[m/s²\].
fn eq69_vertical(gravity_m_s2: f64, ref_accel_down_m_s2: f64) -> f64 {
    (gravity_m_s2 - ref_accel_down_m_s2).max(0.5 * gravity_m_s2)
}

/// Eq. 69 with its saturation, exactly as
/// [`crate::control::outer::OuterLoop::update`] forms (φ_d, θ_d) from the
/// commanded horizontal acceleration `u` \[m/s²\]: used for a filtered `u`.
pub fn attitude_command_for(
    u: Vector2<f64>,
    yaw: f64,
    mass_kg: f64,
    gravity_m_s2: f64,
    ref_accel_down_m_s2: f64,
    max_tilt_rad: f64,
) -> Vector2<f64> {
    let vertical = eq69_vertical(gravity_m_s2, ref_accel_down_m_s2);
    let f_t = mass_kg * (u.x * u.x + u.y * u.y + vertical * vertical).sqrt();
    let (s, c) = yaw.sin_cos();
    let phi = (-(mass_kg / f_t) * (u.x * s - u.y * c))
        .clamp(-1.0, 1.0)
        .asin();
    let theta = (-(mass_kg * (u.x * c + u.y * s)) / (f_t * phi.cos()))
        .clamp(-1.0, 1.0)
        .asin();
    Vector2::new(
        phi.clamp(-max_tilt_rad, max_tilt_rad),
        theta.clamp(-max_tilt_rad, max_tilt_rad),
    )
}

/// Per-step inputs of the acceleration filter. All vectors NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OuterSafetyInputs {
    /// p \[m\].
    pub position_ned: Vector3<f64>,
    /// v = ṗ \[m/s\] (v.z = v_d, positive down).
    pub velocity_ned: Vector3<f64>,
    /// p_d \[m\].
    pub ref_position_ned: Vector3<f64>,
    /// ṗ_d \[m/s\].
    pub ref_velocity_ned: Vector3<f64>,
    /// p̈_d \[m/s²\].
    pub ref_acceleration_ned: Vector3<f64>,
    /// p⃛_d \[m/s³\] (read with `corridor_projection = "moving"` only).
    pub ref_jerk_ned: Vector3<f64>,
    /// g \[m/s²\].
    pub gravity_m_s2: f64,
    /// Û = \[Û_x, Û_y, Û_z\] \[m/s²\]: p̈ = a + Û (+ Ũ).
    pub uncertainty_ned: Vector3<f64>,
    /// a_nom = (u_x, u_y, a_z): the nominal controlled acceleration
    /// (eq. 68's u, and g − F_T cos φ cos θ/m of eq. 36's altitude row) \[m/s²\].
    pub accel_nominal_ned: Vector3<f64>,
    /// What the rotors can give.
    pub bounds: AccelerationBounds,
}

/// The conditions as rows nᵢᵀa ≤ rᵢ (row units: m²/s² for h1, m/s²
/// otherwise). Rows at and beyond `rows` are unused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OuterConstraints {
    /// nᵢ.
    pub normal: [Vector3<f64>; MAX_BARRIERS],
    /// rᵢ (margins already subtracted).
    pub rhs: [f64; MAX_BARRIERS],
    /// εᵢ used.
    pub margins: [f64; MAX_BARRIERS],
    /// 4, or 5 with the floor.
    pub rows: usize,
}

impl OuterConstraints {
    /// rᵢ − nᵢᵀa: ≥ 0 when condition i holds at `a`.
    pub fn slack(&self, i: usize, a: &Vector3<f64>) -> f64 {
        self.rhs[i] - self.normal[i].dot(a)
    }
}

/// The conditions (63a–d, and the floor) as rows in a, at the inputs' state.
pub fn outer_constraints(cfg: &SafetyConfig, inp: &OuterSafetyInputs) -> OuterConstraints {
    let u = inp.uncertainty_ned;
    let mut normal = [Vector3::zeros(); MAX_BARRIERS];
    let mut rhs = [f64::INFINITY; MAX_BARRIERS];
    let mut eps = [0.0; MAX_BARRIERS];

    // h1 (60a, 61) = d_m² − eᵀP⊥e. Held (Ṗ⊥ = 0): ḣ1 = −2e⊥ᵀė and
    // ḧ1 = −2‖P⊥ė‖² − 2e⊥ᵀ(a + Û − p̈_d). Moving, the time-varying
    // barrier's own derivatives: ḣ1 = −2e⊥ᵀė − eᵀṖ⊥e and
    // ḧ1 = −2‖P⊥ė‖² − 4eᵀṖ⊥ė − eᵀP̈⊥e − 2e⊥ᵀ(a + Û − p̈_d).
    let p_perp = cross_track_projection(&inp.ref_velocity_ned, cfg.projection_min_speed_m_s);
    let e = inp.position_ned - inp.ref_position_ned;
    let e_dot = inp.velocity_ned - inp.ref_velocity_ned;
    let e_perp = p_perp * e;
    let e_perp_dot = p_perp * e_dot;
    let (turn_rate_term, turn_accel_term) = match cfg.corridor_projection {
        CorridorProjection::Held => (0.0, 0.0),
        CorridorProjection::Moving => {
            let (p_dot, p_ddot) = projection_derivatives(inp, cfg.projection_min_speed_m_s);
            (
                e.dot(&(p_dot * e)),
                4.0 * e.dot(&(p_dot * e_dot)) + e.dot(&(p_ddot * e)),
            )
        }
    };
    let d = cfg.corridor_half_width_m;
    let h1 = d * d - e_perp.norm_squared();
    let h1_dot = -2.0 * e_perp.dot(&e_dot) - turn_rate_term;
    eps[CORRIDOR] = 2.0 * e_perp.norm() * cfg.uncertainty_bound_m_s2 + cfg.corridor_margin_m2_s2;
    // ḧ1 + k2p ḣ1 + k1p h1 ≥ ε1  ⇔  2e⊥ᵀa ≤ …
    normal[CORRIDOR] = 2.0 * e_perp;
    rhs[CORRIDOR] = -2.0 * e_perp_dot.norm_squared()
        - turn_accel_term
        - 2.0 * e_perp.dot(&(u - inp.ref_acceleration_ned))
        + cfg.k2p * h1_dot
        + cfg.k1p * h1
        - eps[CORRIDOR];

    let z = inp.position_ned.z;
    let v_d = inp.velocity_ned.z;
    let eps_z = cfg.vertical_uncertainty_bound_m_s2 + cfg.vertical_margin_m_s2;
    let down = Vector3::new(0.0, 0.0, 1.0);
    // h2 = z + h_max (63b): a_z + Û_z + k2z v_d + k1z h2 ≥ ε2.
    eps[CEILING] = eps_z;
    normal[CEILING] = -down;
    rhs[CEILING] = u.z + cfg.k2z * v_d + cfg.k1z * (z + cfg.ceiling_altitude_m) - eps_z;
    // h3 = v_d + climb (63c): a_z + Û_z + k3 h3 ≥ ε3.
    eps[CLIMB_RATE] = eps_z;
    normal[CLIMB_RATE] = -down;
    rhs[CLIMB_RATE] = u.z + cfg.k3 * (v_d + cfg.max_climb_rate_m_s) - eps_z;
    // h4 = descent − v_d (63d): −a_z − Û_z + k4 h4 ≥ ε4.
    eps[DESCENT_RATE] = eps_z;
    normal[DESCENT_RATE] = down;
    rhs[DESCENT_RATE] = -u.z + cfg.k4 * (cfg.max_descent_rate_m_s - v_d) - eps_z;
    // h5 = −h_min − z: −a_z − Û_z − k2z v_d + k1z h5 ≥ ε5.
    let rows = if let Some(h_min) = cfg.floor_altitude_m {
        eps[FLOOR] = eps_z;
        normal[FLOOR] = down;
        rhs[FLOOR] = -u.z - cfg.k2z * v_d + cfg.k1z * (-h_min - z) - eps_z;
        5
    } else {
        4
    };
    OuterConstraints {
        normal,
        rhs,
        margins: eps,
        rows,
    }
}

/// Ṗ⊥ and P̈⊥ of eq. 61 (P⊥ = I − TTᵀ, T = ṗ_d/‖ṗ_d‖) from the
/// reference's velocity, acceleration and jerk; zero where P⊥ = I (below
/// `min_speed`). With s = ‖ṗ_d‖: ṡ = Tᵀp̈_d, Ṫ = (p̈_d − ṡT)/s,
/// s̈ = Ṫᵀp̈_d + Tᵀp⃛_d, T̈ = (p⃛_d − s̈T − 2ṡṪ)/s, and
/// Ṗ⊥ = −(ṪTᵀ + TṪᵀ), P̈⊥ = −(T̈Tᵀ + 2ṪṪᵀ + TT̈ᵀ).
fn projection_derivatives(inp: &OuterSafetyInputs, min_speed: f64) -> (Matrix3<f64>, Matrix3<f64>) {
    let v = inp.ref_velocity_ned;
    let speed = v.norm();
    if speed < min_speed || !speed.is_finite() {
        return (Matrix3::zeros(), Matrix3::zeros());
    }
    let (a, j) = (inp.ref_acceleration_ned, inp.ref_jerk_ned);
    let t = v / speed;
    let speed_dot = t.dot(&a);
    let t_dot = (a - t * speed_dot) / speed;
    let speed_ddot = t_dot.dot(&a) + t.dot(&j);
    let t_ddot = (j - t * speed_ddot - t_dot * (2.0 * speed_dot)) / speed;
    let p_dot = -(t_dot * t.transpose() + t * t_dot.transpose());
    let p_ddot =
        -(t_ddot * t.transpose() + 2.0 * t_dot * t_dot.transpose() + t * t_ddot.transpose());
    (p_dot, p_ddot)
}

/// min nᵀa over the bounds' set C (+∞ when C is empty): exact, so a row
/// nᵀa ≤ r is meetable within the bounds iff this is ≤ r.
///
/// With w = g − a_z, C = {w ≥ w_lo, ‖a_xy‖ ≤ H, ‖a_xy‖² + w² ≤ A²}. For a
/// given w the best a_xy is −ρ(w) n_xy/‖n_xy‖ with ρ(w) = min(H, √(A² − w²)),
/// so the minimum is min over w ∈ [w_lo, A] of n_z (g − w) − ‖n_xy‖ ρ(w): a
/// convex function of w (ρ is concave), minimised by golden-section search.
pub fn min_over_bounds(n: &Vector3<f64>, bounds: &AccelerationBounds, gravity_m_s2: f64) -> f64 {
    let (a_max, w_lo, h) = (
        bounds.max_thrust_accel_m_s2,
        bounds.min_thrust_accel_m_s2.max(0.0),
        bounds.max_horizontal_accel_m_s2.max(0.0),
    );
    if !(w_lo <= a_max) {
        return f64::INFINITY;
    }
    let nxy = n.xy().norm();
    let f = |w: f64| {
        let rho = h.min((a_max * a_max - w * w).max(0.0).sqrt());
        n.z * (gravity_m_s2 - w) - nxy * rho
    };
    let (mut lo, mut hi) = (w_lo, a_max);
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..80 {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - r * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + r * (hi - lo);
            f2 = f(x2);
        }
    }
    f(w_lo).min(f(a_max)).min(f1).min(f2)
}

/// What the acceleration filter did in one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum OuterFilterOutcome {
    /// a_nom meets every condition: returned unchanged, no solve.
    Inactive,
    /// The QP was solved and every condition holds at its answer.
    Solved,
    /// The rows could not all be met within the bounds: the answer meets
    /// those it can and minimises the others' shortfall (reported).
    Relaxed,
    /// The bounds exclude every acceleration (T_min ≥ T_cap: no thrust
    /// authority left): a_nom returned.
    NoAuthority,
    /// The solver stopped without an answer: a_nom returned.
    SolverFailed,
    /// a_nom met every condition, but the vertical acceleration eq. 36
    /// actually commanded did not: it was moved into the interval the rows
    /// leave ([`hold_vertical_command`]), no solve.
    Held,
    /// An input was NaN or infinite: a_nom returned.
    NonFiniteInput,
}

impl OuterFilterOutcome {
    /// True when the returned a differs from a_nom because of the filter.
    pub fn modified(&self) -> bool {
        matches!(self, Self::Solved | Self::Relaxed)
    }

    /// True when the filter wanted to act but returned a_nom.
    pub fn failed(&self) -> bool {
        matches!(
            self,
            Self::NoAuthority | Self::SolverFailed | Self::NonFiniteInput
        )
    }
}

/// Result of one step of the acceleration filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OuterFilterStep {
    /// What happened.
    pub outcome: OuterFilterOutcome,
    /// The acceleration to fly, a \[m/s²\] (a_nom unless `outcome.modified()`).
    pub accel_ned: Vector3<f64>,
    /// a − a_nom \[m/s²\].
    pub delta_accel_ned: Vector3<f64>,
    /// ‖a − saturate(a_nom)‖ \[m/s²\]: the change beyond what the vehicle's
    /// own saturations would have made of a_nom (0 unless modified). A
    /// nominal far outside the bounds (negative thrust asked for) makes
    /// ‖a − a_nom‖ large without the filter doing anything the rotors would
    /// not have done anyway.
    pub change_beyond_saturation_m_s2: f64,
    /// Barrier values at the step's state (eq. 60).
    pub barriers: Barriers,
    /// Conditions a_nom violates.
    pub violated_by_nominal: BarrierFlags,
    /// Conditions no a within the bounds meets, each on its own (only
    /// evaluated when the filter acts).
    pub unmeetable: BarrierFlags,
    /// Conditions the returned a does not meet (shortfall above
    /// [`OUTER_UNMET_TOLERANCE`]).
    pub unmet: BarrierFlags,
    /// Conditions binding at the returned a (a solve only).
    pub active: BarrierFlags,
    /// Shortfall max(0, nᵢᵀa − rᵢ) at the returned a, in the row's units
    /// (m²/s² for h1, m/s² for the others); 0 below the tolerance.
    pub shortfall: [f64; MAX_BARRIERS],
    /// Interior-point iterations (0 without a solve).
    pub iterations: u32,
}

fn flags(a: [bool; MAX_BARRIERS]) -> BarrierFlags {
    BarrierFlags {
        corridor: a[CORRIDOR],
        ceiling: a[CEILING],
        climb_rate: a[CLIMB_RATE],
        descent_rate: a[DESCENT_RATE],
        floor: a[FLOOR],
    }
}

/// Errors building an [`OuterSafetyFilter`].
#[derive(Debug, thiserror::Error)]
pub enum OuterSafetyFilterError {
    /// A configuration value is out of range.
    #[error("invalid safety filter configuration: {0}")]
    Config(#[from] ConfigError),
    /// clarabel refused the problem (a bug: the data are ours).
    #[error("the outer safety QP solver could not be built: {0}")]
    Solver(String),
}

/// Constraint rows of the QP, in order (see the module doc): nb barrier rows,
/// nb slack signs, the vertical thrust floor, the tilt cone (3), the thrust
/// cone (4).
const CONE_ROWS: usize = 1 + 3 + 4;

/// The acceleration-level filter of one flight (it owns the QP solver).
pub struct OuterSafetyFilter {
    cfg: SafetyConfig,
    nb: usize,
    solver: DefaultSolver<f64>,
    /// Values of A in CSC order (see `new` for the pattern).
    a_values: Vec<f64>,
    b_values: Vec<f64>,
    solves: u64,
    /// `[safety] release_dwell_s` in calls of [`Self::filter`] (0: off).
    dwell_calls: u32,
    /// Per row, the calls it stays released for.
    release_left: [u32; MAX_BARRIERS],
}

impl std::fmt::Debug for OuterSafetyFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OuterSafetyFilter")
            .field("cfg", &self.cfg)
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
        .tol_gap_abs(1e-11)
        .tol_gap_rel(1e-11)
        .tol_feas(1e-11)
        .build()
        .expect("constant clarabel settings are valid")
}

impl OuterSafetyFilter {
    /// Validates `cfg` and builds the QP (the only allocation of its life).
    pub fn new(cfg: &SafetyConfig) -> Result<Self, OuterSafetyFilterError> {
        cfg.validate()?;
        let nb = cfg.barrier_count();
        let nv = 3 + nb;
        let m = 2 * nb + CONE_ROWS;
        let (r_floor, r_tilt, r_thrust) = (2 * nb, 2 * nb + 1, 2 * nb + 4);
        // Columns Δa_x, Δa_y: nb barrier entries, the tilt and thrust cones'
        // x (y) rows. Column Δa_z: nb barrier entries, the thrust floor, the
        // thrust cone's w row. Column σᵢ: barrier row i, its sign row.
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut vals = Vec::new();
        for k in 0..2 {
            for i in 0..nb {
                rowval.push(i);
                vals.push(0.5);
            }
            rowval.push(r_tilt + 1 + k);
            vals.push(-1.0);
            rowval.push(r_thrust + 1 + k);
            vals.push(-1.0);
            colptr.push(rowval.len());
        }
        for i in 0..nb {
            rowval.push(i);
            vals.push(0.5);
        }
        rowval.push(r_floor);
        vals.push(1.0);
        rowval.push(r_thrust + 3);
        vals.push(1.0);
        colptr.push(rowval.len());
        for i in 0..nb {
            rowval.push(i);
            vals.push(-1.0);
            rowval.push(nb + i);
            vals.push(-1.0);
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(m, nv, colptr, rowval, vals.clone());
        // ½‖Δa‖²: P = diag(1, 1, 1, 0, …), upper triangle.
        let mut p_colptr = vec![0, 1, 2, 3];
        p_colptr.resize(nv + 1, 3);
        let p = CscMatrix::new(nv, nv, p_colptr, vec![0, 1, 2], vec![1.0; 3]);
        let mut q = vec![0.0; nv];
        for (i, qi) in q.iter_mut().skip(3).enumerate() {
            *qi = slack_weight(cfg, i);
        }
        let mut b = vec![1.0; m];
        for bi in b.iter_mut().skip(nb).take(nb) {
            *bi = 0.0;
        }
        b[r_tilt] = 5.0;
        b[r_thrust] = 20.0;
        b[r_thrust + 3] = 9.8;
        let cones = [
            SupportedConeT::NonnegativeConeT(2 * nb + 1),
            SupportedConeT::SecondOrderConeT(3),
            SupportedConeT::SecondOrderConeT(4),
        ];
        let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, qp_settings())
            .map_err(|e| OuterSafetyFilterError::Solver(e.to_string()))?;
        if !solver.is_data_update_allowed() {
            return Err(OuterSafetyFilterError::Solver(
                "clarabel does not allow data updates".into(),
            ));
        }
        Ok(Self {
            cfg: cfg.clone(),
            nb,
            solver,
            a_values: vals,
            b_values: b,
            solves: 0,
            dwell_calls: 0,
            release_left: [0; MAX_BARRIERS],
        })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &SafetyConfig {
        &self.cfg
    }

    /// The same filter, called every `period_s` \[s\]: sets the calls
    /// `[safety] release_dwell_s` lasts.
    pub fn with_control_period(mut self, period_s: f64) -> Self {
        self.dwell_calls = self
            .cfg
            .release_dwell_s
            .map_or(0, |t| (t / period_s).round().max(1.0) as u32);
        self
    }

    /// QP solves since [`Self::new`].
    pub fn solve_count(&self) -> u64 {
        self.solves
    }

    /// One step: the acceleration to fly and what the filter did.
    pub fn filter(&mut self, inp: &OuterSafetyInputs) -> OuterFilterStep {
        let cfg = &self.cfg;
        let nb = self.nb;
        let a_nom = inp.accel_nominal_ned;
        for left in &mut self.release_left {
            *left = left.saturating_sub(1);
        }
        let mut step = OuterFilterStep {
            outcome: OuterFilterOutcome::Inactive,
            accel_ned: a_nom,
            delta_accel_ned: Vector3::zeros(),
            change_beyond_saturation_m_s2: 0.0,
            barriers: barriers(
                cfg,
                &inp.position_ned,
                &inp.velocity_ned,
                &inp.ref_position_ned,
                &inp.ref_velocity_ned,
            ),
            violated_by_nominal: BarrierFlags::default(),
            unmeetable: BarrierFlags::default(),
            unmet: BarrierFlags::default(),
            active: BarrierFlags::default(),
            shortfall: [0.0; MAX_BARRIERS],
            iterations: 0,
        };
        if !inputs_finite(inp) {
            step.outcome = OuterFilterOutcome::NonFiniteInput;
            return step;
        }
        let con = outer_constraints(cfg, inp);
        let g = inp.gravity_m_s2;
        let bd = &inp.bounds;
        // A condition is at stake when a_nom, or what the saturations make of
        // it, violates it (see the module doc); its shortfall is the larger.
        let a_sat = bd.saturate(&a_nom, g);
        let mut violated = [false; MAX_BARRIERS];
        for (i, v) in violated.iter_mut().enumerate().take(nb) {
            let short = (-con.slack(i, &a_nom)).max(-con.slack(i, &a_sat));
            *v = short > 0.0;
            if short > OUTER_UNMET_TOLERANCE {
                step.shortfall[i] = short;
            }
        }
        step.violated_by_nominal = flags(violated);
        if !violated.iter().any(|&v| v) {
            return step; // Inactive: a_nom, bit for bit.
        }
        // Until a solve succeeds, `step` describes a_nom.
        step.unmet = flags(step.shortfall.map(|s| s > OUTER_UNMET_TOLERANCE));
        let mut unmeetable = [false; MAX_BARRIERS];
        for (i, u) in unmeetable.iter_mut().enumerate().take(nb) {
            *u = min_over_bounds(&con.normal[i], bd, g) > con.rhs[i];
        }
        step.unmeetable = flags(unmeetable);
        // Released: unmeetable now, or within the dwell of the last time
        // it was (module doc, "dwell").
        let mut released = unmeetable;
        if self.dwell_calls > 0 {
            for i in 0..nb {
                if unmeetable[i] {
                    self.release_left[i] = self.dwell_calls;
                } else if self.release_left[i] > 0 {
                    released[i] = true;
                }
            }
        }
        let (a_max, w_lo, h_max) = (
            bd.max_thrust_accel_m_s2,
            bd.min_thrust_accel_m_s2.max(0.0),
            bd.max_horizontal_accel_m_s2,
        );
        if !(w_lo < a_max) || !(h_max > 0.0) {
            step.outcome = OuterFilterOutcome::NoAuthority;
            return step;
        }

        // Every a within the thrust cone is within A of (0, 0, g), so a unit
        // row whose right-hand side exceeds this cap never binds: capping it
        // keeps the data well scaled without changing the feasible set.
        let cap = 1.0 + a_max + (a_nom - Vector3::new(0.0, 0.0, g)).norm();
        let per_xy = nb + 2;
        let (col_z, col_s) = (2 * per_xy, 2 * per_xy + nb + 2);
        for i in 0..nb {
            let n = con.normal[i];
            let norm = n.norm();
            let (unit, r) = if released[i] {
                // Released (module doc): 0 ≤ cap, always met, σᵢ = 0.
                (Vector3::zeros(), cap)
            } else if norm > 1e-12 {
                (n / norm, (con.slack(i, &a_nom) / norm).min(cap))
            } else {
                // A zero row: 0 ≤ r, met (r ≥ 0) or met only by its slack.
                (Vector3::zeros(), con.slack(i, &a_nom).min(cap))
            };
            self.a_values[i] = unit.x;
            self.a_values[per_xy + i] = unit.y;
            self.a_values[col_z + i] = unit.z;
            self.b_values[i] = r;
        }
        debug_assert_eq!(self.a_values.len(), col_s + 2 * nb);
        let (r_floor, r_tilt, r_thrust) = (2 * nb, 2 * nb + 1, 2 * nb + 4);
        self.b_values[r_floor] = g - w_lo - a_nom.z;
        self.b_values[r_tilt] = h_max;
        self.b_values[r_tilt + 1] = a_nom.x;
        self.b_values[r_tilt + 2] = a_nom.y;
        self.b_values[r_thrust] = a_max;
        self.b_values[r_thrust + 1] = a_nom.x;
        self.b_values[r_thrust + 2] = a_nom.y;
        self.b_values[r_thrust + 3] = g - a_nom.z;
        let solver = &mut self.solver;
        if solver.update_A(&self.a_values).is_err() || solver.update_b(&self.b_values).is_err() {
            step.outcome = OuterFilterOutcome::SolverFailed;
            return step;
        }
        solver.solve();
        self.solves += 1;
        let sol = &solver.solution;
        step.iterations = sol.iterations;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let da = Vector3::new(sol.x[0], sol.x[1], sol.x[2]);
                let a = a_nom + da;
                step.accel_ned = a;
                step.delta_accel_ned = da;
                step.change_beyond_saturation_m_s2 = (a - a_sat).norm();
                let mut active = [false; MAX_BARRIERS];
                let mut short = [0.0; MAX_BARRIERS];
                for (i, (act, sh)) in active.iter_mut().zip(&mut short).enumerate().take(nb) {
                    *act = sol.z[i] > sol.s[i];
                    let s = -con.slack(i, &a);
                    if s > OUTER_UNMET_TOLERANCE {
                        *sh = s;
                    }
                }
                step.active = flags(active);
                step.shortfall = short;
                step.unmet = flags(short.map(|s| s > 0.0));
                step.outcome = if step.unmet.any() {
                    OuterFilterOutcome::Relaxed
                } else {
                    OuterFilterOutcome::Solved
                };
            }
            _ => step.outcome = OuterFilterOutcome::SolverFailed,
        }
        step
    }
}

/// The vertical acceleration to apply: eq. 36's own, `a_z_commanded`, moved
/// into the interval the rows `step` meets leave for a_z at its horizontal
/// answer, and within the bounds when it has to be moved; `step` is
/// re-described at the acceleration so applied.
///
/// Why (controller.rs): a_nom's a_z re-derives eq. 36's altitude row with
/// the inner loop's Û_z of the period before, while the thrust eq. 36
/// commands carries this period's, and the robust term D̂_M tanh(e_c/ε)
/// can move it by metres per second squared from one period to the next.
/// Adding the filter's Δa_z to that thrust would hold the rows for an
/// acceleration that is not the one applied. Rows `step` does not meet
/// (released as unmeetable, or relaxed) are not held here; after a failed
/// step nothing is.
pub fn hold_vertical_command(
    step: &mut OuterFilterStep,
    con: &OuterConstraints,
    bounds: &AccelerationBounds,
    gravity_m_s2: f64,
    a_z_commanded: f64,
) -> f64 {
    if step.outcome.failed() || !a_z_commanded.is_finite() {
        return a_z_commanded;
    }
    let a_xy = step.accel_ned.xy();
    let skip = step.unmet.as_array();
    let released = step.unmeetable.as_array();
    // nᵢ,z a_z ≤ rᵢ − nᵢ,xyᵀ a_xy for every row held: a_z ∈ [lo, hi].
    let (mut lo, mut hi) = ((f64::NEG_INFINITY, None), (f64::INFINITY, None));
    for i in 0..con.rows {
        if skip[i] || released[i] {
            continue;
        }
        let n = con.normal[i];
        let r = con.rhs[i] - n.x * a_xy.x - n.y * a_xy.y;
        if n.z > 1e-12 && r / n.z < hi.0 {
            hi = (r / n.z, Some(i));
        } else if n.z < -1e-12 && r / n.z > lo.0 {
            lo = (r / n.z, Some(i));
        }
    }
    let within = a_z_commanded >= lo.0 && a_z_commanded <= hi.0;
    if within && step.outcome == OuterFilterOutcome::Inactive {
        return a_z_commanded; // every row met: nothing to hold or report
    }
    // Moved: to the nearest end, kept within the thrust the bounds allow
    // at a_xy (w = g − a_z ∈ [T_min/m, √(A² − ‖a_xy‖²)]).
    let w_hi = (bounds.max_thrust_accel_m_s2.powi(2) - a_xy.norm_squared())
        .max(0.0)
        .sqrt();
    let (b_lo, b_hi) = (
        gravity_m_s2 - w_hi,
        gravity_m_s2 - bounds.min_thrust_accel_m_s2.max(0.0),
    );
    let (lo_b, hi_b) = (lo.0.max(b_lo), hi.0.min(b_hi));
    let (a_z, bound_row) = if within {
        (a_z_commanded, None)
    } else if lo_b > hi_b {
        (step.accel_ned.z, None) // numerically empty: the filter's own answer
    } else if a_z_commanded < lo_b {
        (lo_b, lo.1.filter(|_| lo.0 >= b_lo))
    } else {
        (hi_b, hi.1.filter(|_| hi.0 <= b_hi))
    };
    let mut a = step.accel_ned;
    a.z = a_z;
    // What the loops commanded: eq. 68's u_xy and eq. 36's own a_z.
    let a_nom = step.accel_ned - step.delta_accel_ned;
    let commanded = Vector3::new(a_nom.x, a_nom.y, a_z_commanded);
    if step.outcome == OuterFilterOutcome::Inactive {
        step.outcome = OuterFilterOutcome::Held;
        step.violated_by_nominal = flags(std::array::from_fn(|i| {
            i < con.rows && con.slack(i, &commanded) < 0.0
        }));
    }
    step.change_beyond_saturation_m_s2 = (a - bounds.saturate(&commanded, gravity_m_s2)).norm();
    let mut active = step.active.as_array();
    if let Some(i) = bound_row {
        active[i] = true;
    }
    step.active = flags(active);
    step.shortfall = std::array::from_fn(|i| {
        let short = if i < con.rows { -con.slack(i, &a) } else { 0.0 };
        if short > OUTER_UNMET_TOLERANCE {
            short
        } else {
            0.0
        }
    });
    step.unmet = flags(step.shortfall.map(|s| s > 0.0));
    if step.outcome.modified() {
        step.outcome = if step.unmet.any() {
            OuterFilterOutcome::Relaxed
        } else {
            OuterFilterOutcome::Solved
        };
    }
    step.delta_accel_ned.z = a_z - a_nom.z;
    step.accel_ned = a;
    a_z
}

fn inputs_finite(inp: &OuterSafetyInputs) -> bool {
    let ok = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
    ok(&inp.position_ned)
        && ok(&inp.velocity_ned)
        && ok(&inp.ref_position_ned)
        && ok(&inp.ref_velocity_ned)
        && ok(&inp.ref_acceleration_ned)
        && ok(&inp.uncertainty_ned)
        && ok(&inp.accel_nominal_ned)
        && inp.gravity_m_s2.is_finite()
        && inp.bounds.max_thrust_accel_m_s2.is_finite()
        && inp.bounds.min_thrust_accel_m_s2.is_finite()
        && inp.bounds.max_horizontal_accel_m_s2.is_finite()
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector2};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const G: f64 = 9.81;
    const DT: f64 = 0.01;

    fn loose() -> AccelerationBounds {
        AccelerationBounds {
            max_thrust_accel_m_s2: 40.0,
            min_thrust_accel_m_s2: 0.0,
            max_horizontal_accel_m_s2: 30.0,
        }
    }

    /// A double integrator p̈ = a + d, flown at 100 Hz with a held over each
    /// period (integrated exactly), against a reference moving east at
    /// 12 m/s at 50 m altitude. `nominal(t, p, v)` is the command before the
    /// filter, `dist(t)` the true disturbance, `u_hat` the filter's estimate.
    struct Sim {
        cfg: SafetyConfig,
        filter: OuterSafetyFilter,
        p: Vector3<f64>,
        v: Vector3<f64>,
        u_hat: Vector3<f64>,
        bounds: AccelerationBounds,
    }

    struct Trace {
        h: Vec<[f64; 4]>,
        steps: Vec<OuterFilterStep>,
        a_nom: Vec<Vector3<f64>>,
    }

    impl Sim {
        fn new(cfg: SafetyConfig, p: Vector3<f64>, v: Vector3<f64>) -> Self {
            Self {
                filter: OuterSafetyFilter::new(&cfg).unwrap(),
                cfg,
                p,
                v,
                u_hat: Vector3::zeros(),
                bounds: loose(),
            }
        }

        fn reference(t: f64) -> (Vector3<f64>, Vector3<f64>) {
            (
                Vector3::new(0.0, 12.0 * t, -50.0),
                Vector3::new(0.0, 12.0, 0.0),
            )
        }

        fn run(
            &mut self,
            seconds: f64,
            nominal: impl Fn(f64, &Vector3<f64>, &Vector3<f64>) -> Vector3<f64>,
            dist: impl Fn(f64) -> Vector3<f64>,
        ) -> Trace {
            let mut tr = Trace {
                h: vec![],
                steps: vec![],
                a_nom: vec![],
            };
            let n = (seconds / DT).round() as usize;
            for k in 0..n {
                let t = k as f64 * DT;
                let (pd, vd) = Self::reference(t);
                let a_nom = nominal(t, &self.p, &self.v);
                let step = self.filter.filter(&OuterSafetyInputs {
                    position_ned: self.p,
                    velocity_ned: self.v,
                    ref_position_ned: pd,
                    ref_velocity_ned: vd,
                    ref_acceleration_ned: Vector3::zeros(),
                    ref_jerk_ned: Vector3::zeros(),
                    gravity_m_s2: G,
                    uncertainty_ned: self.u_hat,
                    accel_nominal_ned: a_nom,
                    bounds: self.bounds,
                });
                let acc = step.accel_ned + dist(t);
                self.p += self.v * DT + acc * (0.5 * DT * DT);
                self.v += acc * DT;
                let (pd, vd) = Self::reference(t + DT);
                let b = barriers(&self.cfg, &self.p, &self.v, &pd, &vd);
                tr.h.push([
                    b.corridor_m2,
                    b.ceiling_m,
                    b.climb_rate_m_s,
                    b.descent_rate_m_s,
                ]);
                tr.steps.push(step);
                tr.a_nom.push(a_nom);
            }
            tr
        }
    }

    fn min_h(tr: &Trace, i: usize) -> f64 {
        tr.h.iter().map(|h| h[i]).fold(f64::INFINITY, f64::min)
    }

    /// Issue #15 item 8b: a nominal command that drives the vehicle out of
    /// the corridor at 3 m/s², a disturbance at the bound δ1 that pushes the
    /// same way, and the filter knowing nothing of it (Û = 0): h1 stays ≥ 0,
    /// and (analytic check) settles where the true condition binds with what
    /// the margin leaves: ḧ1 + k2p ḣ1 + k1p h1 = ε1 − 2‖e⊥‖δ1 = ε1,0, so
    /// h1 → ε1,0/k1p. A rotating disturbance of the same size is held too,
    /// and so is a known disturbance whose estimate is off by less than δ1.
    #[test]
    fn corridor_holds_a_double_integrator_under_a_bounded_disturbance() {
        let cfg = SafetyConfig::default();
        let delta = cfg.uncertainty_bound_m_s2;
        let north = Vector3::new(1.0, 0.0, 0.0);
        let out = |_: f64, _: &Vector3<f64>, _: &Vector3<f64>| 3.0 * north;

        let mut sim = Sim::new(
            cfg.clone(),
            Vector3::new(2.0, 0.0, -50.0),
            Vector3::new(0.0, 12.0, 0.0),
        );
        let tr = sim.run(40.0, out, |_| delta * north);
        assert!(min_h(&tr, 0) >= 0.0, "min h1 = {}", min_h(&tr, 0));
        let h_end = tr.h.last().unwrap()[0];
        let want = cfg.corridor_margin_m2_s2 / cfg.k1p;
        assert!((h_end - want).abs() < 1e-6, "h1 → {h_end}, analytic {want}");
        assert!(tr
            .steps
            .iter()
            .any(|s| s.outcome == OuterFilterOutcome::Solved));
        assert!(tr.steps.iter().all(|s| !s.unmet.any()));
        // Only the corridor was at stake, and the filter acted on it alone.
        assert!(tr.steps.iter().all(|s| {
            let v = s.violated_by_nominal;
            !(v.ceiling || v.climb_rate || v.descent_rate)
        }));

        // Disturbance of size δ1 turning in the cross-track plane.
        let mut sim = Sim::new(
            cfg.clone(),
            Vector3::new(-3.0, 0.0, -52.0),
            Vector3::new(1.0, 12.0, 0.5),
        );
        let tr = sim.run(
            60.0,
            |t, _, _| 3.0 * Vector3::new((0.3 * t).cos(), 0.0, 0.3 * (0.3 * t).sin()),
            |t| delta * Vector3::new((0.9 * t).cos(), 0.0, (0.9 * t).sin()),
        );
        assert!(min_h(&tr, 0) >= 0.0, "min h1 = {}", min_h(&tr, 0));

        // A large disturbance the ESO has estimated to within 0.8 δ1.
        let mut sim = Sim::new(
            cfg.clone(),
            Vector3::new(2.0, 0.0, -50.0),
            Vector3::new(0.0, 12.0, 0.0),
        );
        sim.u_hat = 2.6 * north;
        let tr = sim.run(40.0, out, |_| (2.6 + 0.8 * delta) * north);
        assert!(min_h(&tr, 0) >= 0.0, "min h1 = {}", min_h(&tr, 0));
        // The filter's model is off by 0.8 δ1: h1 settles at
        // (ε1 − 2‖e⊥‖·0.8δ1)/k1p = (2‖e⊥‖·0.2δ1 + ε1,0)/k1p.
        let h_end = tr.h.last().unwrap()[0];
        let e = (100.0 - h_end).sqrt();
        let want = (2.0 * e * 0.2 * delta + cfg.corridor_margin_m2_s2) / cfg.k1p;
        assert!((h_end - want).abs() < 1e-4, "h1 → {h_end}, analytic {want}");
    }

    /// With no disturbance and a nominal command that is safe (a PD tracking
    /// the path), the filter never acts and returns a_nom bit for bit.
    #[test]
    fn a_safe_nominal_is_returned_exactly() {
        let cfg = SafetyConfig::default();
        let mut sim = Sim::new(
            cfg,
            Vector3::new(4.0, -2.0, -53.0),
            Vector3::new(0.5, 11.0, -0.3),
        );
        let pd_law = |t: f64, p: &Vector3<f64>, v: &Vector3<f64>| {
            let (pd, vd) = Sim::reference(t);
            -0.8 * (p - pd) - 1.6 * (v - vd)
        };
        let tr = sim.run(30.0, pd_law, |_| Vector3::zeros());
        for (s, a) in tr.steps.iter().zip(&tr.a_nom) {
            assert_eq!(s.outcome, OuterFilterOutcome::Inactive);
            assert_eq!(s.accel_ned, *a, "bit for bit");
            assert_eq!(s.delta_accel_ned, Vector3::zeros());
            assert!(!s.violated_by_nominal.any() && !s.unmet.any());
        }
        assert_eq!(sim.filter.solve_count(), 0);
        assert!(min_h(&tr, 0) > 0.0);
    }

    /// On the path at `altitude_m`, flying east at 12 m/s and sinking at
    /// `v_down_m_s`, Û = 0, a_nom = (0.3, −0.2, 1.0), loose bounds.
    fn on_path_inputs(altitude_m: f64, v_down_m_s: f64) -> OuterSafetyInputs {
        OuterSafetyInputs {
            position_ned: Vector3::new(0.0, 0.0, -altitude_m),
            velocity_ned: Vector3::new(0.0, 12.0, v_down_m_s),
            ref_position_ned: Vector3::new(0.0, 0.0, -altitude_m),
            ref_velocity_ned: Vector3::new(0.0, 12.0, 0.0),
            ref_acceleration_ned: Vector3::zeros(),
            ref_jerk_ned: Vector3::zeros(),
            gravity_m_s2: G,
            uncertainty_ned: Vector3::zeros(),
            accel_nominal_ned: Vector3::new(0.3, -0.2, 1.0),
            bounds: loose(),
        }
    }

    /// A wide corridor so only the vertical barriers are at stake.
    fn vertical_cfg() -> SafetyConfig {
        SafetyConfig {
            corridor_half_width_m: 500.0,
            ..SafetyConfig::default()
        }
    }

    /// Ceiling: commanded up at 2 m/s² from 100 m under a 110 m ceiling,
    /// with an updraft at the bound δ2 the filter does not know. The climb
    /// rate holds on the way up; the ceiling holds and (analytic) h2 settles
    /// at εz,0/k1z, where the true condition binds with the margin's rest.
    #[test]
    fn ceiling_holds_under_an_updraft_at_the_bound() {
        let cfg = vertical_cfg();
        let d2 = cfg.vertical_uncertainty_bound_m_s2;
        let up = Vector3::new(0.0, 0.0, -1.0);
        let mut sim = Sim::new(
            cfg.clone(),
            Vector3::new(0.0, 0.0, -100.0),
            Vector3::new(0.0, 12.0, 0.0),
        );
        let tr = sim.run(40.0, |_, _, _| 2.0 * up, |_| d2 * up);
        assert!(min_h(&tr, 1) >= 0.0, "min h2 = {}", min_h(&tr, 1));
        assert!(min_h(&tr, 2) >= 0.0, "min h3 = {}", min_h(&tr, 2));
        assert!(tr.steps.iter().any(|s| s.violated_by_nominal.climb_rate));
        assert!(tr.steps.iter().any(|s| s.active.ceiling));
        let h_end = tr.h.last().unwrap()[1];
        let want = cfg.vertical_margin_m_s2 / cfg.k1z;
        assert!((h_end - want).abs() < 1e-6, "h2 → {h_end}, analytic {want}");
        assert!(tr.steps.iter().all(|s| !s.unmet.any()));
    }

    /// Climb and descent rates: commanded at 3 m/s² up (down), pushed the same
    /// way at the bound δ2: h3 (h4) stays ≥ 0 and settles at εz,0/k3 (/k4).
    #[test]
    fn rate_barriers_hold_under_a_disturbance_at_the_bound() {
        let cfg = vertical_cfg();
        let d2 = cfg.vertical_uncertainty_bound_m_s2;
        let down = Vector3::new(0.0, 0.0, 1.0);
        for (sign, row, k, start) in [(-1.0, 2, cfg.k3, -20.0), (1.0, 3, cfg.k4, -100.0)] {
            let mut sim = Sim::new(
                cfg.clone(),
                Vector3::new(0.0, 0.0, start),
                Vector3::new(0.0, 12.0, 0.0),
            );
            let tr = sim.run(8.0, |_, _, _| sign * 3.0 * down, |_| sign * d2 * down);
            assert!(min_h(&tr, row) >= 0.0, "row {row}: min {}", min_h(&tr, row));
            let h_end = tr.h.last().unwrap()[row];
            let want = cfg.vertical_margin_m_s2 / k;
            assert!((h_end - want).abs() < 1e-6, "row {row}: {h_end} vs {want}");
            assert!(tr.steps.iter().all(|s| !s.unmet.any()));
            // Without the filter the same command breaks the limit.
            let v_free = 8.0 * (3.0 + d2);
            assert!(v_free > 3.5);
        }
    }

    fn random_inputs(rng: &mut ChaCha8Rng, bounds: AccelerationBounds) -> OuterSafetyInputs {
        let chi: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        let speed = if rng.gen_bool(0.2) { 0.05 } else { 12.0 };
        let vd = Vector3::new(
            speed * chi.cos(),
            speed * chi.sin(),
            rng.gen_range(-2.5..2.5),
        );
        let alt = rng.gen_range(80.0..111.0);
        OuterSafetyInputs {
            position_ned: Vector3::new(rng.gen_range(-9.0..9.0), rng.gen_range(-9.0..9.0), -alt),
            velocity_ned: vd
                + Vector3::new(
                    rng.gen_range(-3.0..3.0),
                    rng.gen_range(-3.0..3.0),
                    rng.gen_range(-1.5..1.5),
                ),
            ref_position_ned: Vector3::new(0.0, 0.0, -alt + rng.gen_range(-5.0..5.0)),
            ref_velocity_ned: vd,
            ref_acceleration_ned: Vector3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-0.5..0.5),
            ),
            ref_jerk_ned: Vector3::zeros(),
            gravity_m_s2: G,
            uncertainty_ned: Vector3::new(
                rng.gen_range(-2.0..2.0),
                rng.gen_range(-2.0..2.0),
                rng.gen_range(-1.0..1.0),
            ),
            accel_nominal_ned: Vector3::new(
                rng.gen_range(-4.0..4.0),
                rng.gen_range(-4.0..4.0),
                rng.gen_range(-3.0..3.0),
            ),
            bounds,
        }
    }

    /// Exact projection onto {nᵢᵀa ≤ rᵢ} by enumerating active sets (no
    /// clarabel): the smallest feasible KKT point. None if no subset gives a
    /// feasible point (the rows conflict).
    fn exact_projection(con: &OuterConstraints, a0: &Vector3<f64>) -> Option<Vector3<f64>> {
        let nb = con.rows;
        let mut best: Option<Vector3<f64>> = None;
        for mask in 0u32..(1 << nb) {
            let idx: Vec<usize> = (0..nb).filter(|i| mask & (1 << i) != 0).collect();
            if idx.len() > 3 {
                continue;
            }
            let k = idx.len();
            let nmat = nalgebra::DMatrix::from_fn(k, 3, |r, c| con.normal[idx[r]][c]);
            let resid =
                nalgebra::DVector::from_fn(k, |r, _| con.normal[idx[r]].dot(a0) - con.rhs[idx[r]]);
            let gram = &nmat * nmat.transpose();
            let Some(inv) = gram.clone().try_inverse() else {
                continue;
            };
            let lam = inv * resid;
            if lam.iter().any(|&l| l < -1e-12) {
                continue;
            }
            let da = -(nmat.transpose() * lam);
            let a = a0 + Vector3::new(da[0], da[1], da[2]);
            if (0..nb).all(|i| con.slack(i, &a) >= -1e-9) {
                let better = best.map_or(true, |b| (a - a0).norm() < (b - a0).norm());
                if better {
                    best = Some(a);
                }
            }
        }
        best
    }

    /// With bounds that do not bind, the answer is the exact Euclidean
    /// projection of a_nom onto the rows (computed by active-set
    /// enumeration), and the filter reports every row as met; where the rows
    /// conflict it reports a relaxation.
    #[test]
    fn matches_the_exact_projection_when_the_bounds_are_loose() {
        let cfg = SafetyConfig {
            floor_altitude_m: Some(75.0),
            ..SafetyConfig::default()
        };
        let mut f = OuterSafetyFilter::new(&cfg).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut solved, mut inactive, mut relaxed) = (0, 0, 0);
        let mut worst: f64 = 0.0;
        let b = loose();
        let within = |a: &Vector3<f64>| {
            let w = G - a.z;
            a.xy().norm() < b.max_horizontal_accel_m_s2
                && (a.xy().norm_squared() + w * w).sqrt() < b.max_thrust_accel_m_s2
                && w > b.min_thrust_accel_m_s2
        };
        for _ in 0..800 {
            let inp = random_inputs(&mut rng, loose());
            let con = outer_constraints(&cfg, &inp);
            let step = f.filter(&inp);
            match step.outcome {
                OuterFilterOutcome::Inactive => {
                    inactive += 1;
                    assert_eq!(step.accel_ned, inp.accel_nominal_ned);
                }
                OuterFilterOutcome::Solved => {
                    let want = exact_projection(&con, &inp.accel_nominal_ned)
                        .expect("a feasible projection exists when the filter solved");
                    if within(&want) {
                        solved += 1;
                        worst = worst.max((step.accel_ned - want).norm());
                    }
                }
                OuterFilterOutcome::Relaxed => {
                    // Only when the rows conflict, or their projection needs
                    // more than the bounds allow.
                    relaxed += 1;
                    if let Some(a) = exact_projection(&con, &inp.accel_nominal_ned) {
                        assert!(!within(&a), "relaxed although {a} meets every row");
                    }
                }
                o => panic!("unexpected {o:?}"),
            }
        }
        assert!(
            solved > 100 && inactive > 100,
            "{solved} {inactive} {relaxed}"
        );
        assert!(worst < 1e-6, "vs exact projection: {worst}");
        eprintln!("solved {solved} inactive {inactive} relaxed {relaxed}; worst {worst:.2e}");
    }

    /// Descending at 5 m/s (h4 = −1.5 m/s) with thrust for only 12 m/s²:
    /// (63d) needs g − a_z ≥ 14.7 m/s², which no a within the bounds gives.
    /// The row is released (module doc): the filter keeps the other rows,
    /// which a_nom meets, so it flies a_nom, and reports h4 as unmeetable
    /// and unmet with its shortfall at a_nom.
    #[test]
    fn relaxes_with_a_reported_shortfall_when_thrust_is_short() {
        let cfg = vertical_cfg();
        let mut f = OuterSafetyFilter::new(&cfg).unwrap();
        let bounds = AccelerationBounds {
            max_thrust_accel_m_s2: 12.0,
            min_thrust_accel_m_s2: 0.0,
            max_horizontal_accel_m_s2: 5.0,
        };
        let inp = OuterSafetyInputs {
            position_ned: Vector3::new(0.0, 0.0, -60.0),
            velocity_ned: Vector3::new(0.0, 12.0, 5.0),
            ref_position_ned: Vector3::new(0.0, 0.0, -60.0),
            ref_velocity_ned: Vector3::new(0.0, 12.0, 0.0),
            ref_acceleration_ned: Vector3::zeros(),
            ref_jerk_ned: Vector3::zeros(),
            gravity_m_s2: G,
            uncertainty_ned: Vector3::zeros(),
            accel_nominal_ned: Vector3::new(1.0, -0.5, 0.0),
            bounds,
        };
        let con = outer_constraints(&cfg, &inp);
        let need = con.rhs[DESCENT_RATE]; // a_z ≤ need
        assert!(G - need > 12.0, "needs {} m/s² of thrust", G - need);
        let step = f.filter(&inp);
        assert_eq!(step.outcome, OuterFilterOutcome::Relaxed);
        assert!(step.violated_by_nominal.descent_rate);
        assert!(step.unmeetable.descent_rate && !step.unmeetable.ceiling);
        assert!(step.unmet.descent_rate);
        assert!(!step.unmet.ceiling && !step.unmet.climb_rate && !step.unmet.corridor);
        let a = step.accel_ned;
        assert!(
            (a - inp.accel_nominal_ned).norm() < 1e-6,
            "a_nom flown: {a}"
        );
        // The shortfall reported is h4's at a_nom: a_z − need.
        let want = inp.accel_nominal_ned.z - need;
        assert!(
            (step.shortfall[DESCENT_RATE] - want).abs() < 1e-6,
            "shortfall {} vs {want}",
            step.shortfall[DESCENT_RATE]
        );
        // The same row alone, exactly: min a_z over the bounds is g − 12.
        let m = min_over_bounds(&con.normal[DESCENT_RATE], &bounds, G);
        assert!((m - (G - 12.0)).abs() < 1e-9);
    }

    /// Above the ceiling and already sinking near the descent limit: the
    /// ceiling's HOCBF asks for a_z ≥ c, the descent limit allows a_z ≤ d,
    /// c > d, each row meetable alone within loose bounds. With
    /// `rate_priority` (module doc) the lexicographic optimum, derived by
    /// hand: a_z = d exactly (h4 met), the ceiling short by exactly c − d,
    /// a_xy = a_nom's (the corridor, met by a_nom, costs nothing to keep).
    /// With equal weights every a_z in [d, c] costs the same slack and the
    /// filter keeps a_nom's a_z = 1 m/s², missing the descent limit by 1 − d.
    #[test]
    fn a_rate_row_wins_against_the_ceiling_and_the_ceiling_shortfall_is_least() {
        let cfg = SafetyConfig {
            rate_priority: 100.0,
            ..vertical_cfg()
        };
        let mut f = OuterSafetyFilter::new(&cfg).unwrap();
        let altitude = cfg.ceiling_altitude_m + 6.0;
        let inp = on_path_inputs(altitude, cfg.max_descent_rate_m_s - 0.1);
        let con = outer_constraints(&cfg, &inp);
        // Ceiling row −a_z ≤ r2 ⇔ a_z ≥ −r2; descent row a_z ≤ r4.
        let (c, d) = (-con.rhs[CEILING], con.rhs[DESCENT_RATE]);
        assert!(
            c > d + 0.5,
            "the rows must conflict: a_z ≥ {c} and a_z ≤ {d}"
        );
        for i in [CEILING, DESCENT_RATE] {
            assert!(
                min_over_bounds(&con.normal[i], &loose(), G) < con.rhs[i],
                "row {i} meetable alone"
            );
        }
        let step = f.filter(&inp);
        assert_eq!(step.outcome, OuterFilterOutcome::Relaxed);
        assert!(!step.unmeetable.any());
        let a = step.accel_ned;
        assert!((a.z - d).abs() < 1e-6, "a_z = {} against d = {d}", a.z);
        assert!(!step.unmet.descent_rate && step.unmet.ceiling);
        assert!(
            (step.shortfall[CEILING] - (c - d)).abs() < 1e-6,
            "ceiling shortfall {} against c − d = {}",
            step.shortfall[CEILING],
            c - d
        );
        assert!(
            (a.xy() - inp.accel_nominal_ned.xy()).norm() < 1e-6,
            "a_xy {a}"
        );
        // Equal weights: every a_z in [d, c] costs the same slack, so the
        // quadratic keeps a_nom's a_z = 1 (in [d, c]) and misses h4.
        let mut f = OuterSafetyFilter::new(&vertical_cfg()).unwrap();
        let step = f.filter(&inp);
        assert!(d < 1.0 && 1.0 < c, "[{d}, {c}]");
        assert!((step.accel_ned.z - 1.0).abs() < 1e-6, "{}", step.accel_ned);
        assert!(step.unmet.descent_rate && step.unmet.ceiling);
    }

    /// Eq. 36's own a_z is held to the rows the filter met, by hand: at
    /// 100 m under the 110 m ceiling, sinking at 1 m/s, on the path, Û = 0,
    /// ε = 0.3 + 0.05: descent a_z ≤ k4 (3.5 − 1) − ε = 7.15, climb a_z ≥
    /// −(k3 (1 + 3.5) − ε) = −13.15, ceiling a_z ≥ −(k2z·1 + k1z·10 − ε) =
    /// −22.65; the corridor row is zero (on the path).
    #[test]
    fn eq36s_own_vertical_command_is_held_to_the_rows_met() {
        let cfg = vertical_cfg();
        let inp = on_path_inputs(100.0, 1.0);
        let con = outer_constraints(&cfg, &inp);
        let mut f = OuterSafetyFilter::new(&cfg).unwrap();
        let fresh = f.filter(&inp);
        assert_eq!(fresh.outcome, OuterFilterOutcome::Inactive);
        let held = |a_z: f64, bounds: &AccelerationBounds| {
            let mut step = fresh;
            let out = hold_vertical_command(&mut step, &con, bounds, G, a_z);
            (out, step)
        };
        // Within [−13.15, 7.15]: untouched, and so is the step.
        let (a, step) = held(5.0, &loose());
        assert_eq!((a, step), (5.0, fresh));
        // Above the descent row: to 7.15, reported as the filter acting.
        let (a, step) = held(9.0, &loose());
        assert!((a - 7.15).abs() < 1e-12, "{a}");
        assert_eq!(step.outcome, OuterFilterOutcome::Held);
        assert!(step.violated_by_nominal.descent_rate && step.active.descent_rate);
        assert!(!step.unmet.any());
        assert!((step.accel_ned - Vector3::new(0.3, -0.2, 7.15)).norm() < 1e-12);
        assert!((step.delta_accel_ned.z - 6.15).abs() < 1e-12);
        // Below the climb row: to −13.15.
        let (a, step) = held(-20.0, &loose());
        assert!((a + 13.15).abs() < 1e-12, "{a}");
        assert!(step.violated_by_nominal.climb_rate && step.active.climb_rate);
        assert!(!step.violated_by_nominal.ceiling);
        // With T_cap/m = 20: w = g − a_z ≤ √(20² − 0.13) keeps a_z ≥ −10.1868,
        // inside the rows: the bound, not a row, sets it.
        let tight = AccelerationBounds {
            max_thrust_accel_m_s2: 20.0,
            ..loose()
        };
        let (a, step) = held(-20.0, &tight);
        assert!((a - (G - (400.0f64 - 0.13).sqrt())).abs() < 1e-12, "{a}");
        assert!(!step.active.any() && !step.unmet.any());
        // A failed step holds nothing.
        let mut failed = fresh;
        failed.outcome = OuterFilterOutcome::NoAuthority;
        assert_eq!(
            hold_vertical_command(&mut failed, &con, &loose(), G, 9.0),
            9.0
        );
    }

    /// A row the filter relaxed is not held: with rates first the ceiling
    /// is relaxed against the descent limit (the test above this one's
    /// conflict), so eq. 36's a_z is held below the descent row only.
    #[test]
    fn a_relaxed_row_is_not_held_and_its_shortfall_is_the_applied_ones() {
        let cfg = SafetyConfig {
            rate_priority: 100.0,
            ..vertical_cfg()
        };
        let altitude = cfg.ceiling_altitude_m + 6.0;
        let inp = on_path_inputs(altitude, cfg.max_descent_rate_m_s - 0.1);
        let con = outer_constraints(&cfg, &inp);
        let (c, d) = (-con.rhs[CEILING], con.rhs[DESCENT_RATE]);
        let mut f = OuterSafetyFilter::new(&cfg).unwrap();
        let solved = f.filter(&inp);
        assert_eq!(solved.outcome, OuterFilterOutcome::Relaxed);
        for (commanded, want) in [(d + 1.0, d), (d - 5.0, d - 5.0)] {
            let mut step = solved;
            let a = hold_vertical_command(&mut step, &con, &loose(), G, commanded);
            assert!((a - want).abs() < 1e-12, "{a} against {want}");
            assert_eq!(step.outcome, OuterFilterOutcome::Relaxed);
            assert!(step.unmet.ceiling && !step.unmet.descent_rate);
            assert!(
                (step.shortfall[CEILING] - (c - want)).abs() < 1e-9,
                "{:?} against c − a_z = {}",
                step.shortfall,
                c - want
            );
        }
    }

    /// The corridor needs more lateral acceleration than eq. 69 can command
    /// (tilt bound 1 m/s²): the row is released, h1 is reported unmeetable
    /// and unmet, and the vertical rows (met by a_nom) are kept: a_nom flies.
    #[test]
    fn the_tilt_bound_limits_the_corridor_correction_and_it_is_reported() {
        let cfg = SafetyConfig::default();
        let mut f = OuterSafetyFilter::new(&cfg).unwrap();
        let bounds = AccelerationBounds {
            max_thrust_accel_m_s2: 20.0,
            min_thrust_accel_m_s2: 0.0,
            max_horizontal_accel_m_s2: 1.0,
        };
        let inp = OuterSafetyInputs {
            position_ned: Vector3::new(9.0, 0.0, -50.0),
            velocity_ned: Vector3::new(2.0, 12.0, 0.0),
            ref_position_ned: Vector3::new(0.0, 0.0, -50.0),
            ref_velocity_ned: Vector3::new(0.0, 12.0, 0.0),
            ref_acceleration_ned: Vector3::zeros(),
            ref_jerk_ned: Vector3::zeros(),
            gravity_m_s2: G,
            uncertainty_ned: Vector3::new(0.5, 0.0, 0.0),
            accel_nominal_ned: Vector3::new(0.5, 0.3, 0.0),
            bounds,
        };
        let step = f.filter(&inp);
        assert_eq!(step.outcome, OuterFilterOutcome::Relaxed);
        assert!(step.unmeetable.corridor && step.unmet.corridor);
        assert!(!step.unmet.ceiling && !step.unmet.descent_rate && !step.unmet.climb_rate);
        let a = step.accel_ned;
        assert!(
            (a - inp.accel_nominal_ned).norm() < 1e-6,
            "a_nom flown: {a}"
        );
        let con = outer_constraints(&cfg, &inp);
        let short = -con.slack(CORRIDOR, &a);
        assert!(short > 0.0 && (step.shortfall[CORRIDOR] - short).abs() < 1e-9);
    }

    /// Bounds binding (random small tilt and thrust): the answer is within the
    /// bounds, meets every meetable row, and no feasible point sampled near it
    /// is closer to a_nom (first-order optimality by brute force).
    #[test]
    fn with_binding_bounds_no_sampled_feasible_point_is_closer() {
        let cfg = SafetyConfig::default();
        let mut f = OuterSafetyFilter::new(&cfg).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut checked = 0;
        for _ in 0..300 {
            let bounds = AccelerationBounds {
                max_thrust_accel_m_s2: rng.gen_range(10.5..14.0),
                min_thrust_accel_m_s2: rng.gen_range(0.0..6.0),
                max_horizontal_accel_m_s2: rng.gen_range(1.0..4.0),
            };
            let inp = random_inputs(&mut rng, bounds);
            let step = f.filter(&inp);
            if step.outcome != OuterFilterOutcome::Solved {
                continue;
            }
            let con = outer_constraints(&cfg, &inp);
            let inside = |a: &Vector3<f64>, tol: f64| {
                let w = G - a.z;
                a.xy().norm() <= bounds.max_horizontal_accel_m_s2 + tol
                    && (a.xy().norm_squared() + w * w).sqrt() <= bounds.max_thrust_accel_m_s2 + tol
                    && w >= bounds.min_thrust_accel_m_s2 - tol
                    && (0..con.rows).all(|i| con.slack(i, a) >= -tol)
            };
            let a = step.accel_ned;
            assert!(inside(&a, 1e-6), "answer outside: {a}");
            let d0 = (a - inp.accel_nominal_ned).norm();
            for _ in 0..400 {
                let r: f64 = rng.gen_range(1e-4..0.5);
                let dir = Vector3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
                let c = a + r * dir;
                if inside(&c, 0.0) {
                    assert!(
                        (c - inp.accel_nominal_ned).norm() >= d0 - 1e-6,
                        "a feasible point is closer: {c} vs {a}"
                    );
                }
            }
            checked += 1;
        }
        assert!(checked > 30, "{checked}");
    }

    /// min_over_bounds against a dense grid of the bounds' set.
    #[test]
    fn min_over_bounds_matches_a_grid() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..50 {
            let b = AccelerationBounds {
                max_thrust_accel_m_s2: rng.gen_range(8.0..20.0),
                min_thrust_accel_m_s2: rng.gen_range(0.0..7.0),
                max_horizontal_accel_m_s2: rng.gen_range(0.5..8.0),
            };
            let n = Vector3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            );
            let exact = min_over_bounds(&n, &b, G);
            // The grid runs over w = A cos τ (so √(A² − w²) = A sin τ is
            // smooth in τ) and includes the kink w* = √(A² − H²) and the ends.
            let (a, h, w_lo) = (
                b.max_thrust_accel_m_s2,
                b.max_horizontal_accel_m_s2,
                b.min_thrust_accel_m_s2,
            );
            let nxy = n.xy().norm();
            let f = |w: f64| n.z * (G - w) - nxy * h.min((a * a - w * w).max(0.0).sqrt());
            let tau_max = (w_lo / a).acos();
            let steps = 20_000;
            let mut grid = f(w_lo).min(f(a));
            let kink = (a * a - h * h).max(0.0).sqrt();
            if kink >= w_lo {
                grid = grid.min(f(kink));
            }
            for k in 0..=steps {
                grid = grid.min(f(a * (tau_max * k as f64 / steps as f64).cos()));
            }
            // `exact` is a value of the function, so never below the minimum.
            assert!(
                exact <= grid + 1e-9 && grid - exact < 1e-6,
                "{exact} vs {grid}"
            );
            // And the reduction to one variable is right: no point of the
            // three-dimensional set does better.
            for _ in 0..5000 {
                let (r, phi): (f64, f64) = (h * rng.gen::<f64>().sqrt(), rng.gen_range(0.0..6.3));
                let w = rng.gen_range(w_lo..a);
                let p = Vector3::new(r * phi.cos(), r * phi.sin(), G - w);
                if r * r + w * w <= a * a {
                    assert!(n.dot(&p) >= exact - 1e-9, "{} < {exact}", n.dot(&p));
                }
            }
        }
    }

    /// The rows against finite differences of the barriers along the model's
    /// own trajectory p̈ = a + Û: LHS of each condition = rᵢ + εᵢ − nᵢᵀa.
    #[test]
    fn rows_match_finite_differences() {
        let cfg = SafetyConfig {
            floor_altitude_m: Some(30.0),
            ..SafetyConfig::default()
        };
        let vd = Vector3::new(9.0, 3.0, -1.0);
        let inp = OuterSafetyInputs {
            position_ned: Vector3::new(4.0, -3.0, -47.0),
            velocity_ned: Vector3::new(8.0, 1.5, -0.7),
            ref_position_ned: Vector3::new(0.0, 0.0, -50.0),
            ref_velocity_ned: vd,
            ref_acceleration_ned: 0.3 * vd, // along ṗ_d: P⊥ stays constant
            ref_jerk_ned: Vector3::zeros(),
            gravity_m_s2: G,
            uncertainty_ned: Vector3::new(0.4, -0.3, 0.6),
            accel_nominal_ned: Vector3::zeros(),
            bounds: loose(),
        };
        let con = outer_constraints(&cfg, &inp);
        assert_eq!(con.rows, 5);
        for a in [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(2.0, -1.0, 0.5),
            Vector3::new(-3.0, 2.5, -2.0),
        ] {
            let acc = a + inp.uncertainty_ned;
            let h_at = |t: f64| -> [f64; 5] {
                let p = inp.position_ned + inp.velocity_ned * t + acc * (0.5 * t * t);
                let v = inp.velocity_ned + acc * t;
                let pd = inp.ref_position_ned + vd * t + inp.ref_acceleration_ned * (0.5 * t * t);
                let vdt = vd + inp.ref_acceleration_ned * t;
                let b = barriers(&cfg, &p, &v, &pd, &vdt);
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
                let model = con.slack(i, &a) + con.margins[i];
                assert!(
                    (lhs[i] - model).abs() < 1e-4 * (1.0 + model.abs()),
                    "row {i}: {} vs {model}",
                    lhs[i]
                );
            }
        }
        // The paper's margins (Assumption 3.2).
        let p_perp: Matrix3<f64> = cross_track_projection(&vd, 0.1);
        let e_perp = p_perp * (inp.position_ned - inp.ref_position_ned);
        assert!((con.margins[0] - (2.0 * e_perp.norm() * 0.5 + 0.1)).abs() < 1e-12);
        for i in 1..5 {
            assert!((con.margins[i] - 0.35).abs() < 1e-12);
        }
    }

    /// The corridor row in a turn against finite differences of h1 along
    /// the model's trajectory and a reference with acceleration across its
    /// velocity and a jerk (a turn that is itself turning): the moving
    /// projection matches; the held one is off by the terms it leaves out.
    #[test]
    fn moving_projection_matches_finite_differences_in_a_turn() {
        let vd = Vector3::new(12.0, 0.5, -0.4);
        let ad = Vector3::new(-0.3, 1.1, 0.05);
        let jd = Vector3::new(-0.08, 0.02, 0.01);
        let inp = OuterSafetyInputs {
            // 30 m ahead along the track, 2 m across it: the turn rotates
            // the along-track error into the corridor.
            position_ned: Vector3::new(30.0, 2.0, -51.0),
            velocity_ned: Vector3::new(14.0, 1.5, -0.2),
            ref_position_ned: Vector3::new(0.0, 0.0, -50.0),
            ref_velocity_ned: vd,
            ref_acceleration_ned: ad,
            ref_jerk_ned: jd,
            gravity_m_s2: G,
            uncertainty_ned: Vector3::new(0.4, -0.3, 0.6),
            accel_nominal_ned: Vector3::zeros(),
            bounds: loose(),
        };
        let moving = SafetyConfig {
            corridor_projection: CorridorProjection::Moving,
            ..SafetyConfig::default()
        };
        let held = SafetyConfig::default();
        let (con_moving, con_held) = (
            outer_constraints(&moving, &inp),
            outer_constraints(&held, &inp),
        );
        for a in [Vector3::new(0.0, 0.0, 0.0), Vector3::new(-3.0, 2.5, -2.0)] {
            let acc = a + inp.uncertainty_ned;
            let h1_at = |t: f64| -> f64 {
                let p = inp.position_ned + inp.velocity_ned * t + acc * (0.5 * t * t);
                let v = inp.velocity_ned + acc * t;
                let pd =
                    inp.ref_position_ned + vd * t + ad * (0.5 * t * t) + jd * (t * t * t / 6.0);
                let vdt = vd + ad * t + jd * (0.5 * t * t);
                barriers(&moving, &p, &v, &pd, &vdt).corridor_m2
            };
            let tau = 1e-3;
            let (hm, h0, hp) = (h1_at(-tau), h1_at(0.0), h1_at(tau));
            let lhs = (hp - 2.0 * h0 + hm) / (tau * tau)
                + moving.k2p * (hp - hm) / (2.0 * tau)
                + moving.k1p * h0;
            let model = con_moving.slack(CORRIDOR, &a) + con_moving.margins[CORRIDOR];
            assert!(
                (lhs - model).abs() < 1e-4 * (1.0 + model.abs()),
                "{lhs} vs {model}"
            );
            let held_model = con_held.slack(CORRIDOR, &a) + con_held.margins[CORRIDOR];
            assert!((lhs - held_model).abs() > 1.0, "{lhs} vs {held_model}");
        }
        // The same normal and margin: the turn changes what the row asks
        // for, not how a enters it.
        assert_eq!(con_moving.normal[CORRIDOR], con_held.normal[CORRIDOR]);
        assert_eq!(con_moving.margins[CORRIDOR], con_held.margins[CORRIDOR]);
        // On a straight leg (p̈_d along ṗ_d, no jerk) both are the same row.
        let straight = OuterSafetyInputs {
            ref_acceleration_ned: 0.3 * vd,
            ref_jerk_ned: Vector3::zeros(),
            ..inp
        };
        let (m, h) = (
            outer_constraints(&moving, &straight),
            outer_constraints(&held, &straight),
        );
        assert!((m.rhs[CORRIDOR] - h.rhs[CORRIDOR]).abs() < 1e-9 * (1.0 + h.rhs[CORRIDOR].abs()));
    }

    #[test]
    fn eq69_copy_is_the_outer_loops() {
        use crate::control::outer::{OuterLaw, OuterLoop, OuterLoopGains};
        let gains = OuterLoopGains::default();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..200 {
            let mut o = OuterLoop::new(&gains, OuterLaw::Pd, Vector2::zeros(), Vector2::zeros());
            // Plain PD at zero error: u = p̈_d,xy.
            let acc = Vector3::new(
                rng.gen_range(-8.0..8.0),
                rng.gen_range(-8.0..8.0),
                rng.gen_range(-3.0..3.0),
            );
            let yaw = rng.gen_range(-4.0..4.0);
            let z = Vector3::zeros();
            let want = o.update(z, z, z, z, acc, yaw, 450.0, G, 0.02);
            let got = attitude_command_for(
                acc.xy(),
                yaw,
                450.0,
                G,
                acc.z,
                gains.max_tilt_deg.to_radians(),
            );
            assert_eq!(got, want);
        }
    }

    /// Within the tilt bound, eq. 69 does not saturate.
    #[test]
    fn the_tilt_bound_is_where_eq69_saturates() {
        let tilt = 30f64.to_radians();
        let b = AccelerationBounds::from_rotors(
            &[1.0; 4],
            &[0.0; 4],
            &[100.0; 4],
            40.0,
            G,
            0.5,
            tilt,
            1.0,
        );
        assert!((b.max_thrust_accel_m_s2 - THRUST_HEADROOM * 10.0).abs() < 1e-12);
        let h = b.max_horizontal_accel_m_s2;
        assert!((h - tilt.tan() * (G - 0.5)).abs() < 1e-12);
        for k in 0..64 {
            let dir = k as f64 * std::f64::consts::TAU / 64.0;
            let u = 0.999_999 * h * Vector2::new(dir.cos(), dir.sin());
            let att = attitude_command_for(u, 0.3, 450.0, G, 0.5, tilt);
            assert!(att.x.abs() < tilt && att.y.abs() < tilt, "{att} at {dir}");
        }
    }

    #[test]
    fn selection_serde_and_precedence() {
        let parse = |s: &str| toml::from_str::<SafetyConfig>(s);
        assert_eq!(parse("").unwrap().selected_filter(), FilterSelection::Paper);
        for f in FilterSelection::ALL {
            let c = parse(&format!("filter = \"{}\"", f.as_str())).unwrap();
            assert_eq!(c.selected_filter(), f);
            assert!(c.validate().is_ok());
            // Round trip.
            let back: SafetyConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
            assert_eq!(back, c);
        }
        let legacy = parse("enabled = false").unwrap();
        assert_eq!(legacy.selected_filter(), FilterSelection::Off);
        assert!(legacy.validate().is_ok());
        assert!(parse("enabled = false\nfilter = \"off\"")
            .unwrap()
            .validate()
            .is_ok());
        let bad = parse("enabled = false\nfilter = \"outer\"").unwrap();
        let e = bad.validate().unwrap_err();
        assert_eq!(e.field, "filter");
        assert!(e.message.contains("contradicts"), "{e}");
        assert!(parse("filter = \"thrust\"").is_err());
        let mut c = legacy;
        c.select_filter(FilterSelection::Both);
        assert!(c.enabled && c.validate().is_ok());
        assert_eq!(c.selected_filter(), FilterSelection::Both);
        c.select_filter(FilterSelection::Off);
        assert!(!c.enabled);
    }

    /// A campaign variant's `safety_filter` takes a name or the older bool.
    #[test]
    fn campaign_variant_takes_a_name_or_a_bool() {
        use crate::campaign::spec::Variant;
        let v = |s: &str| toml::from_str::<Variant>(&format!("name = \"v\"\n{s}"));
        assert_eq!(
            v("safety_filter = true").unwrap().safety_filter,
            Some(FilterSelection::Paper)
        );
        assert_eq!(
            v("safety_filter = false").unwrap().safety_filter,
            Some(FilterSelection::Off)
        );
        for f in FilterSelection::ALL {
            let got = v(&format!("safety_filter = \"{}\"", f.as_str())).unwrap();
            assert_eq!(got.safety_filter, Some(f));
            let text = toml::to_string(&got).unwrap();
            assert_eq!(toml::from_str::<Variant>(&text).unwrap(), got);
        }
        assert_eq!(v("").unwrap().safety_filter, None);
        let e = v("safety_filter = \"thrust\"").unwrap_err().to_string();
        assert!(e.contains("outer"), "{e}");
        assert!(v("safety_filter = 1").is_err());
    }

    #[test]
    fn non_finite_input_and_no_authority_return_nominal() {
        let cfg = SafetyConfig::default();
        let mut f = OuterSafetyFilter::new(&cfg).unwrap();
        let mut inp = OuterSafetyInputs {
            position_ned: Vector3::new(9.9, 0.0, -50.0),
            velocity_ned: Vector3::new(3.0, 12.0, 0.0),
            ref_position_ned: Vector3::new(0.0, 0.0, -50.0),
            ref_velocity_ned: Vector3::new(0.0, 12.0, 0.0),
            ref_acceleration_ned: Vector3::zeros(),
            ref_jerk_ned: Vector3::zeros(),
            gravity_m_s2: G,
            uncertainty_ned: Vector3::zeros(),
            accel_nominal_ned: Vector3::new(2.0, 0.0, 0.0),
            bounds: AccelerationBounds {
                max_thrust_accel_m_s2: 0.0,
                min_thrust_accel_m_s2: 0.0,
                max_horizontal_accel_m_s2: 5.0,
            },
        };
        let step = f.filter(&inp);
        assert_eq!(step.outcome, OuterFilterOutcome::NoAuthority);
        assert_eq!(step.accel_ned, inp.accel_nominal_ned);
        assert!(step.unmet.corridor && step.shortfall[CORRIDOR] > 0.0);
        inp.uncertainty_ned.x = f64::NAN;
        let step = f.filter(&inp);
        assert_eq!(step.outcome, OuterFilterOutcome::NonFiniteInput);
        assert_eq!(step.accel_ned, inp.accel_nominal_ned);
        assert_eq!(f.solve_count(), 0);
    }

    #[test]
    fn filter_is_send() {
        fn assert_send<T: Send>() {}
        assert_send::<OuterSafetyFilter>();
    }

    /// Climbing at 3.32 m/s on the reference at 50 m: h3's row (k3 = 3,
    /// ε = δ2 + εz,0 = 0.35) allows the lift g − a_z ≤ g + 3 (3.5 − 3.32)
    /// − 0.35 = 10.0 m/s². a_nom asks for 10.5. With a thrust floor of 11
    /// the row is unmeetable (released: a = a_nom saturated to the floor);
    /// with a floor of 9 it is met at lift 10.0.
    fn climbing(floor_m_s2: f64) -> OuterSafetyInputs {
        OuterSafetyInputs {
            position_ned: Vector3::new(0.0, 0.0, -50.0),
            velocity_ned: Vector3::new(0.0, 12.0, -3.32),
            ref_position_ned: Vector3::new(0.0, 0.0, -50.0),
            ref_velocity_ned: Vector3::new(0.0, 12.0, 0.0),
            ref_acceleration_ned: Vector3::zeros(),
            ref_jerk_ned: Vector3::zeros(),
            gravity_m_s2: G,
            uncertainty_ned: Vector3::zeros(),
            accel_nominal_ned: Vector3::new(0.0, 0.0, G - 10.5),
            bounds: AccelerationBounds {
                max_thrust_accel_m_s2: 20.0,
                min_thrust_accel_m_s2: floor_m_s2,
                max_horizontal_accel_m_s2: 5.0,
            },
        }
    }

    /// Without a dwell the row is enforced the first period it is meetable
    /// again; with 0.05 s at 100 Hz it stays released, reported unmet but
    /// not unmeetable, for the four periods after the unmeetable one, and is
    /// enforced on the fifth.
    #[test]
    fn a_released_row_returns_only_after_the_dwell() {
        let lift = |s: &OuterFilterStep| G - s.accel_ned.z;
        for dwell in [None, Some(0.05)] {
            let cfg = SafetyConfig {
                corridor_half_width_m: 500.0,
                release_dwell_s: dwell,
                ..SafetyConfig::default()
            };
            let con = outer_constraints(&cfg, &climbing(9.0));
            assert!((G + con.rhs[CLIMB_RATE] - 10.0).abs() < 1e-9);
            let mut f = OuterSafetyFilter::new(&cfg)
                .unwrap()
                .with_control_period(0.01);
            let first = f.filter(&climbing(11.0));
            assert!(first.unmeetable.climb_rate && first.unmet.climb_rate);
            assert!((lift(&first) - 11.0).abs() < 1e-6, "{first:?}");
            let held_for = if dwell.is_some() { 4 } else { 0 };
            for call in 0..held_for + 2 {
                let step = f.filter(&climbing(9.0));
                assert!(!step.unmeetable.climb_rate, "{call}: exact test");
                if call < held_for {
                    assert!(step.unmet.climb_rate, "{call}: {step:?}");
                    assert!((lift(&step) - 10.5).abs() < 1e-6, "{call}: {step:?}");
                } else {
                    assert!(!step.unmet.any(), "{call}: {step:?}");
                    assert!((lift(&step) - 10.0).abs() < 1e-6, "{call}: {step:?}");
                }
            }
        }
    }
}
