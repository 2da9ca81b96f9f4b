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
//!   solve by intersecting intervals of s. A rotor with u_min = u_max is
//!   pinned and taken out of the QP (a zero-width box has no interior).
//!
//! # Infeasible conditions ([`SafetyConfig::infeasible`])
//! * `"nominal"`: an infeasible QP applies u_nom ([`FilterOutcome::Infeasible`],
//!   paper §3.4 below eq. 65), dropping every condition, including those it
//!   could have kept.
//! * `"relaxed"` (default): an **exact prioritised scheme**, not slack
//!   variables. Every row of (64) bounds the one scalar s = Σ α̂ⱼ uⱼ, so the
//!   best achievable set of s is computed exactly by intervals
//!   ([`relaxed_target`]): the conditions are held in the order
//!   [`RELAX_PRIORITY`] while they fit together within the box, the first
//!   one that does not takes the end of that interval nearest its bound (the
//!   exact minimum of its shortfall), and the QP (65) then projects u_nom onto
//!   that interval of s and the box ([`FilterOutcome::Relaxed`]). A slack QP
//!   (min ‖Δu‖² + ρ‖σ‖²) would do the same only approximately — a finite ρ
//!   leaves slack on rows that can be held and splits a conflict between
//!   rows instead of deciding it — and costs n_b more variables per solve;
//!   the intervals cost O(n_b) and the QP keeps its size and pattern. The
//!   torque equalities come after every condition that can be held: when
//!   they, the bounds and the held conditions exclude each other (clarabel
//!   reports the QP infeasible, the rows being satisfiable by the exact
//!   check), a second QP built once per flight softens them
//!   (min ½‖Δu‖² + ½w‖σ_τ‖², [`TORQUE_SLACK_WEIGHT`]), and
//!   [`FilterStep::equality_conflict`] says so. They come before the
//!   shortfall of a condition that cannot be held: with them, the QP gets the
//!   held interval and a linear push of s toward that condition (`q`, the
//!   only other data update), so s goes as far as the torques allow. Without
//!   that order a condition beyond the rotors' reach sends every rotor to
//!   u_min or u_max, a vertex of the box that gives up the attitude torques:
//!   in the §4.5 updraft (seeds 1 and 3) the vehicle then tumbled (seed 3
//!   now completes; seed 1 is still lost, by the softened equalities of
//!   held vertical conditions, where `"nominal"` completes it). Without
//!   the equalities (the paper's QP) the target is that vertex, computed
//!   directly. Whatever is not held is reported: its shortfall in
//!   [`FilterStep::shortfall`] and [`FilterStep::unmet`].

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
    /// reported). Default true. `enabled = false` is the older spelling of
    /// `filter = "off"`.
    pub enabled: bool,
    /// Which filter(s) run: "paper" (this module, on the rotor thrusts),
    /// "outer" (on the outer loop's acceleration command,
    /// [`crate::control::outer_safety`]), "both" or "off". Unset: "paper",
    /// or "off" with `enabled = false`; `filter` decides when given, and
    /// `enabled = false` with a `filter` other than "off" is an error
    /// ([`SafetyConfig::selected_filter`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub filter: Option<crate::control::outer_safety::FilterSelection>,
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
    /// What the filter does when no u within the rotor bounds meets every
    /// condition (64): `"nominal"` (default) applies u_nom, as the paper
    /// does (§3.4, below eq. 65), so Tables 2–4 and §4.5 reproduce as
    /// published; `"relaxed"` (ours) holds every condition it can, in the
    /// order [`RELAX_PRIORITY`] (vertical barriers before the corridor),
    /// relaxes the torque equalities before any condition it can hold and
    /// minimises the shortfall of the others (with the torques kept: as far
    /// as they allow; module doc, "Infeasible conditions"). Not the default
    /// yet: pushing the thrust toward a corridor row it cannot hold climbs
    /// the vehicle past the climb-rate barrier in S3 with static allocation,
    /// and loses §4.5's seed 1 (docs/validation.md, "The safety filter under
    /// dispersions"). Any other value is refused when the scenario is read.
    /// Each step's shortfalls are reported either way
    /// ([`FilterStep::shortfall`]). Left out of the serialised scenario when
    /// `"nominal"`, so earlier campaigns resume unchanged.
    #[serde(skip_serializing_if = "InfeasiblePolicy::is_nominal")]
    pub infeasible: InfeasiblePolicy,
    /// How many times the outer filter weighs the slack of a rate row (h3,
    /// h4) against a position row's (h1, h2, the floor) when rows each
    /// meetable alone exclude each other
    /// ([`crate::control::outer_safety`], "Relaxation"). Default 1: every
    /// row the same. Ours, not the paper's; at most
    /// [`MAX_RATE_PRIORITY`]. Left out of the serialised scenario at 1.
    #[serde(skip_serializing_if = "is_one")]
    pub rate_priority: f64,
    /// The altitude loop's error limited so eq. 30's surface never asks for
    /// a vertical rate beyond this fraction of `max_climb_rate_m_s` and
    /// `max_descent_rate_m_s` ([`crate::control::controller`],
    /// [`crate::control::governor`]): a reference governor, so that a
    /// vehicle an updraft has carried far from its altitude is brought
    /// back at the rates the barriers allow instead of being asked for
    /// more and held by the filter. Ours, not the paper's (eq. 36 has no
    /// limit); in (0, 1], unset (the default) = off. Left out of the
    /// serialised scenario when unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub altitude_rate_governor: Option<f64>,
    /// The outer filter's vertical disturbance from its own ESO on the
    /// vertical axis (eq. 67 on z, fed the vertical acceleration the
    /// applied thrust gives in eq. 25b) with this bandwidth \[rad/s\],
    /// instead of the inner loop's Û_z = Δ̂ + D̂ (eq. 26b's network and
    /// eq. 35's bounded robust term, which a strong updraft saturates).
    /// Read by the outer filter only ([`crate::control::controller`]).
    /// Ours, not the paper's; in (0, [`MAX_FILTER_ESO_BANDWIDTH`]],
    /// unset (the default) = the inner loop's Û_z. Left out of the
    /// serialised scenario when unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vertical_eso_bandwidth_rad_s: Option<f64>,
    /// The outer filter's horizontal disturbance (Û_x, Û_y of its corridor
    /// row) from its own ESO on x and y (eq. 67, fed the horizontal
    /// command it applied, every control period) with this bandwidth
    /// \[rad/s\], instead of the outer loop's (eq. 67 at
    /// `[controller.outer] eso_bandwidth_rad_s`, 1 rad/s by default), which
    /// lags a gust's onset and end by seconds (docs/validation.md, "The
    /// corridor after a gust"). Read by the outer filter only; eq. 68 keeps
    /// the outer loop's. Ours, not the paper's; in (0,
    /// [`MAX_FILTER_ESO_BANDWIDTH`]], unset (the default) = the outer
    /// loop's. Left out of the serialised scenario when unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub horizontal_eso_bandwidth_rad_s: Option<f64>,
    /// How the outer filter's corridor row treats the path's turning
    /// ([`CorridorProjection`]): `"held"` (the default, P⊥ constant over a
    /// step) or `"moving"` (eq. 61's P⊥(t) differentiated). Ours. Left out
    /// of the serialised scenario at the default.
    #[serde(skip_serializing_if = "CorridorProjection::is_held")]
    pub corridor_projection: CorridorProjection,
    /// How the outer filter's vertical answer reaches the thrust
    /// ([`VerticalCommand`]): `"increment"` (the default) or `"held"`.
    /// Ours. Left out of the serialised scenario at the default.
    #[serde(skip_serializing_if = "VerticalCommand::is_increment")]
    pub vertical_command: VerticalCommand,
    /// How long the outer filter keeps a row released after it was found
    /// unmeetable, even if it turns meetable again \[s\]
    /// ([`crate::control::outer_safety`], "dwell"). Ours; in (0,
    /// [`MAX_RELEASE_DWELL_S`]], unset (the default) = released only while
    /// unmeetable. Left out of the serialised scenario when unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub release_dwell_s: Option<f64>,
    /// The updraft escape's along-track acceleration \[m/s²\]: when the
    /// working rotors windmill while the vehicle climbs, the path is flown
    /// ahead of schedule at this acceleration, which tilts the discs into
    /// the flow ([`crate::control::updraft_escape`]). Ours; in (0,
    /// [`MAX_UPDRAFT_ESCAPE_M_S2`]], unset (the default) = no escape. Works
    /// with any filter selection. Left out of the serialised scenario when
    /// unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub updraft_escape_m_s2: Option<f64>,
    /// The longest advance of one escape \[s\], in (0,
    /// [`MAX_UPDRAFT_ESCAPE_S`]]. Ours; left out of the serialised scenario
    /// at the default, 4 s (about how long §4.5's updraft windmills the
    /// rotors on seed 1).
    #[serde(skip_serializing_if = "is_default_escape_length")]
    pub updraft_escape_max_s: f64,
}

/// The longest [`SafetyConfig::release_dwell_s`] accepted \[s\].
pub const MAX_RELEASE_DWELL_S: f64 = 5.0;
/// The largest [`SafetyConfig::updraft_escape_m_s2`] accepted \[m/s²\]
/// (≈ 27° of tilt, within eq. 69's 30°).
pub const MAX_UPDRAFT_ESCAPE_M_S2: f64 = 5.0;
/// The longest [`SafetyConfig::updraft_escape_max_s`] accepted \[s\].
pub const MAX_UPDRAFT_ESCAPE_S: f64 = 10.0;
/// [`SafetyConfig::updraft_escape_max_s`] when not set \[s\].
pub const DEFAULT_UPDRAFT_ESCAPE_S: f64 = 4.0;

fn is_default_escape_length(s: &f64) -> bool {
    *s == DEFAULT_UPDRAFT_ESCAPE_S
}

