//! The updraft escape (`[safety] updraft_escape_m_s2`, ours; not in the
//! paper; docs/validation.md, "What the vehicle could do on seed 1").
//!
//! An updraft through the discs can windmill the rotors: eq. 23 gives the
//! motors no braking current (I ≥ 0), so once every working rotor is
//! without current no thrust command lowers the lift, and the vehicle
//! climbs out of the corridor, through the ceiling and past the climb
//! limit whatever the filters ask. What still sheds that lift is the
//! discs' angle of attack: tilted nose-down into the flow, the air's
//! component through the disc from above (μ tan α in the inflow ratio,
//! J. G. Leishman, *Principles of Helicopter Aerodynamics*, 2nd ed., 2006,
//! §2.14) cancels part of the updraft's from below. The escape asks for
//! that tilt the only way that leaves the corridor alone: it flies the path
//! ahead of its schedule. The reference handed to the loops is the path's
//! horizontal track at t + τ(t) (time scaling of a fixed path, J. M.
//! Hollerbach, "Dynamic scaling of manipulator trajectories", ASME J. Dyn.
//! Sys. Meas. Control 106(1), 1984), with τ̈ = a/|ṗ_d,xy| while the rotors
//! windmill: an along-track acceleration a, for at most
//! `updraft_escape_max_s`. Then τ̈ = −a/(2|ṗ_d,xy|) until τ̇ = 0, and τ
//! returns to 0 critically damped. The altitude stays on schedule, so an
//! advance never asks for a faster climb. The barriers are still scored
//! against the path on schedule.
//!
//! The trigger reads only what the controller measures: at least
//! [`UNPOWERED_SHARE`] of the working rotors (α̂ > 0.5) with a measured
//! current under [`UNPOWERED_CURRENT_A`], while the vehicle climbs faster
//! than [`CLIMB_TRIGGER_M_S`]. It must hold for [`ENTER_S`] to start an
//! advance and fail for [`EXIT_S`] to end it: sensor noise flickers the
//! count of unpowered rotors.

use nalgebra::Vector3;

use crate::control::trajectory::RefSample;

/// A rotor measured below this current is unpowered \[A\]: five σ of the
/// current sensor (0.2 A, docs/design-choices.md §2).
pub const UNPOWERED_CURRENT_A: f64 = 1.0;
/// The share of the working rotors that must be unpowered to trigger.
pub const UNPOWERED_SHARE: f64 = 0.9;
/// A rotor with α̂ above this is working (a failed one has no current either).
pub const WORKING_ALPHA: f64 = 0.5;
/// The climb rate above which the windmilling rotors are lifting the
/// vehicle \[m/s\].
pub const CLIMB_TRIGGER_M_S: f64 = 0.3;
/// How long the trigger must hold to start an advance \[s\].
pub const ENTER_S: f64 = 0.1;
/// How long it must fail to end one \[s\].
pub const EXIT_S: f64 = 0.5;
/// Natural frequency of τ's critically damped return to schedule \[rad/s\].
pub const RETURN_OMEGA_RAD_S: f64 = 0.3;
/// The braking's |τ̈| as a share of the advance's: braking tilts the discs
/// back, nose up, which adds to the flow from below if the updraft lasts.
const BRAKE_SHARE: f64 = 0.5;
/// The return's |τ̈| is at most this share of the advance's.
const RETURN_SHARE: f64 = 0.5;
/// τ and τ̇ below which the return has ended \[s, –\].
const RETURN_DONE: f64 = 1e-3;
/// A path slower than this over the ground \[m/s\] gives no advance: it
/// has no along-track direction to advance in (and τ̈ = a/|ṗ_d,xy| stays
/// bounded).
const MIN_PATH_SPEED_M_S: f64 = 2.0;

/// Whether the rotors windmill and lift the vehicle: at least
/// [`UNPOWERED_SHARE`] of the rotors with α̂ above [`WORKING_ALPHA`] measure
/// less than [`UNPOWERED_CURRENT_A`], and the vehicle climbs faster than
/// [`CLIMB_TRIGGER_M_S`] (`climb_m_s`, up positive).
pub fn windmilling(current_a: &[f64], alpha_hat: &[f64], climb_m_s: f64) -> bool {
    let (mut working, mut unpowered) = (0usize, 0usize);
    for (&i, &a) in current_a.iter().zip(alpha_hat) {
        if a > WORKING_ALPHA {
            working += 1;
            unpowered += usize::from(i < UNPOWERED_CURRENT_A);
        }
    }
    working > 0
        && unpowered as f64 >= UNPOWERED_SHARE * working as f64
        && climb_m_s > CLIMB_TRIGGER_M_S
}

