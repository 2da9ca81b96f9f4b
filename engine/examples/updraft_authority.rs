//! What could any controller have done in a scenario's updraft?
//! Counterfactual flights of the paper's controller, read in
//! docs/validation.md ("What the vehicle could do on seed 1"). Each flight
//! is a list of changes; flights are separated by `,`:
//!
//! - `cut T`: every rotor at zero throttle from T on. By eq. 23 (I ≥ 0) no
//!   throttle gives a rotor less speed, so no command gives less lift for
//!   the same air, but nothing holds the attitude either.
//! - `dip T0 RAMP DEPTH`: oracles that know the gust. The controller is
//!   handed a path lowered by DEPTH metres, eased in over RAMP seconds from
//!   T0 and out over RAMP seconds from T0 + 10.
//! - `push T0 LEN ACC`: the path moved along a straight horizontal line
//!   (its direction at T0), ACC m/s² for LEN seconds then −ACC as long:
//!   asks for the tilt that sheds lift, along the track.
//! - `shift T0 LEN RATE`: the path flown ahead of its schedule (behind if
//!   RATE < 0): sampled at t + τ(t), τ̈ = RATE for LEN seconds then −RATE.
//!
//! Position, velocity, acceleration and jerk stay consistent in each. The
//! barriers are scored against the real path, as in every flight. `none`
//! flies the controller unchanged and reproduces `gauntlet fly SCENARIO
//! --seed SEED` to the last digit. The causal law these oracles led to is
//! the engine's `[safety] updraft_escape_m_s2`
//! (`gauntlet_engine::control::updraft_escape`). With `UPDRAFT_TRACE=DIR`
//! each flight's 158–176 s are written to DIR/flight-K.csv.
//!
//!   cargo run --release -p gauntlet-engine --example updraft_authority -- \
//!       campaigns/paper/safety-dwell.toml 1 none , cut 165 , dip 160 4 5 , \
//!       dip 160 4 5 push 165 3 6

use std::f64::consts::PI;

use gauntlet_engine::control::closed_loop::FlightSetup;
use gauntlet_engine::control::controller::{ControlOutput, Controller};
use gauntlet_engine::control::report::FlightReport;
use gauntlet_engine::control::scenario::Scenario;
use gauntlet_engine::control::trajectory::{RefSample, Trajectory};
use gauntlet_engine::sensors::Measurement;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One change a counterfactual flight makes.
#[derive(Debug, Clone, Copy)]
enum Change {
    Cut {
        at_s: f64,
    },
    Dip {
        from_s: f64,
        ramp_s: f64,
        depth_m: f64,
    },
    Push {
        from_s: f64,
        for_s: f64,
        accel_m_s2: f64,
    },
    Shift {
        from_s: f64,
        for_s: f64,
        rate_per_s: f64,
    },
}

/// How long the dip is held at full depth before it eases out \[s\]: the
/// scenario's gusts last 10 s.
const DIP_HOLD_S: f64 = 10.0;

/// Offset of the path (NED z, down positive) and its three derivatives at `t`:
/// a half-cosine ease in from `from_s`, held, and eased out after
/// `from_s + DIP_HOLD_S`.
fn dip(t: f64, from_s: f64, ramp_s: f64, depth_m: f64) -> [f64; 4] {
    let ease = |s: f64, sign: f64| {
        let w = PI / ramp_s;
        [
            depth_m * (1.0 - sign * (w * s).cos()) / 2.0,
            sign * depth_m * w * (w * s).sin() / 2.0,
            sign * depth_m * w * w * (w * s).cos() / 2.0,
            -sign * depth_m * w * w * w * (w * s).sin() / 2.0,
        ]
    };
    let out_s = from_s + DIP_HOLD_S;
    if t < from_s || t >= out_s + ramp_s {
        [0.0; 4]
    } else if t < from_s + ramp_s {
        ease(t - from_s, 1.0)
    } else if t < out_s {
        [depth_m, 0.0, 0.0, 0.0]
    } else {
        ease(t - out_s, -1.0)
    }
}