/// [`SafetyConfig::corridor_projection`]: the outer filter's corridor row
/// (63a) with eq. 61's cross-track projection P⊥(t) held over the step or
/// differentiated in time ([`crate::control::outer_safety`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CorridorProjection {
    /// Ṗ⊥ = 0: ḣ1 = −2e⊥ᵀė. Exact on straight legs; in a turn it leaves
    /// out how the path's rotation turns along-track error into
    /// cross-track error. The default (the paper's filter does the same).
    #[default]
    Held,
    /// h1 = d_m² − eᵀP⊥(t)e with Ṗ⊥ and P̈⊥ from the reference's
    /// acceleration and jerk: the time-varying barrier's own derivatives.
    Moving,
}

impl CorridorProjection {
    /// The default (serde's `skip_serializing_if`).
    pub fn is_held(&self) -> bool {
        *self == Self::Held
    }
}

/// [`SafetyConfig::vertical_command`]: how the outer filter's a_z is
/// applied ([`crate::control::controller`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VerticalCommand {
    /// The filter's Δa_z (against a_z,nom, eq. 36's altitude row
    /// re-derived with the previous period's Û_z) is added to the F_T eq. 36
    /// commands. The default.
    #[default]
    Increment,
    /// Eq. 36's own a_z (g + B₄₄ F_T, eq. 25b) is moved into the interval
    /// the rows the filter met leave
    /// ([`crate::control::outer_safety::hold_vertical_command`]).
    Held,
}

impl VerticalCommand {
    /// The default (serde's `skip_serializing_if`).
    pub fn is_increment(&self) -> bool {
        *self == Self::Increment
    }
}

/// The largest [`SafetyConfig::vertical_eso_bandwidth_rad_s`] and
/// [`SafetyConfig::horizontal_eso_bandwidth_rad_s`]: eq. 67's
/// Euler step stays well inside its stability region (ω dt ≤ 0.5) at the
/// default 100 Hz; the controller checks ω dt at the scenario's own rate.
pub const MAX_FILTER_ESO_BANDWIDTH: f64 = 50.0;

/// The largest [`SafetyConfig::rate_priority`]: keeps the outer QP's
/// linear cost within six decades (with [`crate::control::outer_safety::SLACK_PENALTY`]).
pub const MAX_RATE_PRIORITY: f64 = 1.0e3;

fn is_one(x: &f64) -> bool {
    *x == 1.0
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            filter: None,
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
            infeasible: InfeasiblePolicy::Nominal,
            rate_priority: 1.0,
            altitude_rate_governor: None,
            vertical_eso_bandwidth_rad_s: None,
            horizontal_eso_bandwidth_rad_s: None,
            corridor_projection: CorridorProjection::Held,
            vertical_command: VerticalCommand::Increment,
            release_dwell_s: None,
            updraft_escape_m_s2: None,
            updraft_escape_max_s: DEFAULT_UPDRAFT_ESCAPE_S,
        }
    }
}

impl SafetyConfig {
    /// Checks every field; the error names the offending one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_filter_selection()?;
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
        if !(self.rate_priority >= 1.0 && self.rate_priority <= MAX_RATE_PRIORITY) {
            return Err(ConfigError::new(
                "rate_priority",
                format!(
                    "must be between 1 and {MAX_RATE_PRIORITY}, got {}",
                    self.rate_priority
                ),
            ));
        }
        if let Some(f) = self.altitude_rate_governor {
            if !(f > 0.0 && f <= 1.0) {
                return Err(ConfigError::new(
                    "altitude_rate_governor",
                    format!("must be in (0, 1] (a fraction of the rate limits), got {f}"),
                ));
            }
        }
        for (field, bandwidth) in [
            (
                "vertical_eso_bandwidth_rad_s",
                self.vertical_eso_bandwidth_rad_s,
            ),
            (
                "horizontal_eso_bandwidth_rad_s",
                self.horizontal_eso_bandwidth_rad_s,
            ),
        ] {
            if let Some(w) = bandwidth {
                positive_up_to(field, w, MAX_FILTER_ESO_BANDWIDTH, "rad/s")?;
            }
        }
        if let Some(t) = self.release_dwell_s {
            positive_up_to("release_dwell_s", t, MAX_RELEASE_DWELL_S, "s")?;
        }
        if let Some(a) = self.updraft_escape_m_s2 {
            positive_up_to("updraft_escape_m_s2", a, MAX_UPDRAFT_ESCAPE_M_S2, "m/s²")?;
        }
        positive_up_to(
            "updraft_escape_max_s",
            self.updraft_escape_max_s,
            MAX_UPDRAFT_ESCAPE_S,
            "s",
        )?;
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

/// `value` in (0, `max`] (NaN refused), else an error on `field` naming
/// the interval in `unit`.
fn positive_up_to(field: &str, value: f64, max: f64, unit: &str) -> Result<(), ConfigError> {
    if value > 0.0 && value <= max {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be in (0, {max}] {unit}, got {value}"),
        ))
    }
}

/// [`SafetyConfig::infeasible`]: what the filter applies when the conditions
/// (64) cannot all be met within the rotor bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InfeasiblePolicy {
    /// Hold what can be held, minimise the shortfall of the rest
    /// ([`relaxed_target`]; [`FilterOutcome::Relaxed`]). Ours.
    Relaxed,
    /// Apply u_nom and drop every condition (paper §3.4;
    /// [`FilterOutcome::Infeasible`]). The default.
    #[default]
    Nominal,
}

impl InfeasiblePolicy {
    /// The paper's policy (serde's `skip_serializing_if`).
    pub fn is_nominal(&self) -> bool {
        *self == Self::Nominal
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
    /// `infeasible = "relaxed"`: not everything could be held, so the
    /// conditions in [`FilterStep::unmet`] (or the torque equalities,
    /// [`FilterStep::equality_conflict`]) were relaxed by the prioritised
    /// scheme of the module doc; every other condition and the bounds hold
    /// at the returned u.
    Relaxed,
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
        matches!(self, Self::Clipped | Self::Solved | Self::Relaxed)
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
    /// Conditions binding at the returned u (only for [`FilterOutcome::Solved`],
    /// binding = dual multiplier larger than the slack, and
    /// [`FilterOutcome::Relaxed`], binding = a held condition with zero slack).
    pub active: BarrierFlags,
    /// Conditions (63) that u_nom violates (all false when disabled or on
    /// non-finite input).
    pub violated_by_nominal: BarrierFlags,
    /// Interior-point iterations spent (0 without a solve).
    pub iterations: u32,
    /// Conditions that no u within the rotor bounds meets, each on its own
    /// (its bound on s = Σ α̂ⱼ uⱼ lies outside the range of s over the box:
    /// more, or less, thrust than the rotors can give along the current
    /// thrust axis). All false when the filter did not need to act.
    pub unmeetable: BarrierFlags,
    /// Conditions the returned u does not meet (shortfall above
    /// [`UNMET_TOLERANCE`]).
    pub unmet: BarrierFlags,
    /// Shortfall max(0, cᵢ s − bᵢ) of each condition (64) at the returned u,
    /// in the row's units (m²/s² for h1, m/s² for the others).
    pub shortfall: [f64; MAX_BARRIERS],
    /// The barrier rows (with `infeasible = "relaxed"`, the ones held) were
    /// jointly satisfiable within the rotor bounds, but not together with the
    /// torque equalities (`preserve_torques`): nominal applied u_nom, relaxed
    /// softened the equalities and missed them.
    pub equality_conflict: bool,
    /// ‖u − u_nom‖₂, the change the filter applied \[N\].
    pub delta_u_norm_n: f64,
}

/// A condition's shortfall above this (in its row's units) counts as unmet:
/// well above the solver's accuracy (≈ 1e-7 N in u, ≈ 1e-9 in a row).
pub const UNMET_TOLERANCE: f64 = 1e-6;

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

/// The order in which `infeasible = "relaxed"` holds the conditions when they
/// cannot all be met ([`relaxed_target`]): the altitude limits first (a
/// broken ceiling or floor is an airspace or terrain violation), then the
/// rate limits (descent before climb: descending too fast is the one that
/// ends on the ground), the corridor last, because model (62) reaches lateral
/// acceleration only through the current tilt, so its row can only trade
/// vertical safety for a fraction of the lateral acceleration it asks for.
pub const RELAX_PRIORITY: [usize; MAX_BARRIERS] =
    [CEILING, FLOOR, DESCENT_RATE, CLIMB_RATE, CORRIDOR];

/// The effective-thrust interval a relaxed step is projected onto, and the
/// conditions it holds ([`relaxed_target`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelaxedTarget {
    /// Lower end of the interval of s = Σ α̂ⱼ uⱼ \[N\].
    pub s_lo: f64,
    /// Upper end \[N\].
    pub s_hi: f64,
    /// Conditions met everywhere in \[s_lo, s_hi\] (the held ones).
    pub held: [bool; MAX_BARRIERS],
    /// The interval the box and the held conditions leave, before step 2
    /// takes the end the first relaxed condition wants \[N\].
    pub held_s_lo: f64,
    /// Its upper end \[N\].
    pub held_s_hi: f64,
    /// Where the first relaxed condition (with cᵢ ≠ 0) wants s: +1 more
    /// thrust, −1 less, 0 when every condition is held.
    pub push: f64,
}