/// Where the escape is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// On schedule (τ = 0).
    Idle,
    /// τ̈ = a/|ṗ_d,xy| since `since_s`.
    Advance { since_s: f64 },
    /// τ̈ = −a/(2|ṗ_d,xy|) until τ̇ = 0.
    Brake,
    /// τ back to 0, critically damped.
    Return,
}

/// One flight's escape: the time shift τ of its reference.
#[derive(Debug, Clone)]
pub struct UpdraftEscape {
    accel_m_s2: f64,
    max_s: f64,
    tau: f64,
    tau_d: f64,
    phase: Phase,
    held_s: f64,
    failed_s: f64,
}

impl UpdraftEscape {
    /// An escape at along-track acceleration `accel_m_s2` for at most
    /// `max_s` per advance (validated by [`crate::control::safety::SafetyConfig`]).
    pub fn new(accel_m_s2: f64, max_s: f64) -> Self {
        Self {
            accel_m_s2,
            max_s,
            tau: 0.0,
            tau_d: 0.0,
            phase: Phase::Idle,
            held_s: 0.0,
            failed_s: 0.0,
        }
    }

    /// τ \[s\] and τ̇ \[–\] after the last period.
    pub fn shift(&self) -> (f64, f64) {
        (self.tau, self.tau_d)
    }

    /// Whether the reference is off schedule or advancing.
    pub fn engaged(&self) -> bool {
        self.phase != Phase::Idle
    }

