//! Reference trajectories (docs/design-choices.md §5): position, velocity,
//! acceleration and yaw with its derivatives, in NED.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

use crate::config_error::{finite, ConfigError};

/// The reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefSample {
    /// p_d in NED \[m\].
    pub position: Vector3<f64>,
    /// ṗ_d \[m/s\].
    pub velocity: Vector3<f64>,
    /// p̈_d \[m/s²\].
    pub acceleration: Vector3<f64>,
    /// p⃛_d \[m/s³\]: how fast the path turns its turning, for the outer
    /// filter's moving cross-track projection (outer_safety.rs).
    pub jerk: Vector3<f64>,
    /// ψ_d \[rad\] (unwrapped: the loop turns through 3π/2).
    pub yaw: f64,
    /// ψ̇_d \[rad/s\].
    pub yaw_rate: f64,
    /// ψ̈_d \[rad/s²\].
    pub yaw_acceleration: f64,
}

impl RefSample {
    /// This sample, of a path at t + τ(t), as the path flown on the shifted
    /// schedule sees it at t: derivatives by the chain rule with τ̇ =
    /// `tau_rate` and τ̈ = `tau_accel` (τ⃛ = 0): ṗ(1 + τ̇), p̈(1 + τ̇)² + ṗτ̈,
    /// p⃛(1 + τ̇)³ + 3p̈(1 + τ̇)τ̈, and likewise for the heading.
    pub fn time_scaled(&self, tau_rate: f64, tau_accel: f64) -> Self {
        let k = 1.0 + tau_rate;
        Self {
            velocity: self.velocity * k,
            acceleration: self.acceleration * (k * k) + self.velocity * tau_accel,
            jerk: self.jerk * (k * k * k) + self.acceleration * (3.0 * k * tau_accel),
            yaw_rate: self.yaw_rate * k,
            yaw_acceleration: self.yaw_acceleration * (k * k) + self.yaw_rate * tau_accel,
            ..*self
        }
    }
}

/// A trajectory a scenario asks for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// docs/design-choices.md §5: the clockwise N→E→S→W loop at 50→100 m, 220 s, ending in hover.
    PaperLoop,
    /// Hold a point.
    Hover {
        /// North \[m\].
        north_m: f64,
        /// East \[m\].
        east_m: f64,
        /// Altitude \[m\].
        altitude_m: f64,
        /// Heading \[deg\].
        yaw_deg: f64,
    },
    /// Rest-to-rest smooth segments (σ5 blends) through timed waypoints.
    Waypoints {
        /// The waypoints, times strictly increasing.
        points: Vec<Waypoint>,
    },
}

impl Default for TrajectorySpec {
    fn default() -> Self {
        Self::PaperLoop
    }
}

/// One waypoint: where to be, and when.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Time \[s\].
    pub t_s: f64,
    /// North \[m\].
    pub north_m: f64,
    /// East \[m\].
    pub east_m: f64,
    /// Altitude \[m\].
    pub altitude_m: f64,
    /// Heading \[deg\].
    #[serde(default)]
    pub yaw_deg: f64,
}

/// A value and its first three derivatives.
type WithDerivatives = (f64, f64, f64, f64);

/// σ5(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its first three derivatives in τ, τ clamped to [0, 1].
fn sigma5(tau: f64) -> WithDerivatives {
    if tau <= 0.0 {
        return (0.0, 0.0, 0.0, 0.0);
    }
    if tau >= 1.0 {
        return (1.0, 0.0, 0.0, 0.0);
    }
    let t2 = tau * tau;
    let t3 = t2 * tau;
    (
        10.0 * t3 - 15.0 * t3 * tau + 6.0 * t3 * t2,
        30.0 * t2 - 60.0 * t3 + 30.0 * t2 * t2,
        60.0 * tau - 180.0 * t2 + 120.0 * t3,
        60.0 - 360.0 * tau + 360.0 * t2,
    )
}