/// The exact prioritised relaxation of (64) over the range \[box_lo, box_hi\]
/// of s within the rotor bounds. Every row is a bound on the one scalar
/// s = Σ α̂ⱼ uⱼ, so the lexicographic problem is solved exactly by intervals:
/// 1. walking [`RELAX_PRIORITY`], a condition is *held* if its bound on s
///    meets the interval left by the box and the conditions held before it
///    (which it then narrows): the lexicographically greatest jointly
///    satisfiable set of conditions;
/// 2. every other condition misses that interval on one side; the first of
///    them in priority order (with cᵢ ≠ 0) takes the end nearest its bound,
///    the exact minimum of its shortfall max(0, cᵢ s − bᵢ); the interval is
///    then a point and the shortfalls of the rest are what they are there.
///
/// With every condition satisfiable together this is their intersection with
/// the box, i.e. the feasible set of the paper's QP (65).
pub fn relaxed_target(con: &SafetyConstraints, box_lo: f64, box_hi: f64) -> RelaxedTarget {
    let (mut lo, mut hi) = (box_lo, box_hi);
    let mut held = [false; MAX_BARRIERS];
    for &i in RELAX_PRIORITY.iter().filter(|&&i| i < con.rows) {
        let (c, b) = (con.thrust_coeff[i], con.rhs[i]);
        if c > 0.0 && b / c >= lo {
            hi = hi.min(b / c);
            held[i] = true;
        } else if c < 0.0 && b / c <= hi {
            lo = lo.max(b / c);
            held[i] = true;
        } else if c == 0.0 && b >= 0.0 {
            held[i] = true;
        }
    }
    let (held_s_lo, held_s_hi) = (lo, hi);
    let first_relaxed = RELAX_PRIORITY
        .iter()
        .find(|&&i| i < con.rows && !held[i] && con.thrust_coeff[i] != 0.0);
    let mut push = 0.0;
    if let Some(&i) = first_relaxed {
        if con.thrust_coeff[i] > 0.0 {
            hi = lo; // wants less thrust than the interval allows
            push = -1.0;
        } else {
            lo = hi;
            push = 1.0;
        }
    }
    RelaxedTarget {
        s_lo: lo,
        s_hi: hi,
        held,
        held_s_lo,
        held_s_hi,
        push,
    }
}

/// Weight of the torque-equality slack in the fallback QP of
/// `infeasible = "relaxed"`: ½‖Δu‖² + ½ w ‖σ_τ‖² with G_τ L̂ Δu = σ_τ (rows
/// scaled to unit norm, so σ_τ is in N like Δu). A torque residual costs 100
/// times a thrust change of the same size: the torques are kept as closely
/// as the bounds and the held conditions allow without reshuffling the
/// rotors out of proportion. Measured on the smoke campaign (issue #15): with
/// w = 10⁶ the fallback steps moved the rotors by ≈ 0.9–1.2 kN (‖Δu‖), with
/// w = 100 by 120–460 N, with the same outcomes and barrier minima.
const TORQUE_SLACK_WEIGHT: f64 = 1e2;

/// A rotor whose bounds are closer than this (relative to 1 + |u_max|) is
/// pinned at u_min and taken out of the QP: a box of zero width has no
/// interior, which an interior-point method handles poorly.
const PINNED_WIDTH: f64 = 1e-12;

/// μ of the push toward a relaxed condition, in units of r_cap (an upper
/// bound of ‖Δu‖ + 1 over the box): see `SafetyFilter::filter`.
const PUSH_GAIN: f64 = 100.0;