/// A bang–bang profile and its two derivatives at `t`: second derivative c
/// for `for_s` from `from_s`, then −c as long, then the value held (c·for_s²).
fn bang_bang(t: f64, from_s: f64, for_s: f64, c: f64) -> [f64; 3] {
    let s = t - from_s;
    if s < 0.0 {
        [0.0; 3]
    } else if s < for_s {
        [c * s * s / 2.0, c * s, c]
    } else if s < 2.0 * for_s {
        let r = 2.0 * for_s - s;
        [c * for_s * for_s - c * r * r / 2.0, c * r, -c]
    } else {
        [c * for_s * for_s, 0.0, 0.0]
    }
}

/// The paper's controller with some [`Change`]s, applied to the reference
/// it is handed in the order given (a `shift` resamples the path, so it
/// goes first); `cut` zeroes its throttles.
struct Counterfactual<C> {
    inner: C,
    trajectory: Trajectory,
    changes: Vec<Change>,
    /// The path's direction when a push starts (the push is a straight line).
    push_direction: Option<Vector3<f64>>,
    zeros: Vec<f64>,
    /// Largest tilt measured from 160 s on (acos(cos φ cos θ)) \[rad\].
    max_tilt_rad: f64,
    /// CSV rows, 158–176 s, when `UPDRAFT_TRACE` names a folder.
    trace: Option<Vec<String>>,
}

/// From when the largest tilt is reported \[s\]: §4.5's updraft starts at 162 s.
const TILT_FROM_S: f64 = 160.0;

impl<C: Controller> Counterfactual<C> {
    fn reference(&mut self, meas: &Measurement, r: &RefSample) -> RefSample {
        let t = meas.t;
        let mut q = *r;
        for change in self.changes.clone() {
            match change {
                Change::Shift {
                    from_s,
                    for_s,
                    rate_per_s,
                } => {
                    // The path sampled at t + τ(t), its derivatives by the
                    // chain rule: along the path, so a turn stays a turn.
                    let [tau, tau_d, tau_dd] = bang_bang(t, from_s, for_s, rate_per_s);
                    q = self.trajectory.sample(t + tau).time_scaled(tau_d, tau_dd);
                }
                Change::Push {
                    from_s,
                    for_s,
                    accel_m_s2,
                } => {
                    if t < from_s {
                        continue;
                    }
                    // Horizontal, along the path's velocity at the push's start.
                    let along = *self.push_direction.get_or_insert_with(|| {
                        let v = Vector3::new(q.velocity.x, q.velocity.y, 0.0);
                        v / v.norm().max(1e-9)
                    });
                    let [s, v, a] = bang_bang(t, from_s, for_s, accel_m_s2);
                    q.position += along * s;
                    q.velocity += along * v;
                    q.acceleration += along * a;
                }
                Change::Dip {
                    from_s,
                    ramp_s,
                    depth_m,
                } => {
                    let [z, vz, az, jz] = dip(t, from_s, ramp_s, depth_m);
                    q.position.z += z;
                    q.velocity.z += vz;
                    q.acceleration.z += az;
                    q.jerk.z += jz;
                }
                Change::Cut { .. } => {}
            }
        }
        q
    }
}

impl<C: Controller> Controller for Counterfactual<C> {
    fn step(&mut self, meas: &Measurement, r: &RefSample) -> ControlOutput<'_> {
        let q = self.reference(meas, r);
        let cut = self
            .changes
            .iter()
            .any(|c| matches!(*c, Change::Cut { at_s } if meas.t >= at_s));
        if meas.t >= TILT_FROM_S {
            let (phi, theta) = (meas.euler_rad.x, meas.euler_rad.y);
            self.max_tilt_rad = self.max_tilt_rad.max((phi.cos() * theta.cos()).acos());
        }
        let out = self.inner.step(meas, &q);
        if let Some(rows) = self
            .trace
            .as_mut()
            .filter(|_| (158.0..176.0).contains(&meas.t))
        {
            let unpowered = meas.current_a.iter().filter(|&&i| i < 1.0).count();
            let (phi, theta) = (meas.euler_rad.x, meas.euler_rad.y);
            rows.push(format!(
                "{:.2},{:.3},{:.3},{:.2},{:.2},{:.2},{},{:.0},{:.2},{:.2}",
                meas.t,
                r.position.z - meas.position_ned_m.z,
                -meas.velocity_ned_m_s.z,
                phi.to_degrees(),
                theta.to_degrees(),
                (phi.cos() * theta.cos()).acos().to_degrees(),
                unpowered,
                out.virtual_command[0],
                q.position.x - r.position.x,
                q.position.y - r.position.y,
            ));
        }
        if cut {
            ControlOutput {
                throttle: &self.zeros,
                ..out
            }
        } else {
            out
        }
    }
}

