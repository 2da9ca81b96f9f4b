//! Scoring a flight against the truth: the [`FlightReport`] metrics (paper
//! eqs. 73–75, and the barrier, FDD and safety-filter figures) accumulated
//! period by period from the plant's true state and what the controller
//! reported ([`ControlOutput`]).

use nalgebra::{Vector2, Vector3, Vector4};

use crate::control::cancdo::{wrap_angle, NominalModel};
use crate::control::controller::{ControlOutput, Estimates};
use crate::control::outer_safety::{OuterFilterOutcome, OuterFilterStep};
use crate::control::report::{FlightOutcome, FlightReport};
use crate::control::safety::{self, FilterOutcome, FilterStep};
use crate::control::scenario::Scenario;
use crate::control::trajectory::RefSample;
use crate::faults::FaultEvent;
use crate::plant::{PlantState, StepOutcome};
use crate::rigid_body::{euler_angles, euler_rate_matrix};

/// The true state the metrics use.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Truth {
    pub(crate) position: Vector3<f64>,
    pub(crate) velocity: Vector3<f64>,
    pub(crate) euler: Vector3<f64>,
    /// ẋ = [Euler rates, ż].
    pub(crate) x_dot: Vector4<f64>,
}

impl Truth {
    pub(crate) fn of(state: &PlantState) -> Self {
        let euler = euler_angles(&state.body.attitude);
        let rates = euler_rate_matrix(euler.x, euler.y) * state.body.body_rates_b;
        let velocity = state.velocity_ned();
        Self {
            position: state.body.position_ned,
            velocity,
            euler,
            x_dot: Vector4::new(rates.x, rates.y, rates.z, velocity.z),
        }
    }
}

/// One scored period, for the time series.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Scored<'a> {
    pub(crate) truth: Truth,
    /// α per rotor, the faults' truth \[–\].
    pub(crate) alpha_true: &'a [f64],
    /// Û made at the start of the interval just flown, and the true U over it (eq. 74).
    pub(crate) inner_uncertainty: [Vector4<f64>; 2],
    /// Likewise Û_h and U_h.
    pub(crate) outer_uncertainty: [Vector2<f64>; 2],
    /// h1…h4 at the true state (eq. 60).
    pub(crate) barriers: [f64; 4],
}

/// What the previous period left for scoring this one.
#[derive(Debug, Clone, Copy)]
struct Previous {
    truth: Truth,
    v_applied: Vector4<f64>,
    estimates: Option<Estimates>,
}

/// Running sums for the FlightReport.
#[derive(Debug, Clone)]
pub(crate) struct Scorer<'a> {
    scenario: &'a Scenario,
    /// F and B of the nominal model, for the true U (eq. 74).
    model: NominalModel,
    alpha_true: Vec<f64>,
    prev: Option<Previous>,
    time: f64,
    abs_err: Vector3<f64>,
    sq_err_pos: f64,
    sq_ref_pos: f64,
    sq_err_att: f64,
    sq_ref_att: f64,
    u_err: f64,
    u_norm: f64,
    uh_err: f64,
    uh_norm: f64,
    effort: f64,
    fdd_abs: f64,
    fdd_samples: f64,
    h_min: [f64; 4],
    h_viol: [f64; 4],
    max_cross: f64,
    qp_solves: u64,
    qp_infeasible: u64,
    /// Per barrier h1…h4: periods the filter acted for it, it was unmeetable, it was unmet.
    h_filter: [u64; 4],
    h_infeasible: [u64; 4],
    h_unmet: [u64; 4],
    h_max_slack: [f64; 4],
    qp_equality_infeasible: u64,
    filter_active: f64,
    max_delta_u: f64,
    faults: Vec<(usize, f64, Option<f64>)>,
    onsets: Vec<f64>,
    false_alarm: f64,
}