/// S(t; t0, T) = σ5((t − t0)/T) and its time derivatives (docs/design-choices.md §5).
fn smooth_step(t: f64, t0: f64, duration: f64) -> WithDerivatives {
    let (s, ds, dds, ddds) = sigma5((t - t0) / duration);
    (
        s,
        ds / duration,
        dds / (duration * duration),
        ddds / (duration * duration * duration),
    )
}

/// Sum of weighted smooth steps: Σ w_k S(t; t0_k, T_k) and derivatives.
fn steps(t: f64, terms: &[(f64, f64, f64)]) -> WithDerivatives {
    terms
        .iter()
        .fold((0.0, 0.0, 0.0, 0.0), |(a, b, c, d), &(w, t0, dur)| {
            let (s, ds, dds, ddds) = smooth_step(t, t0, dur);
            (a + w * s, b + w * ds, c + w * dds, d + w * ddds)
        })
}

/// Speed V(t) = 12 [S(t;20,20) − S(t;195,20)] m/s.
const SPEED_TERMS: [(f64, f64, f64); 2] = [(12.0, 20.0, 20.0), (-12.0, 195.0, 20.0)];
/// Course χ(t) = (π/2) [S(t;70,25) + S(t;120,30) + S(t;165,25)].
const COURSE_TERMS: [(f64, f64, f64); 3] = [
    (FRAC_PI_2, 70.0, 25.0),
    (FRAC_PI_2, 120.0, 30.0),
    (FRAC_PI_2, 165.0, 25.0),
];
/// Altitude h(t) = 3 + 47 S(t;0,35) + 50 S(t;70,40) − 40 S(t;190,30) m.
const ALTITUDE_TERMS: [(f64, f64, f64); 3] =
    [(47.0, 0.0, 35.0), (50.0, 70.0, 40.0), (-40.0, 190.0, 30.0)];
/// Length of the paper loop \[s\].
pub const PAPER_LOOP_DURATION_S: f64 = 220.0;

/// A trajectory ready to sample.
#[derive(Debug, Clone)]
pub enum Trajectory {
    /// docs/design-choices.md §5 with its horizontal position tabulated (see [`PaperLoop`]).
    PaperLoop(PaperLoop),
    /// A fixed point.
    Hover(RefSample),
    /// Timed waypoints.
    Waypoints(Vec<Waypoint>),
}

/// The paper loop. Velocity, acceleration and yaw are closed-form; the
/// horizontal position ∫V(cos χ, sin χ)dt has none, so it is tabulated every
/// 0.1 s by 5-point Gauss–Legendre quadrature and interpolated by quintic
/// Hermite polynomials through position, velocity and acceleration (error
/// O(h⁶), far below a millimetre).
#[derive(Debug, Clone)]
pub struct PaperLoop {
    nodes: Vec<[f64; 2]>,
}

const TABLE_STEP_S: f64 = 0.1;

impl PaperLoop {
    fn new() -> Self {
        let n = (PAPER_LOOP_DURATION_S / TABLE_STEP_S).round() as usize + 1;
        let mut nodes = Vec::with_capacity(n);
        let mut p = [0.0, 0.0];
        nodes.push(p);
        // 5-point Gauss–Legendre nodes and weights on [−1, 1].
        const X: [f64; 5] = [
            0.0,
            -0.538_469_310_105_683_1,
            0.538_469_310_105_683_1,
            -0.906_179_845_938_664,
            0.906_179_845_938_664,
        ];
        const W: [f64; 5] = [
            0.568_888_888_888_888_9,
            0.478_628_670_499_366_5,
            0.478_628_670_499_366_5,
            0.236_926_885_056_189_1,
            0.236_926_885_056_189_1,
        ];
        for k in 1..n {
            let (a, b) = ((k - 1) as f64 * TABLE_STEP_S, k as f64 * TABLE_STEP_S);
            for (x, w) in X.iter().zip(W) {
                let t = 0.5 * (a + b) + 0.5 * (b - a) * x;
                let v = Self::horizontal(t).1;
                p[0] += 0.5 * (b - a) * w * v[0];
                p[1] += 0.5 * (b - a) * w * v[1];
            }
            nodes.push(p);
        }
        Self { nodes }
    }