/// Flights separated by `,`; each a list of changes, `none` for none.
fn parse(args: &[String]) -> Result<Vec<Vec<Change>>, String> {
    let num = |s: Option<&String>, what: &str| -> Result<f64, String> {
        let s = s.ok_or(format!("{what}: missing"))?;
        s.parse().map_err(|e| format!("{what} {s:?}: {e}"))
    };
    let mut flights = vec![Vec::new()];
    let mut it = args.iter();
    while let Some(word) = it.next() {
        let flight = flights.last_mut().expect("never empty");
        match word.as_str() {
            "," => flights.push(Vec::new()),
            "none" => {}
            "cut" => flight.push(Change::Cut {
                at_s: num(it.next(), "cut time")?,
            }),
            "dip" => flight.push(Change::Dip {
                from_s: num(it.next(), "dip start")?,
                ramp_s: num(it.next(), "dip ramp")?,
                depth_m: num(it.next(), "dip depth")?,
            }),
            "push" => flight.push(Change::Push {
                from_s: num(it.next(), "push start")?,
                for_s: num(it.next(), "push length")?,
                accel_m_s2: num(it.next(), "push acceleration")?,
            }),
            "shift" => flight.push(Change::Shift {
                from_s: num(it.next(), "shift start")?,
                for_s: num(it.next(), "shift length")?,
                rate_per_s: num(it.next(), "shift rate")?,
            }),
            other => {
                return Err(format!(
                    "{other:?}: expected none, cut, dip, push, shift or ,"
                ))
            }
        }
    }
    Ok(flights)
}

fn show(changes: &[Change], rep: &FlightReport, max_tilt_rad: f64) {
    println!(
        "{:<44} {:<10} end {:>6.2} s  h1 {:>9.2} m²  h2 {:>6.2} m  h3 {:>5.2} m/s  h4 {:>5.2} m/s  tilt {:>4.1}°",
        if changes.is_empty() {
            "none".to_string()
        } else {
            format!("{changes:?}")
        },
        format!("{:?}", rep.outcome),
        rep.sim_time_s,
        rep.h1_min,
        rep.h2_min,
        rep.h3_min,
        rep.h4_min,
        max_tilt_rad.to_degrees(),
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, seed, rest @ ..] = args.as_slice() else {
        return Err(
            "usage: updraft_authority SCENARIO SEED CHANGES [, CHANGES]... \
             (none | cut T | dip T0 RAMP DEPTH | push T0 LEN ACC | shift T0 LEN RATE)"
                .into(),
        );
    };
    let seed: u64 = seed.parse().map_err(|e| format!("SEED {seed:?}: {e}"))?;
    let changes = parse(rest)?;
    let scenario =
        Scenario::load_layered(std::path::Path::new(path), &|p| std::fs::read_to_string(p))?;
    let setup = FlightSetup::new(&scenario)?;
    let n = setup.plant().vehicle.rotor_count();
    let trace_dir = std::env::var_os("UPDRAFT_TRACE");
    for (k, flight) in changes.iter().enumerate() {
        // The controller's own stream (id 1), as `FlightSetup::fly` draws it.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        let mut c = Counterfactual {
            inner: setup.paper_controller().controller(&mut rng),
            trajectory: scenario.trajectory.build(),
            changes: flight.clone(),
            push_direction: None,
            zeros: vec![0.0; n],
            max_tilt_rad: 0.0,
            trace: trace_dir.as_ref().map(|_| Vec::new()),
        };
        let report = setup.fly_with(&mut c, seed, None);
        show(flight, &report, c.max_tilt_rad);
        if let (Some(dir), Some(rows)) = (&trace_dir, c.trace) {
            let head =
                "t_s,rise_m,climb_m_s,phi_deg,theta_deg,tilt_deg,unpowered,ft_cmd_n,dn_m,de_m";
            std::fs::write(
                std::path::Path::new(dir).join(format!("flight-{k}.csv")),
                format!("{head}\n{}\n", rows.join("\n")),
            )?;
        }
    }
    Ok(())
}