impl<'a> Scorer<'a> {
    /// A scorer for a flight of `sc` with `rotors` rotors; `model` is the
    /// nominal model the true uncertainty is defined against (eq. 74).
    pub(crate) fn new(sc: &'a Scenario, model: NominalModel, rotors: usize) -> Self {
        let mut faults: Vec<(usize, f64, Option<f64>)> = sc
            .environment
            .faults
            .events
            .iter()
            .filter(|e| !matches!(e, FaultEvent::Stuck { .. }) && e.start_s() < sc.duration_s)
            .map(|e| (e.rotor(), e.start_s(), None))
            .collect();
        faults.sort_by(|a, b| a.1.total_cmp(&b.1));
        let onsets = faults.iter().map(|f| f.1).collect();
        Self {
            scenario: sc,
            model,
            alpha_true: vec![1.0; rotors],
            prev: None,
            time: 0.0,
            abs_err: Vector3::zeros(),
            sq_err_pos: 0.0,
            sq_ref_pos: 0.0,
            sq_err_att: 0.0,
            sq_ref_att: 0.0,
            u_err: 0.0,
            u_norm: 0.0,
            uh_err: 0.0,
            uh_norm: 0.0,
            effort: 0.0,
            fdd_abs: 0.0,
            fdd_samples: 0.0,
            h_min: [f64::INFINITY; 4],
            h_viol: [0.0; 4],
            max_cross: 0.0,
            qp_solves: 0,
            qp_infeasible: 0,
            h_filter: [0; 4],
            h_infeasible: [0; 4],
            h_unmet: [0; 4],
            h_max_slack: [0.0; 4],
            qp_equality_infeasible: 0,
            filter_active: 0.0,
            max_delta_u: 0.0,
            faults,
            onsets,
            false_alarm: 0.0,
        }
    }