    /// One control period of `dt` at time `t`, where the path is
    /// `on_schedule`: updates the phase from `windmilling` (see
    /// [`windmilling`]), integrates τ and returns the reference to fly. On
    /// schedule that is `on_schedule` itself; otherwise the horizontal
    /// track and heading of `path` at t + τ with their derivatives by the
    /// chain rule ([`RefSample::time_scaled`]) and the altitude of
    /// `on_schedule`.
    pub fn reference(
        &mut self,
        t: f64,
        dt: f64,
        windmilling: bool,
        on_schedule: &RefSample,
        path: &dyn Fn(f64) -> RefSample,
    ) -> RefSample {
        self.held_s = if windmilling { self.held_s + dt } else { 0.0 };
        self.failed_s = if windmilling { 0.0 } else { self.failed_s + dt };
        // The along-track direction is the path's horizontal velocity; a
        // path without one (hovering, climbing in place) has none to
        // advance along.
        let speed = path(t + self.tau).velocity.xy().norm();
        let can_advance = speed >= MIN_PATH_SPEED_M_S;
        // Durations counted in periods: half a period of slack against the
        // sum of dt's rounding.
        let slack = 0.5 * dt;
        self.phase = match self.phase {
            Phase::Idle | Phase::Return if can_advance && self.held_s + slack >= ENTER_S => {
                Phase::Advance { since_s: t }
            }
            Phase::Advance { since_s }
                if self.failed_s + slack >= EXIT_S || t - since_s + slack >= self.max_s =>
            {
                Phase::Brake
            }
            Phase::Brake if self.tau_d <= 0.0 => Phase::Return,
            Phase::Return if self.tau.abs() < RETURN_DONE && self.tau_d.abs() < RETURN_DONE => {
                Phase::Idle
            }
            p => p,
        };
        let c = self.accel_m_s2 / speed.max(MIN_PATH_SPEED_M_S);
        let w = RETURN_OMEGA_RAD_S;
        let tau_dd = match self.phase {
            Phase::Idle => {
                self.tau = 0.0;
                self.tau_d = 0.0;
                0.0
            }
            Phase::Advance { .. } => c,
            Phase::Brake => -(BRAKE_SHARE * c).min(self.tau_d / dt),
            Phase::Return => (-2.0 * w * self.tau_d - w * w * self.tau)
                .clamp(-RETURN_SHARE * c, RETURN_SHARE * c),
        };
        // Semi-implicit Euler: τ̇ first, then τ with the new τ̇.
        self.tau_d += tau_dd * dt;
        self.tau += self.tau_d * dt;
        if self.phase == Phase::Idle {
            // Bit for bit the flight without an escape.
            return *on_schedule;
        }
        // The horizontal track and the heading at t + τ, by the chain rule;
        // the altitude stays on schedule, so an advance never asks for a
        // faster climb or descent than the path's.
        let p = path(t + self.tau).time_scaled(self.tau_d, tau_dd);
        let horizontal = |v: Vector3<f64>| Vector3::new(v.x, v.y, 0.0);
        let vertical = |v: Vector3<f64>| Vector3::new(0.0, 0.0, v.z);
        RefSample {
            position: horizontal(p.position) + vertical(on_schedule.position),
            velocity: horizontal(p.velocity) + vertical(on_schedule.velocity),
            acceleration: horizontal(p.acceleration) + vertical(on_schedule.acceleration),
            jerk: horizontal(p.jerk) + vertical(on_schedule.jerk),
            ..p
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// A straight path north at `v` m/s, 100 m up.
    fn straight(v: f64) -> impl Fn(f64) -> RefSample {
        move |t| RefSample {
            position: Vector3::new(v * t, 0.0, -100.0),
            velocity: Vector3::new(v, 0.0, 0.0),
            acceleration: Vector3::zeros(),
            jerk: Vector3::zeros(),
            yaw: 0.0,
            yaw_rate: 0.0,
            yaw_acceleration: 0.0,
        }
    }

    #[test]
    fn the_trigger_counts_working_rotors_only() {
        // 10 working rotors, 9 unpowered: 0.9 of them. A failed rotor
        // (α̂ = 0) without current counts for nothing.
        let mut current = vec![0.0; 12];
        current[0] = 40.0;
        let mut alpha = vec![1.0; 12];
        alpha[10] = 0.0;
        alpha[11] = 0.2;
        assert!(windmilling(&current, &alpha, 0.5));
        assert!(
            !windmilling(&current, &alpha, 0.3),
            "climb at the threshold"
        );
        current[1] = 1.0; // 8 of 10: not enough
        assert!(!windmilling(&current, &alpha, 0.5));
        assert!(!windmilling(&[0.0; 3], &[0.0; 3], 5.0), "no working rotor");
    }

    #[test]
    fn an_advance_is_a_bang_bang_move_along_the_path() {
        // Path at 10 m/s, a = 2 m/s² → c = τ̈ = 0.2. The trigger holds for
        // t < 1 s. At dt = 0.01 the advance starts once it has held ENTER_S
        // (its 10th period, k = 9) and brakes once it has failed EXIT_S
        // (50 periods from k = 100: k = 149): 140 periods at τ̈ = c, so
        // τ̇ = 140·0.01·0.2 = 0.28, then 280 braking at τ̈ = −c/2 to τ̇ = 0
        // (k = 149..428). Then τ = dt Σ τ̇ = 0.01 (0.002 Σ₁¹⁴⁰ n + Σ₁²⁸⁰
        // (0.28 − 0.001 m)) = 0.1974 + 0.3906 = 0.588 s (5.88 m along the
        // path; ½cT² + τ̇²/c = 0.196 + 0.392 in continuous time), and it
        // returns to schedule.
        let path = straight(10.0);
        let mut e = UpdraftEscape::new(2.0, 4.0);
        let dt = 0.01;
        let (mut peak_rate, mut peak_tau, mut accel) = (0.0f64, 0.0f64, Vec::new());
        let mut idle_again_at = None;
        for k in 0..6000 {
            let t = k as f64 * dt;
            let r = e.reference(t, dt, t < 1.0, &path(t), &path);
            let (tau, tau_d) = e.shift();
            peak_rate = peak_rate.max(tau_d);
            peak_tau = peak_tau.max(tau);
            accel.push(r.acceleration.x);
            // The reference is the path at t + τ, its speed 10(1 + τ̇).
            assert!((r.position.x - 10.0 * (t + tau)).abs() < 1e-9);
            assert!((r.velocity.x - 10.0 * (1.0 + tau_d)).abs() < 1e-9);
            assert!(
                tau >= -1e-9,
                "the return does not overshoot: τ = {tau} at {t}"
            );
            if k > 200 && !e.engaged() && idle_again_at.is_none() {
                idle_again_at = Some(t);
            }
        }
        assert!((peak_rate - 0.28).abs() < 1e-9, "{peak_rate}");
        assert!((peak_tau - 0.588).abs() < 1e-9, "{peak_tau}");
        // The along-track acceleration asked: a advancing, −a/2 braking.
        assert_eq!(accel[8], 0.0);
        assert!((accel[9] - 2.0).abs() < 1e-12 && (accel[148] - 2.0).abs() < 1e-12);
        assert!((accel[149] + 1.0).abs() < 1e-12 && (accel[428] + 1.0).abs() < 1e-9);
        // The return starts from rest: τ̈ = −ω²τ = −0.09·0.588, ×10 m/s.
        assert!((accel[429] + 0.5292).abs() < 1e-9, "{}", accel[429]);
        assert!(idle_again_at.is_some(), "back on schedule");
        assert_eq!(e.shift(), (0.0, 0.0));
    }

    #[test]
    fn the_altitude_stays_on_schedule_and_a_hover_never_advances() {
        // North at 10 m/s while climbing at 2 m/s: an advance moves the
        // track ahead, never the climb. A hover has no track: no advance.
        let climbing = |t: f64| RefSample {
            position: Vector3::new(10.0 * t, 0.0, -50.0 - 2.0 * t),
            velocity: Vector3::new(10.0, 0.0, -2.0),
            ..straight(10.0)(t)
        };
        let mut e = UpdraftEscape::new(2.0, 4.0);
        let mut last = None;
        for k in 0..200 {
            let t = k as f64 * 0.01;
            let r = e.reference(t, 0.01, true, &climbing(t), &climbing);
            assert_eq!((r.position.z, r.velocity.z), (-50.0 - 2.0 * t, -2.0));
            last = Some((r, t));
        }
        let (r, t) = last.unwrap();
        let (tau, tau_d) = e.shift();
        assert!(tau > 0.1 && (r.position.x - 10.0 * (t + tau)).abs() < 1e-9);
        assert!((r.velocity.x - 10.0 * (1.0 + tau_d)).abs() < 1e-9);
        let hover = |_: f64| RefSample {
            velocity: Vector3::zeros(),
            ..straight(0.0)(0.0)
        };
        let mut e = UpdraftEscape::new(2.0, 4.0);
        for k in 0..500 {
            let r = e.reference(k as f64 * 0.01, 0.01, true, &hover(0.0), &hover);
            assert!(!e.engaged());
            assert_eq!(r, hover(0.0), "on schedule, the reference passed in");
        }
    }

    #[test]
    fn an_advance_lasts_at_most_max_s() {
        // The trigger never fails: the advance (from k = 9) still ends after
        // max_s = 1 s, 100 periods, so τ̇ peaks at 100·0.01·0.2 = 0.2.
        let path = straight(10.0);
        let mut e = UpdraftEscape::new(2.0, 1.0);
        let mut peak_rate = 0.0f64;
        for k in 0..400 {
            let t = k as f64 * 0.01;
            let _ = e.reference(t, 0.01, true, &path(t), &path);
            peak_rate = peak_rate.max(e.shift().1);
        }
        assert!((peak_rate - 0.2).abs() < 1e-9, "{peak_rate}");
    }

    #[test]
    fn the_warped_reference_is_consistent_on_the_paper_loop() {
        // Into a turn of the paper's loop (it turns from 168 s), the returned
        // velocity and acceleration match central differences of the
        // returned position and velocity, within one period's
        // discretisation (the chain rule, including τ̈; a missing ṗτ̈ term
        // would be 12 m/s · 0.17 s⁻¹ ≈ 2 m/s² off). The samples sit inside
        // the advance (167.2 s) and the braking (168.0 and 169.5 s).
        let loop_ = crate::control::trajectory::TrajectorySpec::PaperLoop.build();
        let path = |t: f64| loop_.sample(t);
        let mut e = UpdraftEscape::new(2.0, 4.0);
        let dt = 0.001;
        let refs: Vec<RefSample> = (0..6000)
            .map(|k| {
                let t = 165.0 + k as f64 * dt;
                e.reference(t, dt, t < 167.0, &path(t), &path)
            })
            .collect();
        for k in [500, 1500, 2200, 3000, 4500] {
            let fd_v = (refs[k + 1].position - refs[k - 1].position) / (2.0 * dt);
            let fd_a = (refs[k + 1].velocity - refs[k - 1].velocity) / (2.0 * dt);
            let (v, a) = (refs[k].velocity, refs[k].acceleration);
            assert!((fd_v - v).norm() < 1e-2, "{k}: {fd_v} against {v}");
            assert!((fd_a - a).norm() < 2e-2, "{k}: {fd_a} against {a}");
        }
    }
}