/// Largest primal residual of a stalled clarabel iterate that
/// `infeasible = "relaxed"` still applies (see `SafetyFilter::filter`).
const STALL_FEASIBILITY: f64 = 1e-9;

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
    /// `infeasible = "relaxed"` with `preserve_torques`: the same QP with the
    /// torque equalities softened (variables Δu and σ_τ, see
    /// [`TORQUE_SLACK_WEIGHT`]), for the steps where the hard equalities,
    /// the bounds and the held conditions exclude each other.
    soft: Option<DefaultSolver<f64>>,
    /// Values of the soft QP's A: `a_values`, then −1 for each σ_τ column.
    a_soft: Vec<f64>,
    /// q of the hard QP (N long): zero, except for a relaxed step with the
    /// torque equalities, where it pushes s toward the first relaxed
    /// condition (see `SafetyFilter::filter`).
    q_values: Vec<f64>,
    /// Whether `q_values` is nonzero in the solver now.
    q_pushed: bool,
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
            let a = CscMatrix::new(m, n, colptr.clone(), rowval.clone(), a_values.clone());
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
        // The soft-equality QP: columns 0..n as above, then one column per
        // σ_τ,k with −1 in torque row k, so row k reads (G_τ L̂)_k Δu − σ_k = 0.
        let mut a_soft = a_values.clone();
        let soft = if cfg.enabled && neq > 0 && cfg.infeasible == InfeasiblePolicy::Relaxed {
            let mut colptr = colptr;
            let mut rowval = rowval;
            for k in 0..neq {
                rowval.push(k);
                a_soft.push(-1.0);
                colptr.push(n * per_col + k + 1);
            }
            let a = CscMatrix::new(m, n + neq, colptr, rowval, a_soft.clone());
            let diag: Vec<f64> = (0..n + neq)
                .map(|j| if j < n { 1.0 } else { TORQUE_SLACK_WEIGHT })
                .collect();
            let p = CscMatrix::new(
                n + neq,
                n + neq,
                (0..=n + neq).collect(),
                (0..n + neq).collect(),
                diag,
            );
            let q = vec![0.0; n + neq];
            let cones = [
                SupportedConeT::ZeroConeT(neq),
                SupportedConeT::NonnegativeConeT(m - neq),
            ];
            let soft = DefaultSolver::new(&p, &q, &a, &b_values, &cones, qp_settings())
                .map_err(|e| SafetyFilterError::Solver(e.to_string()))?;
            if !soft.is_data_update_allowed() {
                return Err(SafetyFilterError::Solver(
                    "clarabel does not allow data updates".into(),
                ));
            }
            Some(soft)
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
            soft,
            a_soft,
            q_values: vec![0.0; n],
            q_pushed: false,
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
    /// `Clipped`, `Solved` or `Relaxed`, `u_out` is a copy of u_nom.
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
            unmeetable: BarrierFlags::default(),
            unmet: BarrierFlags::default(),
            shortfall: [0.0; MAX_BARRIERS],
            equality_conflict: false,
            delta_u_norm_n: 0.0,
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
        for (i, v) in violated.iter().enumerate().take(nb) {
            if *v {
                step.shortfall[i] = con.thrust_coeff[i] * s_nom - con.rhs[i];
            }
        }
        let in_box = (0..n).all(|j| inp.u_min[j] <= inp.u_nom[j] && inp.u_nom[j] <= inp.u_max[j]);
        if in_box && !violated.iter().any(|&v| v) {
            return step; // Inactive: u_nom returned exactly, no solve.
        }
        // From here on `step` reports u_nom (returned unless a solve or clip
        // succeeds, which overwrites the figures below).
        step.unmet = BarrierFlags::from_array(unmet_flags(&step.shortfall));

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
        // Each condition on its own against the box's range of s.
        let mut unmeetable = [false; MAX_BARRIERS];
        for (i, u) in unmeetable.iter_mut().enumerate().take(nb) {
            let (ci, bi) = (con.thrust_coeff[i], con.rhs[i]);
            *u = if ci > 0.0 {
                bi / ci < s_lo
            } else if ci < 0.0 {
                bi / ci > s_hi
            } else {
                bi < 0.0
            };
        }
        step.unmeetable = BarrierFlags::from_array(unmeetable);
        let (box_lo, box_hi, box_ok) = (s_lo, s_hi, feasible);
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
        let relaxed = cfg.infeasible == InfeasiblePolicy::Relaxed;
        // `infeasible = "relaxed"` and the rows exclude each other within the
        // box: the exact prioritised target on s (a box with u_min > u_max is
        // an input error and stays infeasible).
        let target = (relaxed && box_ok && !(feasible && s_lo <= s_hi))
            .then(|| relaxed_target(&con, box_lo, box_hi));
        if target.is_none() && (!feasible || ((self.precheck || relaxed) && s_lo > s_hi)) {
            step.outcome = FilterOutcome::Infeasible;
            return step;
        }
        // With the torque equalities the relaxed conditions' shortfall comes
        // after the torques: the QP gets the held interval and a push toward
        // the first relaxed condition (below), not the collapsed target,
        // whose end of the box range would be a vertex of the box (every
        // rotor at u_min or u_max) and give up the attitude torques — the
        // §4.5 updraft (seeds 1, 3) then tumbles the vehicle.
        let push = match &target {
            Some(t) if self.neq > 0 => t.push,
            _ => 0.0,
        };
        let interval = target.as_ref().map(|t| {
            if push != 0.0 {
                (t.held_s_lo, t.held_s_hi)
            } else {
                (t.s_lo, t.s_hi)
            }
        });

        if let (Some(t), Some((t_lo, t_hi))) = (&target, interval) {
            // The interval at an end of the box's range of s: every rotor
            // with thrust sits on the bound giving that end and the others
            // keep their clamped command. That is the unique optimum, and its
            // zero-width feasible set would leave an interior-point method
            // no interior.
            let tol = 1e-9 * (1.0 + box_lo.abs().max(box_hi.abs()));
            let top = t_lo >= box_hi - tol;
            if top || t_hi <= box_lo + tol {
                let mut s_out = 0.0;
                for (j, u) in u_out.iter_mut().enumerate() {
                    let (a, lo, hi) = (inp.alpha_hat[j], inp.u_min[j], inp.u_max[j]);
                    *u = if a == 0.0 {
                        inp.u_nom[j].clamp(lo, hi)
                    } else if (a > 0.0) == top {
                        hi
                    } else {
                        lo
                    };
                    s_out += a * *u;
                }
                step.outcome = FilterOutcome::Relaxed;
                step.active = held_active(&con, nb, &t.held, s_out);
                step.record_applied(&con, nb, s_out, inp.u_nom, u_out);
                return step;
            }
        }

        // Bounds violated only: the clamp is the exact optimum if it satisfies
        // (64) — unless torques must be kept, which a clamp would change.
        if !in_box && self.neq == 0 && target.is_none() {
            let mut s_clamped = 0.0;
            for (j, u) in u_out.iter_mut().enumerate() {
                *u = inp.u_nom[j].clamp(inp.u_min[j], inp.u_max[j]);
                s_clamped += inp.alpha_hat[j] * *u;
            }
            if (0..nb).all(|i| con.thrust_coeff[i] * s_clamped <= con.rhs[i]) {
                step.outcome = FilterOutcome::Clipped;
                step.record_applied(&con, nb, s_clamped, inp.u_nom, u_out);
                return step;
            }
            u_out.copy_from_slice(inp.u_nom);
        }

        // QP in Δu = u − u_nom: min ½‖Δu‖² s.t. rows·Δu ≤ bᵢ − cᵢ s_nom, box.
        // A pinned rotor (u_min = u_max, e.g. a failed one commanded to 0) is
        // taken out: its fixed Δu moves into b and its column keeps only its
        // box rows, opened to |Δu_j| ≤ 1 N (slacks of the size of the others:
        // opened to ±r_cap they stalled clarabel at its 1e-13 gap), so
        // Δu_j = 0 is optimal and the clamp below puts it on its pin.
        let pinned =
            |j: usize| inp.u_max[j] - inp.u_min[j] <= PINNED_WIDTH * (1.0 + inp.u_max[j].abs());
        let alpha_norm = (0..n)
            .filter(|&j| !pinned(j))
            .map(|j| inp.alpha_hat[j] * inp.alpha_hat[j])
            .sum::<f64>()
            .sqrt();
        // s_nom plus what the pinned rotors add by moving onto their pins.
        let s_base = s_nom
            + (0..n)
                .filter(|&j| pinned(j))
                .map(|j| inp.alpha_hat[j] * (inp.u_min[j] - inp.u_nom[j]))
                .sum::<f64>();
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
        // Torque rows: (G_τ L̂)_k · Δu = 0, each scaled to unit norm (b = 0
        // unless pinned rotors move the torque).
        for k in 0..neq {
            let norm = (0..n)
                .filter(|&j| !pinned(j))
                .map(|j| (inp.torque_rows[j][k] * inp.alpha_hat[j]).powi(2))
                .sum::<f64>()
                .sqrt();
            let scale = if norm > 0.0 { 1.0 / norm } else { 0.0 };
            let mut pin = 0.0;
            for j in 0..n {
                let e = inp.torque_rows[j][k] * inp.alpha_hat[j];
                self.a_values[j * per_col + k] = if pinned(j) {
                    // With no free rotor in the row, an unscaled residual:
                    // the equality then cannot hold, and says so.
                    pin += if norm > 0.0 { scale * e } else { e } * (inp.u_min[j] - inp.u_nom[j]);
                    0.0
                } else {
                    // Evaluated as before pinning existed (bit for bit).
                    scale * inp.torque_rows[j][k] * inp.alpha_hat[j]
                };
            }
            self.b_values[k] = if pin != 0.0 { -pin } else { 0.0 };
        }
        for i in 0..nb {
            let (scale, rhs) = match &target {
                None => {
                    let ci = con.thrust_coeff[i];
                    let g = ci.abs() * alpha_norm;
                    if g > 0.0 {
                        (
                            ci.signum() / alpha_norm,
                            ((con.rhs[i] - ci * s_base) / g).min(r_cap),
                        )
                    } else {
                        // cᵢ α̂ = 0 on the free rotors: the row is constant,
                        // and the exact check above found it met.
                        (0.0, r_cap)
                    }
                }
                // Relaxed: the first two rows carry the target interval,
                // s ≤ s_hi and −s ≤ −s_lo; the others are left out (their
                // bounds are in the interval already, or relaxed).
                Some(_) if i == 0 => (
                    1.0 / alpha_norm,
                    ((interval.unwrap().1 - s_base) / alpha_norm).min(r_cap),
                ),
                Some(_) if i == 1 => (
                    -1.0 / alpha_norm,
                    ((s_base - interval.unwrap().0) / alpha_norm).min(r_cap),
                ),
                Some(_) => (0.0, r_cap),
            };
            for j in 0..n {
                self.a_values[j * per_col + neq + i] = if pinned(j) {
                    0.0
                } else {
                    scale * inp.alpha_hat[j]
                };
            }
            self.b_values[neq + i] = rhs;
        }
        for j in 0..n {
            let (up, down) = if pinned(j) {
                (1.0, 1.0)
            } else {
                (inp.u_max[j] - inp.u_nom[j], inp.u_nom[j] - inp.u_min[j])
            };
            self.b_values[neq + nb + j] = up;
            self.b_values[neq + nb + n + j] = down;
        }
        // The push: q = −μ·push·α̂/‖α̂‖ on the free rotors, so the hard QP
        // minimises ½‖Δu‖² − μ·push·α̂ᵀΔu/‖α̂‖. With μ = 100 r_cap, far above
        // any ‖Δu‖ the box allows, s goes to the end of what the equalities,
        // the box and the held conditions reach (the least-norm point there:
        // a linear program's exact quadratic regularisation, Mangasarian &
        // Meyer 1979; with μ = 10 r_cap it stopped short of it).
        if push != 0.0 {
            let mu = PUSH_GAIN * r_cap * push / alpha_norm;
            for (j, q) in self.q_values.iter_mut().enumerate() {
                *q = if pinned(j) {
                    0.0
                } else {
                    -mu * inp.alpha_hat[j]
                };
            }
        } else if self.q_pushed {
            self.q_values.iter_mut().for_each(|q| *q = 0.0);
        }
        let q_update = (push != 0.0 || self.q_pushed) && solver.update_q(&self.q_values).is_err();
        self.q_pushed = push != 0.0;
        if q_update
            || solver.update_A(&self.a_values).is_err()
            || solver.update_b(&self.b_values).is_err()
        {
            step.outcome = FilterOutcome::SolverFailed;
            return step;
        }
        solver.solve();
        self.solves += 1;
        step.iterations = solver.solution.iterations;
        let mut sol = &solver.solution;
        let infeasible_status = |st: SolverStatus| {
            matches!(
                st,
                SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
            )
        };
        // Relaxed also takes an iterate clarabel stalled on (insufficient
        // progress, iteration limit) when it is primal feasible: its
        // objective is then a few 1e-4 above the optimum (≈ 0.03 N in u),
        // which beats giving up every condition for u_nom. Nominal keeps
        // today's rule (a stall applies u_nom).
        let usable = |sol: &clarabel::solver::DefaultSolution<f64>| {
            matches!(
                sol.status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            ) || (relaxed
                && matches!(
                    sol.status,
                    SolverStatus::InsufficientProgress | SolverStatus::MaxIterations
                )
                && sol.r_prim <= STALL_FEASIBILITY)
        };
        let mut hard_solved = usable(sol);
        let mut hard_infeasible = infeasible_status(sol.status);
        // Relaxed with the torque equalities, and they exclude every u with
        // the held conditions: the corridor gives way before the torques.
        // Model (62) reaches lateral acceleration only through the attitude
        // the torques hold, so softening them for h1 buys little; the
        // vertical conditions still come first. One more solve, corridor
        // row left out.
        let mut held = target.map_or([true; MAX_BARRIERS], |t| t.held);
        let mut softened = false;
        if !hard_solved && self.soft.is_some() && held[CORRIDOR] {
            held[CORRIDOR] = false;
            if let Some(t) = &target {
                let (mut lo, mut hi) = (box_lo, box_hi);
                for i in (0..nb).filter(|&i| i != CORRIDOR && t.held[i]) {
                    let (c, b) = (con.thrust_coeff[i], con.rhs[i]);
                    if c > 0.0 {
                        hi = hi.min(b / c);
                    } else if c < 0.0 {
                        lo = lo.max(b / c);
                    }
                }
                self.b_values[neq] = ((hi - s_base) / alpha_norm).min(r_cap);
                self.b_values[neq + 1] = ((s_base - lo) / alpha_norm).min(r_cap);
                let push_v = RELAX_PRIORITY
                    .iter()
                    .find(|&&i| i < nb && i != CORRIDOR && !t.held[i] && con.thrust_coeff[i] != 0.0)
                    .map_or(0.0, |&i| -con.thrust_coeff[i].signum());
                let mu = PUSH_GAIN * r_cap * push_v / alpha_norm;
                for (j, q) in self.q_values.iter_mut().enumerate() {
                    *q = if pinned(j) {
                        0.0
                    } else {
                        -mu * inp.alpha_hat[j]
                    };
                }
                self.q_pushed = true;
            } else {
                for j in 0..n {
                    self.a_values[j * per_col + neq + CORRIDOR] = 0.0;
                }
                self.b_values[neq + CORRIDOR] = r_cap;
            }
            if solver.update_q(&self.q_values).is_err()
                || solver.update_A(&self.a_values).is_err()
                || solver.update_b(&self.b_values).is_err()
            {
                step.outcome = FilterOutcome::SolverFailed;
                return step;
            }
            solver.solve();
            self.solves += 1;
            step.iterations += solver.solution.iterations;
            sol = &solver.solution;
            hard_solved = usable(sol);
            hard_infeasible = infeasible_status(sol.status);
        }
        if let (false, Some(soft)) = (hard_solved, self.soft.as_mut()) {
            // Relaxed, and the held rows are satisfiable within the bounds
            // (decided exactly above): what excludes every u is the torque
            // equalities, so they are softened before any condition is. The
            // same when clarabel stalls on the hard QP (a near-conflict of
            // the equalities with the bounds): the soft QP is always
            // feasible, with an interior.
            let k = self.a_values.len();
            self.a_soft[..k].copy_from_slice(&self.a_values);
            if soft.update_A(&self.a_soft).is_err() || soft.update_b(&self.b_values).is_err() {
                step.outcome = FilterOutcome::SolverFailed;
                return step;
            }
            soft.solve();
            self.solves += 1;
            step.iterations += soft.solution.iterations;
            sol = &soft.solution;
            softened = true;
            // After a stall (not an infeasibility) the equalities count as
            // missed only when the returned u misses them by more than 10⁻³
            // of the change it makes.
            let du = sol.x[..n].iter().map(|x| x * x).sum::<f64>().sqrt();
            let sigma = sol.x[n..].iter().fold(0.0_f64, |m, x| m.max(x.abs()));
            step.equality_conflict = hard_infeasible || sigma > 1e-3 * (1.0 + du);
        }
        match sol.status {
            _ if usable(sol) => {
                for (j, u) in u_out.iter_mut().enumerate() {
                    *u = (inp.u_nom[j] + sol.x[j]).clamp(inp.u_min[j], inp.u_max[j]);
                }
                let s_out: f64 = inp.alpha_hat.iter().zip(&*u_out).map(|(a, u)| a * u).sum();
                if target.is_some() {
                    step.active = held_active(&con, nb, &held, s_out);
                } else {
                    let mut active = [false; MAX_BARRIERS];
                    for (i, a) in active.iter_mut().enumerate().take(nb) {
                        *a = sol.z[neq + i] > sol.s[neq + i];
                    }
                    step.active = BarrierFlags::from_array(active);
                }
                step.outcome = if target.is_some() || !held[CORRIDOR] || softened {
                    FilterOutcome::Relaxed
                } else {
                    FilterOutcome::Solved
                };
                step.record_applied(&con, nb, s_out, inp.u_nom, u_out);
            }
            st if infeasible_status(st) => {
                step.outcome = FilterOutcome::Infeasible;
                // The exact pre-check found the rows satisfiable within the
                // box: what excludes every u is the torque equalities.
                step.equality_conflict = neq > 0 && (self.precheck || relaxed);
            }
            _ => step.outcome = FilterOutcome::SolverFailed,
        }
        step
    }
}