    /// Closed-form horizontal velocity, acceleration and jerk, and course with derivatives.
    fn horizontal(t: f64) -> (WithDerivatives, [f64; 2], [f64; 2], [f64; 2]) {
        let (v, dv, ddv, _) = steps(t, &SPEED_TERMS);
        let chi = steps(t, &COURSE_TERMS);
        let (s, c) = chi.0.sin_cos();
        let vel = [v * c, v * s];
        // ẍ = V̇ cos χ − V χ̇ sin χ, ÿ = V̇ sin χ + V χ̇ cos χ.
        let acc = [dv * c - v * chi.1 * s, dv * s + v * chi.1 * c];
        // Their derivatives: the along-course part V̈ − V χ̇², the normal
        // part 2V̇χ̇ + V χ̈, turned by χ.
        let (along, normal) = (ddv - v * chi.1 * chi.1, 2.0 * dv * chi.1 + v * chi.2);
        let jerk = [along * c - normal * s, along * s + normal * c];
        (chi, vel, acc, jerk)
    }

    fn sample(&self, t: f64) -> RefSample {
        let t = t.clamp(0.0, PAPER_LOOP_DURATION_S);
        let (chi, vel, acc, jerk) = Self::horizontal(t);
        let k = ((t / TABLE_STEP_S) as usize).min(self.nodes.len() - 2);
        let (t0, t1) = (k as f64 * TABLE_STEP_S, (k + 1) as f64 * TABLE_STEP_S);
        let (_, v0, a0, _) = Self::horizontal(t0);
        let (_, v1, a1, _) = Self::horizontal(t1);
        let mut pos = [0.0; 2];
        for i in 0..2 {
            pos[i] = quintic_hermite(
                t0,
                t1,
                t,
                [self.nodes[k][i], v0[i], a0[i]],
                [self.nodes[k + 1][i], v1[i], a1[i]],
            );
        }
        let h = steps(t, &ALTITUDE_TERMS);
        RefSample {
            position: Vector3::new(pos[0], pos[1], -(3.0 + h.0)),
            velocity: Vector3::new(vel[0], vel[1], -h.1),
            acceleration: Vector3::new(acc[0], acc[1], -h.2),
            jerk: Vector3::new(jerk[0], jerk[1], -h.3),
            yaw: chi.0,
            yaw_rate: chi.1,
            yaw_acceleration: chi.2,
        }
    }
}

/// Quintic Hermite interpolation on [t0, t1] through value, slope and curvature at both ends.
fn quintic_hermite(t0: f64, t1: f64, t: f64, a: [f64; 3], b: [f64; 3]) -> f64 {
    let h = t1 - t0;
    let s = (t - t0) / h;
    let (s2, s3) = (s * s, s * s * s);
    let (s4, s5) = (s3 * s, s3 * s2);
    let h00 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let h10 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h20 = 0.5 * (s2 - 3.0 * s3 + 3.0 * s4 - s5);
    let h01 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
    let h11 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h21 = 0.5 * (s3 - 2.0 * s4 + s5);
    h00 * a[0]
        + h10 * h * a[1]
        + h20 * h * h * a[2]
        + h01 * b[0]
        + h11 * h * b[1]
        + h21 * h * h * b[2]
}

