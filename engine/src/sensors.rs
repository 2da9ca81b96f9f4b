//! Noisy measurements (sensor noise of docs/design-choices.md §2), drawn from an
//! RNG the caller passes.

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::StandardNormal;

use crate::vehicle::SensorNoise;

/// What the flight computer sees at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Time \[s\].
    pub t: f64,
    /// Euler angles φ, θ, ψ (ZYX) \[rad\].
    pub euler_rad: Vector3<f64>,
    /// Body rates p, q, r \[rad/s\].
    pub body_rates_rad_s: Vector3<f64>,
    /// Position in NED \[m\].
    pub position_ned_m: Vector3<f64>,
    /// Velocity in NED \[m/s\].
    pub velocity_ned_m_s: Vector3<f64>,
    /// Rotor speeds \[rad/s\], rotor 1 first.
    pub rotor_speed_rad_s: Vec<f64>,
    /// Motor currents \[A\], rotor 1 first.
    pub current_a: Vec<f64>,
}

impl Measurement {
    /// All zeros, for `rotor_count` rotors: a buffer for [`add_noise`] and
    /// `Plant::measure_into` to fill.
    pub fn zeroed(rotor_count: usize) -> Self {
        Self {
            t: 0.0,
            euler_rad: Vector3::zeros(),
            body_rates_rad_s: Vector3::zeros(),
            position_ned_m: Vector3::zeros(),
            velocity_ned_m_s: Vector3::zeros(),
            rotor_speed_rad_s: vec![0.0; rotor_count],
            current_a: vec![0.0; rotor_count],
        }
    }
}

/// The true values a [`Measurement`] is made from.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueSignals<'a> {
    /// Time \[s\].
    pub t: f64,
    /// Euler angles \[rad\].
    pub euler_rad: Vector3<f64>,
    /// Body rates \[rad/s\].
    pub body_rates_rad_s: Vector3<f64>,
    /// Position NED \[m\].
    pub position_ned_m: Vector3<f64>,
    /// Velocity NED \[m/s\].
    pub velocity_ned_m_s: Vector3<f64>,
    /// Rotor speeds \[rad/s\].
    pub rotor_speed_rad_s: &'a [f64],
    /// Motor currents \[A\].
    pub current_a: &'a [f64],
}

fn add_noise3<R: Rng + ?Sized>(v: &mut Vector3<f64>, sigma: f64, rng: &mut R) {
    *v += Vector3::from_fn(|_, _| sigma * rng.sample::<f64, _>(StandardNormal));
}

/// Adds independent Gaussian noise of 1σ `noise × scale` to each signal.
///
/// The same number of normal draws is made whatever the noise level (zero
/// included), so changing `scale` never shifts the RNG stream of what follows.
pub fn measure<R: Rng + ?Sized>(
    truth: &TrueSignals<'_>,
    noise: &SensorNoise,
    scale: f64,
    rng: &mut R,
) -> Measurement {
    let mut m = Measurement {
        t: truth.t,
        euler_rad: truth.euler_rad,
        body_rates_rad_s: truth.body_rates_rad_s,
        position_ned_m: truth.position_ned_m,
        velocity_ned_m_s: truth.velocity_ned_m_s,
        rotor_speed_rad_s: truth.rotor_speed_rad_s.to_vec(),
        current_a: truth.current_a.to_vec(),
    };
    add_noise(&mut m, noise, scale, rng);
    m
}

/// [`measure`] in place: `m` holds the true values and receives the noisy
/// ones, with the same draws in the same order (so a caller can keep one
/// `Measurement` and its buffers for a whole flight).
pub fn add_noise<R: Rng + ?Sized>(
    m: &mut Measurement,
    noise: &SensorNoise,
    scale: f64,
    rng: &mut R,
) {
    add_noise3(
        &mut m.euler_rad,
        noise.attitude_deg.to_radians() * scale,
        rng,
    );
    add_noise3(&mut m.body_rates_rad_s, noise.body_rate_rad_s * scale, rng);
    add_noise3(&mut m.position_ned_m, noise.position_m * scale, rng);
    add_noise3(&mut m.velocity_ned_m_s, noise.velocity_m_s * scale, rng);
    let sigma_w = noise.rotor_speed_rad_s * scale;
    for w in &mut m.rotor_speed_rad_s {
        *w += sigma_w * rng.sample::<f64, _>(StandardNormal);
    }
    let sigma_i = noise.current_a * scale;
    for i in &mut m.current_a {
        *i += sigma_i * rng.sample::<f64, _>(StandardNormal);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn truth<'a>(w: &'a [f64], i: &'a [f64]) -> TrueSignals<'a> {
        TrueSignals {
            t: 1.0,
            euler_rad: Vector3::new(0.1, -0.2, 1.0),
            body_rates_rad_s: Vector3::zeros(),
            position_ned_m: Vector3::new(10.0, 20.0, -50.0),
            velocity_ned_m_s: Vector3::new(12.0, 0.0, 0.0),
            rotor_speed_rad_s: w,
            current_a: i,
        }
    }

    #[test]
    fn zero_noise_is_exact_and_consumes_the_same_draws() {
        let (w, i) = ([200.0; 3], [40.0; 3]);
        let mut a = ChaCha8Rng::seed_from_u64(7);
        let mut b = ChaCha8Rng::seed_from_u64(7);
        let m0 = measure(&truth(&w, &i), &SensorNoise::default(), 0.0, &mut a);
        assert_eq!(m0.position_ned_m, Vector3::new(10.0, 20.0, -50.0));
        assert_eq!(m0.current_a, vec![40.0; 3]);
        let _ = measure(&truth(&w, &i), &SensorNoise::default(), 1.0, &mut b);
        assert_eq!(a.gen::<u64>(), b.gen::<u64>());
    }

    #[test]
    fn position_noise_has_the_stated_sigma() {
        let (w, i) = ([0.0; 1], [0.0; 1]);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = 20_000;
        let mut sum2 = 0.0;
        for _ in 0..n {
            let m = measure(&truth(&w, &i), &SensorNoise::default(), 1.0, &mut rng);
            sum2 += (m.position_ned_m.x - 10.0).powi(2);
        }
        let sigma = (sum2 / n as f64).sqrt();
        // 0.1 m (docs/design-choices.md §2); the estimate's relative s.e. is 1/√(2n) = 0.5 %.
        assert!((sigma - 0.1).abs() < 0.003, "{sigma}");
    }
}