impl FilterStep {
    /// Records the shortfalls, the unmet rows and ‖Δu‖ of the returned u
    /// (effective thrust `s_out`).
    fn record_applied(
        &mut self,
        con: &SafetyConstraints,
        nb: usize,
        s_out: f64,
        u_nom: &[f64],
        u_out: &[f64],
    ) {
        self.shortfall = [0.0; MAX_BARRIERS];
        for i in 0..nb {
            self.shortfall[i] = (-con.slack(i, s_out)).max(0.0);
        }
        self.unmet = BarrierFlags::from_array(unmet_flags(&self.shortfall));
        self.delta_u_norm_n = u_out
            .iter()
            .zip(u_nom)
            .map(|(u, n)| (u - n) * (u - n))
            .sum::<f64>()
            .sqrt();
    }
}

/// The held conditions binding at effective thrust `s` (slack within
/// [`UNMET_TOLERANCE`]).
fn held_active(
    con: &SafetyConstraints,
    nb: usize,
    held: &[bool; MAX_BARRIERS],
    s: f64,
) -> BarrierFlags {
    let mut a = [false; MAX_BARRIERS];
    for i in 0..nb {
        a[i] = held[i] && con.slack(i, s) <= UNMET_TOLERANCE;
    }
    BarrierFlags::from_array(a)
}