impl TrajectorySpec {
    /// Checks values and waypoint order.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            Self::PaperLoop => Ok(()),
            Self::Hover {
                north_m,
                east_m,
                altitude_m,
                yaw_deg,
            } => {
                finite("north_m", *north_m)?;
                finite("east_m", *east_m)?;
                finite("altitude_m", *altitude_m)?;
                finite("yaw_deg", *yaw_deg)?;
                Ok(())
            }
            Self::Waypoints { points } => {
                if points.len() < 2 {
                    return Err(ConfigError::new("points", "needs at least two waypoints"));
                }
                for (k, p) in points.iter().enumerate() {
                    let f = |n: &str| format!("points[{k}].{n}");
                    finite(&f("t_s"), p.t_s)?;
                    finite(&f("north_m"), p.north_m)?;
                    finite(&f("east_m"), p.east_m)?;
                    finite(&f("altitude_m"), p.altitude_m)?;
                    finite(&f("yaw_deg"), p.yaw_deg)?;
                    if k > 0 && p.t_s <= points[k - 1].t_s {
                        return Err(ConfigError::new(
                            f("t_s"),
                            "waypoint times must increase strictly",
                        ));
                    }
                }
                Ok(())
            }
        }
    }

    /// Builds the trajectory (call `validate` first).
    pub fn build(&self) -> Trajectory {
        match self {
            Self::PaperLoop => Trajectory::PaperLoop(PaperLoop::new()),
            Self::Hover {
                north_m,
                east_m,
                altitude_m,
                yaw_deg,
            } => Trajectory::Hover(RefSample {
                position: Vector3::new(*north_m, *east_m, -altitude_m),
                velocity: Vector3::zeros(),
                acceleration: Vector3::zeros(),
                jerk: Vector3::zeros(),
                yaw: yaw_deg.to_radians(),
                yaw_rate: 0.0,
                yaw_acceleration: 0.0,
            }),
            Self::Waypoints { points } => Trajectory::Waypoints(points.clone()),
        }
    }
}

impl Trajectory {
    /// The reference at time t (held at the ends).
    pub fn sample(&self, t: f64) -> RefSample {
        match self {
            Self::PaperLoop(p) => p.sample(t),
            Self::Hover(s) => *s,
            Self::Waypoints(points) => {
                let k = points
                    .iter()
                    .rposition(|p| p.t_s <= t)
                    .unwrap_or(0)
                    .min(points.len() - 2);
                let (a, b) = (&points[k], &points[k + 1]);
                let (s, ds, dds, ddds) = smooth_step(t, a.t_s, b.t_s - a.t_s);
                let pa = Vector3::new(a.north_m, a.east_m, -a.altitude_m);
                let pb = Vector3::new(b.north_m, b.east_m, -b.altitude_m);
                let d = pb - pa;
                let dyaw = (b.yaw_deg - a.yaw_deg).to_radians();
                RefSample {
                    position: pa + d * s,
                    velocity: d * ds,
                    acceleration: d * dds,
                    jerk: d * ddds,
                    yaw: a.yaw_deg.to_radians() + dyaw * s,
                    yaw_rate: dyaw * ds,
                    yaw_acceleration: dyaw * dds,
                }
            }
        }
    }

