//! Workloads for `gauntlet bench`: small, deterministic cases of the hot
//! parts (the FDD update, the safety filter, a campaign's sampling plan),
//! built here so a bench times exactly what the engine runs. Building a case
//! is pure; timing it is the caller's business.
//!
//! ```
//! use gauntlet_engine::bench_cases;
//!
//! let mut fdd = bench_cases::fdd_18_rotors(true);
//! for k in 0..100 {
//!     fdd.step(k); // time this loop
//! }
//! assert!(fdd.alpha_hat().iter().all(|a| (0.0..=1.0).contains(a)));
//!
//! let mut safety = bench_cases::safety_filter(true);
//! for k in 0..10 {
//!     assert_eq!(safety.step(k), gauntlet_engine::control::safety::FilterOutcome::Solved);
//! }
//! ```

use nalgebra::{DMatrix, Vector3, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::campaign::sampling::{SamplingMethod, SamplingPlan};
use crate::control::fdd::{AttitudeRows, Fdd, FddConfig, FddInputs};
use crate::control::safety::{FilterOutcome, FilterStep, SafetyConfig, SafetyFilter, SafetyInputs};
use crate::vehicle::MotorParams;

/// Rotors of the cases (the paper's vehicle).
pub const ROTORS: usize = 18;

/// Distinct measurement samples a case cycles through.
pub const SAMPLES: usize = 64;

/// The FDD of an 18-rotor vehicle at hover with its inputs: noisy speeds and
/// currents ([`SAMPLES`] of them, cycled) and, if asked, the four attitude
/// rows of eq. 52 (which make the RLS information matrix dense).
#[derive(Debug, Clone)]
pub struct FddCase {
    fdd: Fdd,
    regressor: DMatrix<f64>,
    speeds: Vec<Vec<f64>>,
    currents: Vec<Vec<f64>>,
    with_attitude_rows: bool,
}

/// A fresh [`FddCase`]: default tuning, the default motor, hover speeds
/// 203 rad/s (σ 0.5 rad/s) and currents 62 A (σ 0.2 A) from a fixed seed.
/// Without attitude rows the information matrix stays diagonal (the cheap
/// path); with them it is dense, as in flight.
pub fn fdd_18_rotors(with_attitude_rows: bool) -> FddCase {
    let n = ROTORS;
    let p = MotorParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let drag = 3.336e-4; // N m s², docs/design-choices.md §2
    let fdd = Fdd::new(&FddConfig::default(), &p, n, drag, &vec![203.0; n])
        .expect("the default FDD tuning is valid");
    let mut draw = |mean: f64, sigma: f64| -> Vec<Vec<f64>> {
        (0..SAMPLES)
            .map(|_| {
                (0..n)
                    .map(|_| mean + sigma * rng.sample::<f64, _>(StandardNormal))
                    .collect()
            })
            .collect()
    };
    let speeds = draw(203.0, 0.5);
    let currents = draw(62.0, 0.2);
    FddCase {
        fdd,
        regressor: attitude_regressor(n),
        speeds,
        currents,
        with_attitude_rows,
    }
}

impl FddCase {
    /// One FDD update (10 ms sample) with input sample `k % SAMPLES`.
    pub fn step(&mut self, k: usize) {
        let k = k % SAMPLES;
        let att = AttitudeRows {
            regressor: &self.regressor,
            target: Vector4::new(0.0, 0.0, 0.0, -9.8),
        };
        self.fdd.update(&FddInputs {
            dt_s: 0.01,
            rotor_speed_rad_s: &self.speeds[k],
            current_a: &self.currents[k],
            attitude_rows: self.with_attitude_rows.then_some(att),
        });
    }

    /// α̂ after the steps so far (feed it to `std::hint::black_box`).
    pub fn alpha_hat(&self) -> &[f64] {
        self.fdd.alpha_hat()
    }
}

/// Attitude rows of magnitude ~1 (roll, pitch from the rotor azimuths, yaw
/// from the spin directions, altitude −f/m); the FDD's tests use them too.
pub(crate) fn attitude_regressor(n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(4, n, |i, j| {
        let beta = std::f64::consts::TAU * j as f64 / n as f64 + 0.26;
        match i {
            0 => -1.15 * beta.sin(),
            1 => 1.15 * beta.cos(),
            2 => {
                if j % 2 == 0 {
                    -0.02
                } else {
                    0.02
                }
            }
            _ => -0.545,
        }
    })
}

const MASS_KG: f64 = 450.0;
const GRAVITY_M_S2: f64 = 9.81;

/// One state the safety filter is asked about, owning its inputs.
#[derive(Debug, Clone)]
struct SafetyState {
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

impl SafetyState {
    fn inputs(&self) -> SafetyInputs<'_> {
        SafetyInputs {
            position_ned: self.p,
            velocity_ned: self.v,
            ref_position_ned: self.pd,
            ref_velocity_ned: self.vd,
            ref_acceleration_ned: self.ad,
            euler_rad: self.euler,
            mass_kg: MASS_KG,
            gravity_m_s2: GRAVITY_M_S2,
            uncertainty_ned: self.unc,
            alpha_hat: &self.alpha,
            u_nom: &self.u_nom,
            u_min: &self.u_min,
            u_max: &self.u_max,
            torque_rows: &[],
        }
    }

    /// Scales u_nom so its effective thrust Σ α̂ u cancels `fraction` of gravity.
    fn scale_nominal_to(&mut self, fraction_of_hover: f64) {
        let r33 = self.euler.x.cos() * self.euler.y.cos();
        let target = fraction_of_hover * MASS_KG * GRAVITY_M_S2 / r33;
        let s: f64 = self.alpha.iter().zip(&self.u_nom).map(|(a, u)| a * u).sum();
        let k = target / s;
        for u in &mut self.u_nom {
            *u *= k;
        }
    }

    /// Near-hover on a north-going leg at 50 m, everything benign; unequal
    /// α̂ with rotor 3 failed.
    fn benign() -> Self {
        let mut c = Self {
            p: Vector3::new(101.0, 0.6, -50.3),
            v: Vector3::new(10.0, 0.2, 0.1),
            pd: Vector3::new(100.0, 0.0, -50.0),
            vd: Vector3::new(10.0, 0.0, 0.0),
            ad: Vector3::new(0.2, 0.0, 0.0),
            euler: Vector3::new(0.05, -0.03, 0.7),
            unc: Vector3::new(0.3, -0.2, 0.2),
            alpha: vec![
                1.0, 0.95, 0.0, 0.8, 1.0, 0.7, 1.0, 0.9, 0.85, 1.0, 0.6, 1.0, 0.75, 1.0, 0.9, 1.0,
                0.5, 0.95,
            ],
            u_nom: (0..ROTORS)
                .map(|j| 260.0 + 40.0 * (j as f64 * 1.3).sin())
                .collect(),
            u_min: vec![0.0; ROTORS],
            u_max: vec![595.0; ROTORS],
        };
        c.scale_nominal_to(1.0);
        c
    }

    /// 108 m, climbing at 3 m/s under a 110 m ceiling: the ceiling barrier
    /// (63b) asks for less thrust; one rotor at its lower bound.
    fn ceiling() -> Self {
        let mut c = Self::benign();
        c.p = Vector3::new(101.0, 0.6, -108.0);
        c.pd = Vector3::new(100.0, 0.0, -107.5);
        c.v = Vector3::new(10.0, 0.2, -3.0);
        c.vd = Vector3::new(10.0, 0.0, -2.5);
        c.u_nom[5] = 60.0;
        c.u_min[9] = 30.0;
        c.scale_nominal_to(1.0);
        c
    }

    /// 60 m, descending at 3.4 m/s on 80 % of hover thrust: the descent-rate
    /// barrier (63d) asks for more; one rotor at its upper bound.
    fn descent() -> Self {
        let mut c = Self::benign();
        c.p = Vector3::new(101.0, 0.6, -60.0);
        c.pd = Vector3::new(100.0, 0.0, -60.5);
        c.v = Vector3::new(10.0, 0.2, 3.4);
        c.vd = Vector3::new(10.0, 0.0, 3.0);
        c.scale_nominal_to(0.8);
        c.u_nom[7] = 585.0;
        c.u_max[11] = 300.0;
        c
    }
}

/// The safety filter of an 18-rotor vehicle with states to filter: active
/// (a ceiling and a descent-rate case, alternating: every step solves the QP
/// 65) or inactive (a benign state: every step only checks the conditions).
#[derive(Debug)]
pub struct SafetyCase {
    filter: SafetyFilter,
    states: Vec<SafetyState>,
    u: Vec<f64>,
}

/// The paper's QP 65 exactly (no torque equalities), otherwise default settings.
pub fn safety_config() -> SafetyConfig {
    SafetyConfig {
        preserve_torques: false,
        ..SafetyConfig::default()
    }
}

/// A fresh filter of [`safety_config`] for [`ROTORS`] rotors (time this for
/// the per-flight set-up cost).
pub fn new_safety_filter() -> SafetyFilter {
    SafetyFilter::new(&safety_config(), ROTORS).expect("the bench's safety config is valid")
}

/// A fresh [`SafetyCase`]: `active` picks the solving or the checking case.
pub fn safety_filter(active: bool) -> SafetyCase {
    SafetyCase {
        filter: new_safety_filter(),
        states: if active {
            vec![SafetyState::ceiling(), SafetyState::descent()]
        } else {
            vec![SafetyState::benign()]
        },
        u: vec![0.0; ROTORS],
    }
}

impl SafetyCase {
    /// Filters state `k % states` once; the outcome is `Solved` for every
    /// active step and `Inactive` for every inactive one.
    pub fn step(&mut self, k: usize) -> FilterOutcome {
        self.step_detail(k).outcome
    }

    /// [`Self::step`] with the whole report (e.g. the interior-point iterations).
    pub fn step_detail(&mut self, k: usize) -> FilterStep {
        let state = &self.states[k % self.states.len()];
        self.filter.filter(&state.inputs(), &mut self.u)
    }
}

/// Dimensions of a sampling case's points.
pub const SAMPLING_DIMS: usize = 16;

/// Runs of a sampling case's plan.
pub const SAMPLING_RUNS: u64 = 50_000;

/// The plan of a 50 000-run, 16-dimension campaign with seed 3: time
/// `plan.point(i, &mut [0.0; SAMPLING_DIMS])` over i in 0..SAMPLING_RUNS.
pub fn sampling_plan(method: SamplingMethod) -> SamplingPlan {
    SamplingPlan::new(method, 3, SAMPLING_RUNS, SAMPLING_DIMS)
        .expect("every method supports 50 000 runs of 16 dimensions")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cases_run_as_described() {
        for with_att in [false, true] {
            let mut c = fdd_18_rotors(with_att);
            for k in 0..200 {
                c.step(k);
            }
            assert!(c.alpha_hat().iter().all(|a| (0.0..=1.0).contains(a)));
        }
        let mut active = safety_filter(true);
        let mut inactive = safety_filter(false);
        for k in 0..4 {
            assert_eq!(active.step(k), FilterOutcome::Solved);
            assert_eq!(inactive.step(k), FilterOutcome::Inactive);
        }
        for method in [
            SamplingMethod::MonteCarlo,
            SamplingMethod::LatinHypercube,
            SamplingMethod::Sobol,
        ] {
            let plan = sampling_plan(method);
            let mut buf = [0.0; SAMPLING_DIMS];
            plan.point(SAMPLING_RUNS - 1, &mut buf);
            assert!(buf.iter().all(|x| (0.0..1.0).contains(x)));
        }
    }
}