fn unmet_flags(shortfall: &[f64; MAX_BARRIERS]) -> [bool; MAX_BARRIERS] {
    shortfall.map(|x| x > UNMET_TOLERANCE)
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
            infeasible: InfeasiblePolicy::Nominal,
            ..SafetyConfig::default()
        }
    }

    /// The paper's QP (65), with infeasible rows relaxed instead of dropped.
    fn relaxed_cfg() -> SafetyConfig {
        SafetyConfig {
            infeasible: InfeasiblePolicy::Relaxed,
            ..paper_cfg()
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
        bad(|c| c.rate_priority = 0.5, "rate_priority");
        bad(|c| c.rate_priority = f64::NAN, "rate_priority");
        bad(|c| c.rate_priority = 1.0e4, "rate_priority");
        bad(
            |c| c.altitude_rate_governor = Some(0.0),
            "altitude_rate_governor",
        );
        bad(
            |c| c.altitude_rate_governor = Some(1.5),
            "altitude_rate_governor",
        );
        bad(
            |c| c.vertical_eso_bandwidth_rad_s = Some(0.0),
            "vertical_eso_bandwidth_rad_s",
        );
        bad(
            |c| c.vertical_eso_bandwidth_rad_s = Some(f64::NAN),
            "vertical_eso_bandwidth_rad_s",
        );
        bad(
            |c| c.vertical_eso_bandwidth_rad_s = Some(60.0),
            "vertical_eso_bandwidth_rad_s",
        );
        bad(
            |c| c.horizontal_eso_bandwidth_rad_s = Some(-1.0),
            "horizontal_eso_bandwidth_rad_s",
        );
        bad(
            |c| c.horizontal_eso_bandwidth_rad_s = Some(f64::INFINITY),
            "horizontal_eso_bandwidth_rad_s",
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
        // The outer filter's corridor options: spelled, left out at their
        // defaults (so earlier campaigns resume unchanged), refused otherwise.
        let moving: SafetyConfig = toml::from_str(
            "corridor_projection = \"moving\"\nhorizontal_eso_bandwidth_rad_s = 10.0",
        )
        .unwrap();
        assert_eq!(moving.corridor_projection, CorridorProjection::Moving);
        assert_eq!(moving.horizontal_eso_bandwidth_rad_s, Some(10.0));
        let default_text = toml::to_string(&SafetyConfig::default()).unwrap();
        assert!(
            !default_text.contains("corridor_projection"),
            "{default_text}"
        );
        assert!(!default_text.contains("horizontal_eso"), "{default_text}");
        assert!(toml::from_str::<SafetyConfig>("corridor_projection = \"turning\"").is_err());
        // The release dwell: left out unset, bounded when set.
        assert!(!default_text.contains("release_dwell"), "{default_text}");
        let dwell: SafetyConfig = toml::from_str("release_dwell_s = 0.5").unwrap();
        assert_eq!(dwell.release_dwell_s, Some(0.5));
        assert!(dwell.validate().is_ok());
        for bad in ["0.0", "-1.0", "5.5", "nan"] {
            let cfg: SafetyConfig = toml::from_str(&format!("release_dwell_s = {bad}")).unwrap();
            assert_eq!(
                cfg.validate().unwrap_err().field,
                "release_dwell_s",
                "{bad}"
            );
        }
        // The updraft escape: left out unset (and its length at 4 s),
        // bounded when set; the error names the field.
        assert!(!default_text.contains("updraft_escape"), "{default_text}");
        let escape: SafetyConfig =
            toml::from_str("updraft_escape_m_s2 = 1.8\nupdraft_escape_max_s = 6.0").unwrap();
        assert_eq!(
            (escape.updraft_escape_m_s2, escape.updraft_escape_max_s),
            (Some(1.8), 6.0)
        );
        assert!(escape.validate().is_ok());
        assert_eq!(
            toml::from_str::<SafetyConfig>(&toml::to_string(&escape).unwrap()).unwrap(),
            escape
        );
        for (line, field) in [
            ("updraft_escape_m_s2 = 0.0", "updraft_escape_m_s2"),
            ("updraft_escape_m_s2 = 6.0", "updraft_escape_m_s2"),
            ("updraft_escape_m_s2 = nan", "updraft_escape_m_s2"),
            ("updraft_escape_max_s = -1.0", "updraft_escape_max_s"),
            ("updraft_escape_max_s = 11.0", "updraft_escape_max_s"),
        ] {
            let cfg: SafetyConfig = toml::from_str(line).unwrap();
            assert_eq!(cfg.validate().unwrap_err().field, field, "{line}");
        }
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

    // ---- infeasible = "relaxed" (issue #15 item 3) ----

    /// Shortfall max(0, cᵢ s − bᵢ) of row i.
    fn shortfall_at(con: &SafetyConstraints, i: usize, s: f64) -> f64 {
        (con.thrust_coeff[i] * s - con.rhs[i]).max(0.0)
    }

    /// The relaxed scheme's answer found by enumeration, independently of
    /// [`relaxed_target`]'s walk: over all 2^rows subsets of rows, the held
    /// set is the one satisfiable together within [lo, hi] that is greatest in
    /// priority order (a subset's satisfiable set is an interval whose ends
    /// are among lo, hi and the bᵢ/cᵢ, so testing those points decides it);
    /// then, in priority order, each relaxed row's shortfall is evaluated at
    /// both ends of what is left and the smaller end kept.
    fn oracle_target(
        con: &SafetyConstraints,
        lo: f64,
        hi: f64,
    ) -> (f64, f64, [bool; MAX_BARRIERS]) {
        let rows = con.rows;
        let meets = |i: usize, s: f64| shortfall_at(con, i, s) <= 1e-9 * (1.0 + con.rhs[i].abs());
        let mut cands = vec![lo, hi];
        for i in 0..rows {
            let c = con.thrust_coeff[i];
            if c != 0.0 && con.rhs[i] / c > lo && con.rhs[i] / c < hi {
                cands.push(con.rhs[i] / c);
            }
        }
        let rank = |i: usize| RELAX_PRIORITY.iter().position(|&r| r == i).unwrap();
        let holds = |mask: u32, s: f64| (0..rows).all(|i| mask & (1 << i) == 0 || meets(i, s));
        let mut best = (0u32, 0u32);
        for mask in 0u32..(1 << rows) {
            if !cands.iter().any(|&s| holds(mask, s)) {
                continue;
            }
            let score: u32 = (0..rows)
                .filter(|&i| mask & (1 << i) != 0)
                .map(|i| 1 << (MAX_BARRIERS - 1 - rank(i)))
                .sum();
            if score > best.0 {
                best = (score, mask);
            }
        }
        let mask = best.1;
        let pts: Vec<f64> = cands.iter().copied().filter(|&s| holds(mask, s)).collect();
        let mut a = pts.iter().copied().fold(f64::INFINITY, f64::min);
        let mut b = pts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut held = [false; MAX_BARRIERS];
        for i in 0..rows {
            held[i] = mask & (1 << i) != 0;
        }
        for &i in RELAX_PRIORITY.iter().filter(|&&i| i < rows && !held[i]) {
            let (fa, fb) = (shortfall_at(con, i, a), shortfall_at(con, i, b));
            if fa < fb {
                b = a;
            } else if fb < fa {
                a = b;
            }
        }
        (a, b, held)
    }

    #[test]
    fn relaxed_target_matches_enumeration_of_row_subsets() {
        let mut rng = ChaCha8Rng::seed_from_u64(15);
        let (mut conflicts, mut all_held) = (0, 0);
        for _ in 0..3000 {
            let rows = if rng.gen_bool(0.5) { 4 } else { 5 };
            let (lo, hi) = (rng.gen_range(-1.0..1.0), rng.gen_range(1.5..3.0));
            let mut con = SafetyConstraints {
                thrust_coeff: [0.0; MAX_BARRIERS],
                rhs: [f64::INFINITY; MAX_BARRIERS],
                margins: [0.0; MAX_BARRIERS],
                rows,
            };
            for i in 0..rows {
                if rng.gen_bool(0.08) {
                    con.rhs[i] = rng.gen_range(-1.0..1.0); // c = 0: met or not, whatever s
                } else {
                    let c = rng.gen_range(0.01..3.0) * if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
                    con.thrust_coeff[i] = c;
                    con.rhs[i] = c * rng.gen_range(-2.0..5.0); // bound on s, often outside [lo, hi]
                }
            }
            let t = relaxed_target(&con, lo, hi);
            let (a, b, held) = oracle_target(&con, lo, hi);
            assert_eq!(t.held, held, "{con:?} on [{lo}, {hi}]");
            assert!(
                (t.s_lo - a).abs() < 1e-12 && (t.s_hi - b).abs() < 1e-12,
                "[{}, {}] vs [{a}, {b}] for {con:?} on [{lo}, {hi}]",
                t.s_lo,
                t.s_hi
            );
            assert!(lo <= t.s_lo && t.s_lo <= t.s_hi && t.s_hi <= hi);
            if held[..rows].iter().all(|&h| h) {
                all_held += 1;
            } else if held[..rows].iter().filter(|&&h| !h).count() < rows {
                conflicts += 1;
            }
        }
        assert!(
            conflicts > 500 && all_held > 100,
            "{conflicts} conflicts, {all_held} all held"
        );
    }

    /// The exact projection of u_nom onto box ∩ {s_lo ≤ α̂ᵀu ≤ s_hi} for a few
    /// rotors, by enumerating active sets: each rotor at u_min, at u_max or
    /// free, and the s bound inactive, at s_lo or at s_hi (then the free
    /// rotors move along α̂, stationarity of ½‖Δu‖²). The optimum is one of
    /// these candidates and each feasible candidate is a feasible point, so
    /// the feasible candidate nearest u_nom is the optimum.
    fn project_enumerated(case: &Case, s_lo: f64, s_hi: f64) -> Vec<f64> {
        let n = case.u_nom.len();
        let tol = 1e-9 * (1.0 + s_lo.abs().max(s_hi.abs()));
        let mut best: Option<(f64, Vec<f64>)> = None;
        for code in 0..3usize.pow(n as u32) {
            for bound in 0..3 {
                let mut u = case.u_nom.clone();
                let mut free = Vec::new();
                let mut c = code;
                for j in 0..n {
                    match c % 3 {
                        1 => u[j] = case.u_min[j],
                        2 => u[j] = case.u_max[j],
                        _ => free.push(j),
                    }
                    c /= 3;
                }
                if bound > 0 {
                    let t = if bound == 1 { s_lo } else { s_hi };
                    let aa: f64 = free.iter().map(|&j| case.alpha[j] * case.alpha[j]).sum();
                    if aa > 0.0 {
                        let lam = (t - case.s(&u)) / aa;
                        for &j in &free {
                            u[j] += lam * case.alpha[j];
                        }
                    }
                }
                let s = case.s(&u);
                let ok = (0..n)
                    .all(|j| u[j] >= case.u_min[j] - 1e-9 && u[j] <= case.u_max[j] + 1e-9)
                    && s >= s_lo - tol
                    && s <= s_hi + tol;
                let d: f64 = (0..n).map(|j| (u[j] - case.u_nom[j]).powi(2)).sum();
                if ok && best.as_ref().map_or(true, |(b, _)| d < *b) {
                    best = Some((d, u));
                }
            }
        }
        best.expect("the box and the interval meet").1
    }

    /// Range of s over the box, from its 2ⁿ vertices.
    fn box_range_by_vertices(case: &Case) -> (f64, f64) {
        let n = case.u_nom.len();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in 0..(1usize << n) {
            let u: Vec<f64> = (0..n)
                .map(|j| {
                    if v & (1 << j) != 0 {
                        case.u_max[j]
                    } else {
                        case.u_min[j]
                    }
                })
                .collect();
            lo = lo.min(case.s(&u));
            hi = hi.max(case.s(&u));
        }
        (lo, hi)
    }

    /// Three rotors carrying 450 kg, in states that often ask for the
    /// impossible: near or beyond the ceiling, climbing or sinking fast,
    /// off the corridor, tilted, some rotors failed (α̂ = 0) or pinned at 0.
    fn random_three_rotor_case(rng: &mut ChaCha8Rng) -> Case {
        let mut c = base_case();
        let alt = rng.gen_range(88.0..118.0);
        let chi: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        c.pd = Vector3::new(100.0, 0.0, -alt + rng.gen_range(-4.0..4.0));
        c.vd = Vector3::new(12.0 * chi.cos(), 12.0 * chi.sin(), rng.gen_range(-2.6..2.6));
        c.p = c.pd
            + Vector3::new(
                rng.gen_range(-11.0..11.0),
                rng.gen_range(-11.0..11.0),
                rng.gen_range(-4.0..4.0),
            );
        c.v = c.vd
            + Vector3::new(
                rng.gen_range(-4.0..4.0),
                rng.gen_range(-4.0..4.0),
                rng.gen_range(-6.0..6.0),
            );
        c.ad = Vector3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), 0.0);
        c.euler = Vector3::new(rng.gen_range(-0.5..0.5), rng.gen_range(-0.5..0.5), chi);
        c.unc = Vector3::new(
            rng.gen_range(-3.0..3.0),
            rng.gen_range(-3.0..3.0),
            rng.gen_range(-2.0..2.0),
        );
        c.alpha = (0..3)
            .map(|_| {
                if rng.gen_bool(0.15) {
                    0.0
                } else {
                    rng.gen_range(0.3..1.0)
                }
            })
            .collect();
        c.u_min = (0..3).map(|_| rng.gen_range(0.0..300.0)).collect();
        c.u_max = c
            .u_min
            .iter()
            .map(|lo| lo + rng.gen_range(900.0..2600.0))
            .collect();
        if rng.gen_bool(0.15) {
            let j = rng.gen_range(0..3);
            c.u_min[j] = 0.0;
            c.u_max[j] = 0.0;
        }
        c.u_nom = (0..3)
            .map(|j| rng.gen_range(c.u_min[j] - 100.0..c.u_max[j] + 100.0))
            .collect();
        c
    }

    #[test]
    fn relaxed_qp_holds_every_row_it_can_and_minimises_the_others() {
        let mut rng = ChaCha8Rng::seed_from_u64(1515);
        let (mut relaxed, mut solved, mut partial) = (0, 0, 0);
        for k in 0..1500 {
            let cfg = SafetyConfig {
                floor_altitude_m: if k % 3 == 0 { Some(95.0) } else { None },
                ..relaxed_cfg()
            };
            let case = random_three_rotor_case(&mut rng);
            let mut f = SafetyFilter::new(&cfg, 3).unwrap();
            let mut u = vec![0.0; 3];
            let step = f.filter(&case.inputs(), &mut u);
            let con = constraints(&cfg, &case.inputs());
            let (lo, hi) = box_range_by_vertices(&case);
            let (a, b, held) = oracle_target(&con, lo, hi);
            match step.outcome {
                FilterOutcome::Inactive => continue,
                FilterOutcome::Relaxed => relaxed += 1,
                FilterOutcome::Solved | FilterOutcome::Clipped => solved += 1,
                o => panic!("case {k}: {o:?}, never infeasible when relaxed"),
            }
            // Every row the oracle can hold is held; the others' shortfalls
            // are the oracle's minimum, and are what the step reports.
            let u_ref = project_enumerated(&case, a, b);
            let s_ref = case.s(&u_ref);
            let s_out = case.s(&u);
            for i in 0..con.rows {
                let (got, want) = (shortfall_at(&con, i, s_out), shortfall_at(&con, i, s_ref));
                let scale = 1.0 + con.rhs[i].abs();
                assert!(
                    (got - want).abs() < 1e-7 * scale,
                    "case {k} row {i}: {got} vs {want}"
                );
                assert!(
                    (step.shortfall[i] - got).abs() < 1e-9 * scale,
                    "case {k} row {i}"
                );
                if held[i] {
                    assert!(got < 1e-7 * scale, "case {k}: held row {i} short by {got}");
                }
                assert_eq!(
                    step.unmet.as_array()[i],
                    got > UNMET_TOLERANCE,
                    "case {k} row {i}"
                );
            }
            if !held[..con.rows].iter().all(|&h| h) {
                assert_eq!(step.outcome, FilterOutcome::Relaxed, "case {k}");
                if held[..con.rows].iter().any(|&h| h) {
                    partial += 1;
                }
            }
            // The thrusts are the exact projection onto that interval and the box.
            for j in 0..3 {
                assert!(
                    (u[j] - u_ref[j]).abs() < 1e-5,
                    "case {k} rotor {j}: {} vs {} ({:?})",
                    u[j],
                    u_ref[j],
                    step.outcome
                );
            }
            let dn: f64 = (0..3)
                .map(|j| (u[j] - case.u_nom[j]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!((step.delta_u_norm_n - dn).abs() < 1e-9 * (1.0 + dn));
        }
        assert!(
            relaxed >= 150 && solved >= 100 && partial >= 100,
            "relaxed {relaxed}, solved {solved}, partially held {partial}"
        );
        eprintln!("relaxed {relaxed}, solved {solved}, partially held {partial}");
    }

    /// The exact projection of u_nom onto box ∩ {s_lo ≤ α̂ᵀu ≤ s_hi}: u(λ) =
    /// clamp(u_nom − λ α̂) with λ by bisection (any n).
    fn project_bisection(case: &Case, s_lo: f64, s_hi: f64) -> Vec<f64> {
        let u_of = |lam: f64| -> Vec<f64> {
            (0..case.u_nom.len())
                .map(|j| (case.u_nom[j] - lam * case.alpha[j]).clamp(case.u_min[j], case.u_max[j]))
                .collect()
        };
        let s0 = case.s(&u_of(0.0));
        let target = if s0 > s_hi {
            s_hi
        } else if s0 < s_lo {
            s_lo
        } else {
            return u_of(0.0);
        };
        let (mut a, mut b) = (-1.0, 1.0);
        while case.s(&u_of(b)) > target && b < 1e12 {
            b *= 2.0;
        }
        while case.s(&u_of(a)) < target && a > -1e12 {
            a *= 2.0;
        }
        for _ in 0..300 {
            let mid = 0.5 * (a + b);
            if case.s(&u_of(mid)) > target {
                a = mid;
            } else {
                b = mid;
            }
        }
        u_of(0.5 * (a + b))
    }

    #[test]
    fn relaxed_filter_of_18_rotors_matches_the_exact_projection() {
        let cfg = relaxed_cfg();
        let mut reused = filter_new(&cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(71);
        let (mut relaxed, mut vertex) = (0, 0);
        let mut worst: f64 = 0.0;
        let mut u = vec![0.0; N];
        for k in 0..800 {
            let mut case = random_case(&mut rng);
            if k % 2 == 0 {
                case.v.z = rng.gen_range(-9.0..9.0); // rate rows beyond the rotors' reach
            }
            let step = reused.filter(&case.inputs(), &mut u);
            if step.outcome != FilterOutcome::Relaxed {
                assert!(!step.outcome.failed(), "case {k}: {:?}", step.outcome);
                continue;
            }
            relaxed += 1;
            let con = constraints(&cfg, &case.inputs());
            let (lo, hi) = (case.s(&case.u_min), case.s(&case.u_max)); // α̂ ≥ 0
            let (a, b, held) = oracle_target(&con, lo, hi);
            vertex += usize::from(a == b && (a == lo || a == hi));
            let r = project_bisection(&case, a, b);
            for j in 0..N {
                worst = worst.max((u[j] - r[j]).abs());
            }
            for i in 0..con.rows {
                if held[i] {
                    assert!(con.slack(i, case.s(&u)) > -1e-6, "case {k} row {i}");
                }
            }
        }
        assert!(
            relaxed >= 100 && vertex >= 20,
            "relaxed {relaxed}, at a vertex {vertex}"
        );
        assert!(worst < 1e-5, "vs exact projection: {worst} N");
        eprintln!("relaxed {relaxed} (vertex {vertex}); vs exact {worst:.2e} N");
    }

    #[test]
    fn relaxed_beyond_the_rotors_pushes_them_to_the_limit_and_reports_the_shortfall() {
        // Sinking at 6 m/s with u_max = 300 N: (63d) needs more thrust than
        // the rotors have. Relaxed, every rotor with thrust goes to u_max
        // (the failed rotor 3 keeps its command), and the remaining shortfall
        // is the descent condition written out by hand.
        let case = infeasible_case();
        let cfg = relaxed_cfg();
        let mut f = filter_new(&cfg);
        let mut u = vec![0.0; N];
        let step = f.filter(&case.inputs(), &mut u);
        assert_eq!(step.outcome, FilterOutcome::Relaxed);
        assert!(step.outcome.modified() && !step.outcome.failed());
        assert_eq!(f.solve_count(), 0, "a vertex of the box, no solve");
        for j in 0..N {
            let want = if j == 2 { case.u_nom[2] } else { 300.0 };
            assert_eq!(u[j], want, "rotor {}", j + 1);
        }
        let eps = cfg.vertical_uncertainty_bound_m_s2 + cfg.vertical_margin_m_s2;
        let lhs = -case.accel_z(&u) + cfg.k4 * (cfg.max_descent_rate_m_s - case.v.z);
        assert!(lhs < eps);
        assert!((step.shortfall[DESCENT_RATE] - (eps - lhs)).abs() < 1e-9);
        assert!(step.unmet.descent_rate && step.unmeetable.descent_rate);
        assert!(!step.unmet.ceiling && !step.unmet.climb_rate && !step.unmet.corridor);
        // The paper's rule on the same step: u_nom.
        let step = filter_new(&paper_cfg()).filter(&case.inputs(), &mut u);
        assert_eq!(step.outcome, FilterOutcome::Infeasible);
        assert_eq!(u, case.u_nom);
    }

    #[test]
    fn failed_rotor_bounds_never_make_the_qp_infeasible() {
        // Rotors pinned at u_min = u_max = 0 (some with α̂ still > 0, as
        // before the FDD notices) and rotors with α̂ = 0, in both modes, with
        // and without the torque equalities: whenever the rows are
        // satisfiable within the box (decided here from the box's own range
        // of s) the filter solves, and the answer is the exact projection.
        let plant = crate::plant::Plant::new(
            crate::vehicle::Vehicle::new(crate::vehicle::VehicleParams::default()).unwrap(),
            crate::plant::PlantConfig::default(),
        )
        .unwrap();
        let g = crate::trim::allocation_matrix(&plant);
        let rows: Vec<[f64; 3]> = (0..N).map(|j| [g[(1, j)], g[(2, j)], g[(3, j)]]).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut checked, mut conflicts, mut stalls) = (0, 0, 0);
        for k in 0..400 {
            let mut case = random_case(&mut rng);
            for _ in 0..rng.gen_range(1..4) {
                let j = rng.gen_range(0..N);
                case.u_min[j] = 0.0;
                case.u_max[j] = 0.0;
            }
            let con = constraints(&paper_cfg(), &case.inputs());
            let (mut lo, mut hi) = (case.s(&case.u_min), case.s(&case.u_max));
            for i in 0..con.rows {
                let c = con.thrust_coeff[i];
                if c > 0.0 {
                    hi = hi.min(con.rhs[i] / c);
                } else if c < 0.0 {
                    lo = lo.max(con.rhs[i] / c);
                }
            }
            let satisfiable = lo <= hi;
            let mut relaxed_torque_conflict = false;
            for (torques, policy) in [
                (false, InfeasiblePolicy::Nominal),
                (false, InfeasiblePolicy::Relaxed),
                (true, InfeasiblePolicy::Relaxed),
                (true, InfeasiblePolicy::Nominal),
            ] {
                let cfg = SafetyConfig {
                    preserve_torques: torques,
                    infeasible: policy,
                    ..SafetyConfig::default()
                };
                let mut inputs = case.inputs();
                inputs.torque_rows = &rows;
                let mut u = vec![0.0; N];
                let step = filter_new(&cfg).filter(&inputs, &mut u);
                let o = step.outcome;
                if policy == InfeasiblePolicy::Relaxed {
                    assert!(!o.failed(), "case {k} {cfg:?}: {o:?}");
                }
                if !satisfiable {
                    continue;
                }
                if torques && policy == InfeasiblePolicy::Relaxed {
                    // The equalities softened, or the corridor given way to them.
                    relaxed_torque_conflict = o == FilterOutcome::Relaxed;
                }
                if torques && policy == InfeasiblePolicy::Nominal && o.failed() {
                    // Pinning a rotor that still has thrust moves the torque,
                    // and the others may not be able to give it back within
                    // their bounds: then it is the equalities that exclude
                    // every u (the relaxed filter says so above), not the
                    // pinned bounds, and the paper's rule applies u_nom. Or
                    // clarabel stalls at its 1e-13 tolerances (nominal gives
                    // up there; relaxed takes the feasible iterate).
                    assert!(
                        relaxed_torque_conflict || o == FilterOutcome::SolverFailed,
                        "case {k}: {o:?}"
                    );
                    stalls += usize::from(o == FilterOutcome::SolverFailed);
                    assert_eq!(u, case.u_nom);
                    continue;
                }
                assert!(
                    !matches!(
                        o,
                        FilterOutcome::SolverFailed | FilterOutcome::NonFiniteInput
                    ),
                    "case {k} torques {torques}: {o:?}"
                );
                if !torques {
                    assert!(
                        matches!(
                            o,
                            FilterOutcome::Inactive
                                | FilterOutcome::Clipped
                                | FilterOutcome::Solved
                        ),
                        "case {k} {policy:?}: {o:?}"
                    );
                    if o != FilterOutcome::Inactive {
                        let r = reference_solution(&case, &con);
                        for j in 0..N {
                            assert!(
                                (u[j] - r[j]).abs() < 1e-5,
                                "case {k} rotor {j}: {} vs {}",
                                u[j],
                                r[j]
                            );
                        }
                        checked += 1;
                    }
                } else if o == FilterOutcome::Relaxed {
                    // Only the equalities, or the corridor that ranks below
                    // them, can have been relaxed.
                    let un = step.unmet;
                    assert!(
                        !(un.ceiling || un.climb_rate || un.descent_rate || un.floor),
                        "case {k}: {:?}",
                        step.shortfall
                    );
                    conflicts += usize::from(step.equality_conflict);
                }
                for j in 0..N {
                    if case.u_max[j] == 0.0 && o.modified() {
                        assert_eq!(u[j], 0.0, "case {k}: pinned rotor {j}");
                    }
                }
            }
        }
        assert!(checked >= 100, "{checked}");
        assert!(stalls <= 4, "{stalls} stalls of 400");
        eprintln!("checked {checked}, torque conflicts {conflicts}, nominal stalls {stalls}");
    }

    #[test]
    fn torque_equalities_against_the_bounds_are_softened_not_infeasible() {
        // Climbing at 4.2 m/s, 2 m under the ceiling: (63b) needs
        // p̈_z ≥ 0.35 + 12.6 − 4 = 8.95 m/s² (down), i.e. s ≤ ≈ 480 N, far
        // below hover. u_nom makes a large moment (one half of the rotors at
        // 500 N, the other at 100 N): with u ≥ 0 no u with s ≤ 480 N keeps it,
        // so the hard equalities exclude every u although the ceiling row
        // alone is satisfiable.
        let plant = crate::plant::Plant::new(
            crate::vehicle::Vehicle::new(crate::vehicle::VehicleParams::default()).unwrap(),
            crate::plant::PlantConfig::default(),
        )
        .unwrap();
        let g = crate::trim::allocation_matrix(&plant);
        let rows: Vec<[f64; 3]> = (0..N).map(|j| [g[(1, j)], g[(2, j)], g[(3, j)]]).collect();
        let mut case = ceiling_case();
        case.v.z = -4.2;
        case.u_min = vec![0.0; N];
        case.u_max = vec![600.0; N];
        case.u_nom = (0..N)
            .map(|j| if g[(1, j)] > 0.0 { 500.0 } else { 100.0 })
            .collect();
        let mut inputs = case.inputs();
        inputs.torque_rows = &rows;
        let con = constraints(&SafetyConfig::default(), &inputs);
        let s_max_ceiling = con.rhs[CEILING] / con.thrust_coeff[CEILING];
        assert!(s_max_ceiling > 0.0 && s_max_ceiling < 0.2 * case.s(&case.u_nom));

        let nominal = SafetyConfig {
            infeasible: InfeasiblePolicy::Nominal,
            ..SafetyConfig::default()
        };
        let mut u = vec![0.0; N];
        let step = filter_new(&nominal).filter(&inputs, &mut u);
        assert_eq!(step.outcome, FilterOutcome::Infeasible);
        assert!(step.equality_conflict);
        assert_eq!(u, case.u_nom);

        let cfg = SafetyConfig {
            infeasible: InfeasiblePolicy::Relaxed,
            ..SafetyConfig::default()
        };
        let mut f = filter_new(&cfg);
        let step = f.filter(&inputs, &mut u);
        assert_eq!(step.outcome, FilterOutcome::Relaxed);
        assert!(step.equality_conflict);
        assert_eq!(
            f.solve_count(),
            3,
            "the hard QP, again without the corridor, then the soft one"
        );
        assert!(!step.unmet.any(), "every row held: {:?}", step.shortfall);
        for j in 0..N {
            assert!(u[j] >= -1e-9 && u[j] <= 600.0 + 1e-9);
        }
        assert!(case.s(&u) <= s_max_ceiling + 1e-6);

        // The torque residual, in the filter's unit-norm rows, against the
        // least achievable within the box and s ≤ s_max, found independently
        // by accelerated projected gradient (projection by bisection). The
        // soft QP's optimality bounds its squared residual by that minimum
        // plus ‖Δu‖²/w (w = TORQUE_SLACK_WEIGHT).
        let e: Vec<Vec<f64>> = (0..3)
            .map(|k| {
                let row: Vec<f64> = (0..N).map(|j| rows[j][k] * case.alpha[j]).collect();
                let norm = row.iter().map(|x| x * x).sum::<f64>().sqrt();
                row.iter().map(|x| x / norm).collect()
            })
            .collect();
        let residual2 = |u: &[f64]| -> f64 {
            e.iter()
                .map(|r| {
                    (0..N)
                        .map(|j| r[j] * (u[j] - case.u_nom[j]))
                        .sum::<f64>()
                        .powi(2)
                })
                .sum()
        };
        let s_lo = case.s(&case.u_min);
        let mut x = project_bisection(&case, s_lo, s_max_ceiling);
        let mut y = x.clone();
        let mut t = 1.0_f64;
        for _ in 0..10_000 {
            let mut grad = vec![0.0; N];
            for r in &e {
                let d: f64 = (0..N).map(|j| r[j] * (y[j] - case.u_nom[j])).sum();
                for j in 0..N {
                    grad[j] += 2.0 * d * r[j];
                }
            }
            let mut z = case.clone();
            z.u_nom = (0..N).map(|j| y[j] - grad[j] / 6.0).collect(); // step 1/L, L ≤ 2·3
            let x_new = project_bisection(&z, s_lo, s_max_ceiling);
            let t_new = 0.5 * (1.0 + (1.0 + 4.0 * t * t).sqrt());
            y = (0..N)
                .map(|j| x_new[j] + (t - 1.0) / t_new * (x_new[j] - x[j]))
                .collect();
            x = x_new;
            t = t_new;
        }
        let best = residual2(&x);
        let got = residual2(&u);
        let du2: f64 = (0..N).map(|j| (u[j] - case.u_nom[j]).powi(2)).sum();
        assert!(best > 1.0, "the equalities really conflict: {best}");
        assert!(
            got <= best * (1.0 + 1e-6) + du2 / TORQUE_SLACK_WEIGHT + 1e-6,
            "torque residual² {got} vs least {best} (+{})",
            du2 / TORQUE_SLACK_WEIGHT
        );
        // Dropping the equalities instead (the paper's QP) costs far more torque.
        let mut u_drop = vec![0.0; N];
        filter_new(&relaxed_cfg()).filter(&inputs, &mut u_drop);
        assert!(
            residual2(&u_drop) > 1.2 * got,
            "{} vs {got}",
            residual2(&u_drop)
        );
    }

    #[test]
    fn infeasible_policy_config() {
        assert_eq!(
            SafetyConfig::default().infeasible,
            InfeasiblePolicy::Nominal
        );
        let c: SafetyConfig = toml::from_str("infeasible = \"nominal\"").unwrap();
        assert_eq!(c.infeasible, InfeasiblePolicy::Nominal);
        let c: SafetyConfig = toml::from_str("infeasible = \"relaxed\"").unwrap();
        assert_eq!(c.infeasible, InfeasiblePolicy::Relaxed);
        let e = toml::from_str::<SafetyConfig>("infeasible = \"drop\"").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("relaxed") && msg.contains("nominal"), "{msg}");
        // The default is left out of the serialised scenario.
        let text = toml::to_string(&paper_cfg()).unwrap();
        assert!(!text.contains("infeasible"), "{text}");
        let text = toml::to_string(&relaxed_cfg()).unwrap();
        assert!(text.contains("infeasible = \"relaxed\""), "{text}");
        assert_eq!(
            toml::from_str::<SafetyConfig>(&text).unwrap(),
            relaxed_cfg()
        );
    }

    #[test]
    fn relaxed_with_torques_lowers_the_thrust_only_as_far_as_the_torques_allow() {
        // Climbing at 8 m/s, 2 m under the ceiling: (63b) and (63c) need
        // more downward acceleration than zero thrust gives (a 9 m/s updraft
        // does this in §4.5). The collapsed target would be s = 0, every
        // rotor at u_min = 0 and no torque left; with the equalities the
        // filter keeps G_τ L̂ u = G_τ L̂ u_nom and lowers s to the least that
        // allows. Checked without clarabel by the optimality conditions of
        // the linear program min α̂ᵀu s.t. G_τ L̂ u = τ_nom, 0 ≤ u ≤ u_max:
        // reduced costs r = α̂ − (G_τ L̂)ᵀy vanish on the rotors strictly
        // inside their bounds (y by least squares there, nalgebra SVD), and
        // r ≥ 0 at u_min, r ≤ 0 at u_max.
        let plant = crate::plant::Plant::new(
            crate::vehicle::Vehicle::new(crate::vehicle::VehicleParams::default()).unwrap(),
            crate::plant::PlantConfig::default(),
        )
        .unwrap();
        let g = crate::trim::allocation_matrix(&plant);
        let rows: Vec<[f64; 3]> = (0..N).map(|j| [g[(1, j)], g[(2, j)], g[(3, j)]]).collect();
        let mut case = ceiling_case();
        case.p = case.pd + Vector3::new(0.0, 0.5, 0.0);
        case.v = case.vd;
        case.v.z = -8.0;
        case.u_min = vec![0.0; N];
        case.u_max = vec![595.0; N];
        case.u_nom = (0..N)
            .map(|j| 260.0 + 120.0 * g[(1, j)].signum() + 40.0 * (j as f64).sin())
            .collect();
        let mut inputs = case.inputs();
        inputs.torque_rows = &rows;
        let cfg = SafetyConfig {
            infeasible: InfeasiblePolicy::Relaxed,
            ..SafetyConfig::default()
        };
        let con = constraints(&cfg, &inputs);
        assert!(
            con.rhs[CEILING] < 0.0 && con.rhs[CLIMB_RATE] < 0.0,
            "{con:?}"
        );
        let mut f = filter_new(&cfg);
        let mut u = vec![0.0; N];
        let step = f.filter(&inputs, &mut u);
        assert_eq!(step.outcome, FilterOutcome::Relaxed);
        assert!(!step.equality_conflict);
        assert!(step.unmet.ceiling && step.unmet.climb_rate && !step.unmet.descent_rate);
        let e = |k: usize, j: usize| rows[j][k] * case.alpha[j];
        for k in 0..3 {
            let d: f64 = (0..N).map(|j| e(k, j) * (u[j] - case.u_nom[j])).sum();
            assert!(d.abs() < 1e-6, "torque {k} moved by {d}");
        }
        let s = case.s(&u);
        assert!(s < 0.8 * case.s(&case.u_nom) && s > 1.0, "s = {s}");
        let tol = 1e-6;
        let free: Vec<usize> = (0..N)
            .filter(|&j| u[j] > tol && u[j] < 595.0 - tol && case.alpha[j] > 0.0)
            .collect();
        let et = DMatrix::from_fn(free.len(), 3, |r, k| e(k, free[r]));
        let a = DVector::from_iterator(free.len(), free.iter().map(|&j| case.alpha[j]));
        let y = et.clone().svd(true, true).solve(&a, 1e-12).unwrap();
        let r = |j: usize| case.alpha[j] - (0..3).map(|k| e(k, j) * y[k]).sum::<f64>();
        // Lagrangian dual bound of the LP for this y: s_min ≥ yᵀτ_nom +
        // Σⱼ min(rⱼ u_min,j, rⱼ u_max,j), τ_nom = G_τ L̂ u_nom. The filter's u
        // is feasible (torques kept), so s − bound bounds its suboptimality.
        let tau: Vec<f64> = (0..3)
            .map(|k| (0..N).map(|j| e(k, j) * case.u_nom[j]).sum())
            .collect();
        let bound: f64 = (0..3).map(|k| y[k] * tau[k]).sum::<f64>()
            + (0..N).map(|j| (r(j) * 0.0).min(r(j) * 595.0)).sum::<f64>();
        eprintln!("s = {s}, LP bound {bound}, {} free rotors", free.len());
        assert!(bound <= s + 1e-6);
        assert!(s - bound < 1e-6 * s, "s = {s} vs the LP's least ≥ {bound}");
        // The paper's QP relaxed the same way has no torques to keep: the
        // vertex, every rotor at u_min.
        let step = filter_new(&relaxed_cfg()).filter(&inputs, &mut u);
        assert_eq!(step.outcome, FilterOutcome::Relaxed);
        assert!(u
            .iter()
            .enumerate()
            .all(|(j, &x)| x == 0.0 || case.alpha[j] == 0.0));
    }
}