    /// Where the flight starts (t = 0).
    pub fn start(&self) -> RefSample {
        self.sample(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_loop_shape_by_hand() {
        let tr = TrajectorySpec::PaperLoop.build();
        let s0 = tr.sample(0.0);
        assert_eq!(s0.position, Vector3::new(0.0, 0.0, -3.0));
        assert_eq!(s0.velocity, Vector3::zeros());
        // Cruise north at 12 m/s, 50 m, between 40 s and 70 s.
        let s = tr.sample(55.0);
        assert!((s.velocity - Vector3::new(12.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((s.position.z + 50.0).abs() < 1e-12);
        // Accelerating 0 → 12 m/s over 20–40 s covers 12·20/2 = 120 m (σ5 is antisymmetric).
        assert!((tr.sample(40.0).position.x - 120.0).abs() < 1e-6);
        assert!((s.position.x - (120.0 + 12.0 * 15.0)).abs() < 1e-6);
        // Heading east after the first turn, south after the second, west after the third.
        assert!((tr.sample(100.0).yaw - FRAC_PI_2).abs() < 1e-12);
        assert!((tr.sample(190.0).yaw - 3.0 * FRAC_PI_2).abs() < 1e-12);
        // Ends in hover at 3 + 47 + 50 − 40 = 60 m.
        let end = tr.sample(220.0);
        assert!(end.velocity.norm() < 1e-12 && (end.position.z + 60.0).abs() < 1e-12);
    }

    #[test]
    fn tabulated_position_integrates_the_velocity() {
        // Central differences of the interpolated position reproduce the closed-form velocity.
        let tr = TrajectorySpec::PaperLoop.build();
        for &t in &[30.0, 81.3, 133.33, 171.0, 200.05] {
            let h = 1e-3;
            let fd = (tr.sample(t + h).position - tr.sample(t - h).position) / (2.0 * h);
            assert!((fd - tr.sample(t).velocity).norm() < 1e-6, "t = {t}");
        }
    }

    #[test]
    fn jerk_is_the_derivative_of_the_acceleration() {
        // Central differences of the closed-form acceleration, in the turns,
        // the speed changes and the climbs, and in a waypoint segment.
        let tr = TrajectorySpec::PaperLoop.build();
        let h = 1e-4;
        for &t in &[25.0, 30.0, 75.0, 81.3, 133.33, 171.0, 200.05, 210.0] {
            let fd = (tr.sample(t + h).acceleration - tr.sample(t - h).acceleration) / (2.0 * h);
            let j = tr.sample(t).jerk;
            assert!(
                (fd - j).norm() < 1e-5 * (1.0 + j.norm()),
                "t = {t}: {fd} vs {j}"
            );
        }
        // In the first turn the normal part is there: V χ̈ with V = 12 m/s.
        assert!(tr.sample(75.0).jerk.norm() > 1e-3);
        let spec: TrajectorySpec = toml::from_str(
            "kind = \"waypoints\"\npoints = [{ t_s = 0.0, north_m = 0.0, east_m = 0.0, altitude_m = 10.0 }, { t_s = 10.0, north_m = 50.0, east_m = 20.0, altitude_m = 20.0 }]",
        )
        .unwrap();
        let wp = spec.build();
        for &t in &[1.0, 4.2, 7.7] {
            let fd = (wp.sample(t + h).acceleration - wp.sample(t - h).acceleration) / (2.0 * h);
            assert!((fd - wp.sample(t).jerk).norm() < 1e-6, "t = {t}");
        }
        // σ5''' at τ = 0: 60/T³ along the segment (hand value).
        let d = Vector3::new(50.0, 20.0, -10.0);
        assert!((wp.sample(1e-12).jerk - d * 0.06).norm() < 1e-9);
    }

    #[test]
    fn loop_length_by_hand_and_rms_near_design_md() {
        // Length by hand: 0 → 12 m/s over 20 s covers 120 m (∫σ5 = 1/2), cruise
        // 40–195 s covers 12·155 = 1860 m, the stop 120 m: 2100 m, as
        // docs/design-choices.md §5 states. RMS |p_d| ≈ 580 m.
        let tr = TrajectorySpec::PaperLoop.build();
        let (mut len, mut sq) = (0.0, 0.0);
        let n = 22_000;
        for k in 0..n {
            let t = k as f64 * 0.01;
            let s = tr.sample(t);
            len += s.velocity.xy().norm() * 0.01;
            sq += s.position.norm_squared() * 0.01;
        }
        let rms = (sq / 220.0).sqrt();
        assert!((len - 2100.0).abs() < 0.5, "{len}");
        assert!((rms - 580.0).abs() < 40.0, "{rms}");
    }

    #[test]
    fn waypoints_pass_through_their_points_at_rest() {
        let spec: TrajectorySpec = toml::from_str(
            "kind = \"waypoints\"\npoints = [{ t_s = 0.0, north_m = 0.0, east_m = 0.0, altitude_m = 10.0 }, { t_s = 10.0, north_m = 50.0, east_m = 0.0, altitude_m = 20.0, yaw_deg = 90.0 }]",
        )
        .unwrap();
        spec.validate().unwrap();
        let tr = spec.build();
        let mid = tr.sample(5.0);
        assert!((mid.position - Vector3::new(25.0, 0.0, -15.0)).norm() < 1e-12);
        assert!(tr.sample(10.0).velocity.norm() < 1e-12);
        assert!((tr.sample(12.0).yaw - FRAC_PI_2).abs() < 1e-12);
    }
}