    /// Scores the period that starts at `t` (length `dt`) with the plant in
    /// `state`, the reference `r` and the controller's `out` for the period.
    pub(crate) fn score(
        &mut self,
        t: f64,
        dt: f64,
        state: &PlantState,
        r: &RefSample,
        out: &ControlOutput<'_>,
    ) -> Scored<'_> {
        if let Some(step) = out.safety_filter {
            self.count_filter(&step, dt);
        }
        if let Some(step) = out.outer_filter {
            self.count_outer_filter(&step, out.safety_filter.as_ref(), dt);
        }
        self.scenario
            .environment
            .faults
            .alphas_into(t, &mut self.alpha_true);
        let truth = Truth::of(state);
        // U over the interval just flown, scored against the Û made at its start.
        let (u_true, uh_true, u_hat_prev, d_h_prev) =
            match self.prev.and_then(|p| p.estimates.map(|e| (p, e))) {
                Some((p, e)) => {
                    let (u, uh) = self.uncertainty(&p, &e, &truth, dt);
                    (u, uh, e.inner, e.outer)
                }
                None => (
                    Vector4::zeros(),
                    Vector2::zeros(),
                    Vector4::zeros(),
                    Vector2::zeros(),
                ),
            };
        let b = safety::barriers(
            &self.scenario.safety,
            &truth.position,
            &truth.velocity,
            &r.position,
            &r.velocity,
        );
        let h = [
            b.corridor_m2,
            b.ceiling_m,
            b.climb_rate_m_s,
            b.descent_rate_m_s,
        ];
        self.sample(t, &truth, r, &out.attitude_reference_rad, &h, out, dt);
        self.prev = Some(Previous {
            truth,
            v_applied: out.virtual_applied,
            estimates: out.estimates,
        });
        Scored {
            truth,
            alpha_true: &self.alpha_true,
            inner_uncertainty: [u_hat_prev, u_true],
            outer_uncertainty: [d_h_prev, uh_true],
            barriers: h,
        }
    }

    /// The acceleration-level filter (outer_safety.rs) counts into the same
    /// per-barrier columns (schema.rs): with `filter = "both"` a period counts
    /// once per barrier and once in `filter_active_s` when either filter
    /// acted for it, its QP in `qp_solves`, a nominal it had to return in
    /// `qp_infeasible`, and its change as the thrust vector's, m‖Δa‖ \[N\]
    /// beyond what the saturations would have done, in `max_filter_delta_u_n`.
    fn count_outer_filter(&mut self, step: &OuterFilterStep, paper: Option<&FilterStep>, dt: f64) {
        if step.outcome == OuterFilterOutcome::Inactive {
            return;
        }
        let paper_acted = paper.is_some_and(|p| {
            !matches!(p.outcome, FilterOutcome::Disabled | FilterOutcome::Inactive)
        });
        if !paper_acted {
            self.filter_active += dt;
        }
        let none = Default::default();
        let rows = [
            (
                step.violated_by_nominal,
                paper.map_or(none, |p| p.violated_by_nominal),
                &mut self.h_filter,
            ),
            (
                step.unmeetable,
                paper.map_or(none, |p| p.unmeetable),
                &mut self.h_infeasible,
            ),
            (
                step.unmet,
                paper.map_or(none, |p| p.unmet),
                &mut self.h_unmet,
            ),
        ];
        for (flags, counted, counts) in rows {
            for ((c, f), already) in counts
                .iter_mut()
                .zip(flags.as_array())
                .zip(counted.as_array())
            {
                *c += u64::from(f && !already);
            }
        }
        for (m, s) in self.h_max_slack.iter_mut().zip(step.shortfall) {
            *m = m.max(s);
        }
        self.max_delta_u = self
            .max_delta_u
            .max(self.model.mass_kg * step.change_beyond_saturation_m_s2);
        match step.outcome {
            OuterFilterOutcome::Inactive | OuterFilterOutcome::Held => {}
            OuterFilterOutcome::Solved | OuterFilterOutcome::Relaxed => self.qp_solves += 1,
            OuterFilterOutcome::NoAuthority
            | OuterFilterOutcome::SolverFailed
            | OuterFilterOutcome::NonFiniteInput => self.qp_infeasible += 1,
        }
    }

    fn count_filter(&mut self, step: &FilterStep, dt: f64) {
        match step.outcome {
            FilterOutcome::Disabled | FilterOutcome::Inactive => {}
            _ => self.filter_active += dt,
        }
        let rows = [
            (step.violated_by_nominal, &mut self.h_filter),
            (step.unmeetable, &mut self.h_infeasible),
            (step.unmet, &mut self.h_unmet),
        ];
        for (flags, counts) in rows {
            for (c, f) in counts.iter_mut().zip(flags.as_array()) {
                *c += u64::from(f);
            }
        }
        for (m, s) in self.h_max_slack.iter_mut().zip(step.shortfall) {
            if s > safety::UNMET_TOLERANCE {
                *m = m.max(s);
            }
        }
        self.qp_equality_infeasible += u64::from(step.equality_conflict);
        self.max_delta_u = self.max_delta_u.max(step.delta_u_norm_n);
        match step.outcome {
            FilterOutcome::Disabled | FilterOutcome::Inactive | FilterOutcome::Clipped => {}
            // A relaxed QP is posed and solved like any other (what it could
            // not hold is counted per barrier in h_unmet); only u_nom applied
            // counts as infeasible.
            FilterOutcome::Solved | FilterOutcome::Relaxed => self.qp_solves += 1,
            FilterOutcome::Infeasible | FilterOutcome::SolverFailed => {
                self.qp_solves += 1;
                self.qp_infeasible += 1;
            }
            FilterOutcome::NonFiniteInput => self.qp_infeasible += 1,
        }
    }

    /// Eq. 74 over the interval just flown: the true U from the true ẍ (finite
    /// difference of the true ẋ), F and B of the nominal model and the applied v,
    /// against the estimate Û made at its start; likewise the horizontal U_h = p̈ − u_xy.
    fn uncertainty(
        &mut self,
        p: &Previous,
        e: &Estimates,
        now: &Truth,
        dt: f64,
    ) -> (Vector4<f64>, Vector2<f64>) {
        let model = &self.model;
        let x_ddot = (now.x_dot - p.truth.x_dot) / dt;
        let b = model.b(p.truth.euler.x, p.truth.euler.y);
        let u_true = x_ddot - model.f(&p.truth.x_dot) - b * p.v_applied;
        self.u_err += (e.inner - u_true).norm() * dt;
        self.u_norm += u_true.norm() * dt;
        let a_h = (now.velocity - p.truth.velocity).xy() / dt;
        let uh_true = a_h - e.horizontal_command;
        self.uh_err += (e.outer - uh_true).norm() * dt;
        self.uh_norm += uh_true.norm() * dt;
        (u_true, uh_true)
    }

    #[allow(clippy::too_many_arguments)]
    fn sample(
        &mut self,
        t: f64,
        truth: &Truth,
        r: &RefSample,
        att_ref: &Vector3<f64>,
        h: &[f64; 4],
        out: &ControlOutput<'_>,
        dt: f64,
    ) {
        let (u, alpha_hat, alpha_true) = (out.thrust_n, out.alpha_hat, &self.alpha_true);
        self.time += dt;
        let e = truth.position - r.position;
        self.abs_err += e.abs() * dt;
        self.sq_err_pos += e.norm_squared() * dt;
        self.sq_ref_pos += r.position.norm_squared() * dt;
        let e_att = Vector3::new(
            truth.euler.x - att_ref.x,
            truth.euler.y - att_ref.y,
            wrap_angle(truth.euler.z - att_ref.z),
        );
        self.sq_err_att += e_att.norm_squared() * dt;
        self.sq_ref_att += att_ref.norm_squared() * dt;
        self.effort += u.iter().map(|x| x * x).sum::<f64>() * dt;
        for j in 0..u.len() {
            self.fdd_abs += (alpha_hat[j] - alpha_true[j]).abs();
            self.fdd_samples += 1.0;
        }
        for (rotor, onset, detected) in self.faults.iter_mut() {
            if detected.is_none()
                && t >= *onset
                && (alpha_hat[*rotor - 1] - alpha_true[*rotor - 1]).abs() < 0.2
            {
                *detected = Some(t - *onset);
            }
        }
        let near_fault = self.onsets.iter().any(|&o| t >= o && t < o + 2.0);
        if !near_fault && (0..u.len()).any(|j| alpha_true[j] == 1.0 && alpha_hat[j] < 0.8) {
            self.false_alarm += dt;
        }
        for i in 0..4 {
            self.h_min[i] = self.h_min[i].min(h[i]);
            if h[i] < 0.0 {
                self.h_viol[i] += dt;
            }
        }
        // ‖e⊥‖ = √(d_m² − h1).
        let d_m = self.scenario.safety.corridor_half_width_m;
        self.max_cross = self.max_cross.max((d_m * d_m - h[0]).max(0.0).sqrt());
    }

    /// The report of a flight that ended at `sim_time` with `outcome`.
    pub(crate) fn finish(self, sim_time: f64, outcome: &StepOutcome) -> FlightReport {
        let t = self.time.max(1e-12);
        let (outcome, outcome_detail) = match outcome {
            StepOutcome::Flying => (FlightOutcome::Completed, String::new()),
            StepOutcome::Diverged { what } => {
                (FlightOutcome::Diverged, format!("{what} not finite"))
            }
            StepOutcome::GroundImpact { vertical_speed_m_s } => (
                FlightOutcome::Crashed,
                format!("ground impact at {vertical_speed_m_s:.2} m/s"),
            ),
            StepOutcome::LeftEnvelope { what, value } => {
                (FlightOutcome::LeftEnvelope, format!("{what} {value:.3}"))
            }
        };
        let ratio_pct = |num: f64, den: f64| if den > 0.0 { 100.0 * num / den } else { 0.0 };
        let mut undetected = 0;
        let mut worst: Option<f64> = None;
        for (_, onset, detected) in &self.faults {
            let d = match detected {
                Some(d) => *d,
                None => {
                    undetected += 1;
                    (sim_time - onset).max(0.0)
                }
            };
            worst = Some(worst.map_or(d, |w: f64| w.max(d)));
        }
        FlightReport {
            mae_x_m: self.abs_err.x / t,
            mae_y_m: self.abs_err.y / t,
            mae_z_m: self.abs_err.z / t,
            rmse_pos_m: (self.sq_err_pos / t).sqrt(),
            rrmse_att_pct: ratio_pct(self.sq_err_att.sqrt(), self.sq_ref_att.sqrt()),
            rrmse_pos_pct: ratio_pct(self.sq_err_pos.sqrt(), self.sq_ref_pos.sqrt()),
            nmauee_inner_pct: ratio_pct(self.u_err, self.u_norm),
            nmauee_outer_pct: ratio_pct(self.uh_err, self.uh_norm),
            control_effort_n: (self.effort / t).sqrt(),
            fdd_mae: if self.fdd_samples > 0.0 {
                self.fdd_abs / self.fdd_samples
            } else {
                0.0
            },
            fdd_detect_s: worst,
            fdd_undetected: undetected,
            fdd_false_alarm_s: self.false_alarm,
            h1_min: self.h_min[0],
            h2_min: self.h_min[1],
            h3_min: self.h_min[2],
            h4_min: self.h_min[3],
            h1_violation_s: self.h_viol[0],
            h2_violation_s: self.h_viol[1],
            h3_violation_s: self.h_viol[2],
            h4_violation_s: self.h_viol[3],
            max_cross_track_m: self.max_cross,
            qp_solves: self.qp_solves,
            qp_infeasible: self.qp_infeasible,
            h1_filter_steps: self.h_filter[0],
            h2_filter_steps: self.h_filter[1],
            h3_filter_steps: self.h_filter[2],
            h4_filter_steps: self.h_filter[3],
            h1_infeasible_steps: self.h_infeasible[0],
            h2_infeasible_steps: self.h_infeasible[1],
            h3_infeasible_steps: self.h_infeasible[2],
            h4_infeasible_steps: self.h_infeasible[3],
            h1_unmet_steps: self.h_unmet[0],
            h2_unmet_steps: self.h_unmet[1],
            h3_unmet_steps: self.h_unmet[2],
            h4_unmet_steps: self.h_unmet[3],
            h1_max_slack: self.h_max_slack[0],
            h2_max_slack: self.h_max_slack[1],
            h3_max_slack: self.h_max_slack[2],
            h4_max_slack: self.h_max_slack[3],
            qp_equality_infeasible: self.qp_equality_infeasible,
            filter_active_s: self.filter_active,
            max_filter_delta_u_n: self.max_delta_u,
            outcome,
            outcome_detail,
            sim_time_s: sim_time,
        }
    }
}
