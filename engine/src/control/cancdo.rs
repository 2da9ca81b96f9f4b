//! Inner loop: composite adaptive neural control with disturbance observer
//! (CANCDO, paper §3.1, eqs. 24–39) for x = [φ, θ, ψ, z].
//!
//! Each control period the loop computes the desired virtual control v_c
//! ([`InnerLoop::command`], eq. 36); after allocation and the safety filter
//! the caller reports the virtual control actually applied, v, and the loop
//! advances its observer, modified tracking error and adaptive laws
//! ([`InnerLoop::advance`], eqs. 31–35, 39).

use nalgebra::{Matrix4, Vector3, Vector4};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::config_error::{positive, ConfigError};

/// Inputs of the network at most: ξ = [Φ (3), ω (3), v_B (3), v (4)] (eq. 27).
pub const NN_INPUTS: usize = 13;

/// Inputs of the network without the control v.
const NN_STATE_INPUTS: usize = 9;

/// Which control the network sees as the v of ξ (eq. 27).
///
/// The paper feeds v itself. At a 100 Hz control period that is an algebraic
/// loop v → Ŵᵀμ(ξ(v)) → v through one period's delay, and it limit-cycles:
/// F_T alternates between a low and a high value every period (the motors
/// cannot follow, so the true U alternates with it). With sensor noise v is
/// also the network's noisiest input (it carries the position and rate noise
/// times the gains K). Compared in S3, `none` gives lower NMAUEE(U),
/// RRMSE(Φ) and MAE(z) than `raw` and `motor_lag`, so it is the default, a
/// deviation from eq. 27 (docs/design-choices.md §7 has the figures). Its
/// cost: a state-only network cannot model the control-dependent effect of a
/// fault the allocation ignores, so static allocation (Table 4 SCA) loses the
/// vehicle on some seeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum NetworkControlInput {
    /// ξ = [Φ, ω, v_B]: the network models U as a function of the state only.
    #[default]
    None,
    /// v through a first-order lag of `control_input_lag_s` (the thrust the
    /// motors actually develop): eq. 27 without the algebraic loop.
    MotorLag,
    /// The applied v of the previous period, as eq. 27.
    Raw,
}

/// Gains of the inner loop. Defaults: Table 1, and our values where it is silent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InnerLoopGains {
    /// λ of the sliding surface s = ė + λe (eq. 30). Table 1: 1.
    pub lambda: f64,
    /// λ_s of the observer's filtered error (eq. 31). Table 1: 6.
    pub lambda_s: f64,
    /// k_c, observer feedback (eq. 32). Table 1: 8.
    pub k_c: f64,
    /// k_s, weight of the estimation error in e_c = s_m − k_s s_s
    /// (docs/design-choices.md §3.6). Table 1: 0.6.
    pub k_s: f64,
    /// K = diag(...) of eqs. 33 and 36. Table 1: diag(6, 6, 4, 4).
    pub k: [f64; 4],
    /// Γ, the network's learning rate (eq. 39a). Table 1: 2.
    pub gamma: f64,
    /// k_D, the disturbance observer's rate (eq. 39b). Table 1: 0.3.
    pub k_d: f64,
    /// σ_W of the e-modification (eq. 39a). Not in Table 1 (ours): 0.02. The
    /// weights settle near |μ|/σ_W at most; smaller values let the network
    /// carry more of U (a lower NMAUEE) while the noise-driven leakage still
    /// keeps Ŵ bounded.
    pub sigma_w: f64,
    /// σ_DM of the e-modification (eq. 39b). Not in Table 1 (ours): 0.5; eq.
    /// 39b settles at D̂_M ≈ 1/σ_DM when |e_c| ≫ ε_e, so this bounds D̂_M near 2.
    pub sigma_dm: f64,
    /// ε_e of the tanh smoothing (eq. 38), per channel (φ, θ, ψ, z): the paper
    /// has one scalar and no value (ours: 0.2 on every channel, above the noise
    /// on the attitude channels' e_c, ≈ 0.01 rad/s, so the DO term does not
    /// chatter between ±D̂_M). A larger z value (the z channel's e_c carries
    /// λ_s·k_s times the position noise, ≈ 0.36 m/s at 0.1 m) tracks altitude
    /// better but leaves more of U to the network.
    pub epsilon_e: [f64; 4],
    /// The v the network sees (eq. 27; see [`NetworkControlInput`]). Ours: none.
    pub network_control_input: NetworkControlInput,
    /// Time constant of the `motor_lag` input \[s\] (the motor's, ≈ 0.04 s,
    /// docs/design-choices.md §2).
    pub control_input_lag_s: f64,
    /// N_n, neurons (§4: 30).
    pub neurons: usize,
    /// RBF centres are drawn uniformly in [−c, c] (§4: 1).
    pub center_range: f64,
    /// RBF widths are drawn uniformly in [lo, hi] (§4: [1.1, 2.2]).
    pub width_range: [f64; 2],
}

impl Default for InnerLoopGains {
    fn default() -> Self {
        Self {
            lambda: 1.0,
            lambda_s: 6.0,
            k_c: 8.0,
            k_s: 0.6,
            k: [6.0, 6.0, 4.0, 4.0],
            gamma: 2.0,
            k_d: 0.3,
            sigma_w: 0.02,
            sigma_dm: 0.5,
            epsilon_e: [0.2; 4],
            network_control_input: NetworkControlInput::None,
            control_input_lag_s: 0.04,
            neurons: 30,
            center_range: 1.0,
            width_range: [1.1, 2.2],
        }
    }
}

impl InnerLoopGains {
    /// Checks every gain.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("lambda", self.lambda)?;
        positive("lambda_s", self.lambda_s)?;
        positive("k_c", self.k_c)?;
        positive("k_s", self.k_s)?;
        for (i, k) in self.k.iter().enumerate() {
            positive(&format!("k[{i}]"), *k)?;
        }
        positive("gamma", self.gamma)?;
        positive("k_d", self.k_d)?;
        positive("sigma_w", self.sigma_w)?;
        positive("sigma_dm", self.sigma_dm)?;
        for (i, e) in self.epsilon_e.iter().enumerate() {
            positive(&format!("epsilon_e[{i}]"), *e)?;
        }
        positive("control_input_lag_s", self.control_input_lag_s)?;
        if self.neurons == 0 {
            return Err(ConfigError::new("neurons", "must be at least 1"));
        }
        positive("center_range", self.center_range)?;
        positive("width_range[0]", self.width_range[0])?;
        if !(self.width_range[1] >= self.width_range[0]) {
            return Err(ConfigError::new(
                "width_range",
                "must be [lo, hi] with hi >= lo",
            ));
        }
        Ok(())
    }
}

/// The controller's nominal model (eqs. 25a–b): nominal mass and inertia only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalModel {
    /// m \[kg\].
    pub mass_kg: f64,
    /// I_xx, I_yy, I_zz, I_xz \[kg m²\].
    pub inertia: [f64; 4],
    /// g \[m/s²\].
    pub gravity_m_s2: f64,
}

impl NominalModel {
    /// F(x) of eq. 25a with the fourth row g (docs/design-choices.md §3.5), from Euler rates.
    pub fn f(&self, rates: &Vector4<f64>) -> Vector4<f64> {
        let [ixx, iyy, izz, ixz] = self.inertia;
        let gam = ixx * izz - ixz * ixz;
        let (dphi, dtheta, dpsi) = (rates[0], rates[1], rates[2]);
        Vector4::new(
            ((iyy * izz - izz * izz - ixz * ixz) * dtheta * dpsi
                + ixz * (iyy - ixx - izz) * dphi * dtheta)
                / gam,
            ((izz - ixx) * dphi * dpsi + ixz * (dphi * dphi - dpsi * dpsi)) / iyy,
            ((ixx * ixx - ixx * iyy + ixz * ixz) * dphi * dtheta
                + ixz * (izz + ixx - iyy) * dtheta * dpsi)
                / gam,
            self.gravity_m_s2,
        )
    }

    /// B(x) of eq. 25b (rows φ̈, θ̈, ψ̈, z̈; columns F_T, τ_x, τ_y, τ_z).
    pub fn b(&self, phi: f64, theta: f64) -> Matrix4<f64> {
        let [ixx, iyy, izz, ixz] = self.inertia;
        let gam = ixx * izz - ixz * ixz;
        #[rustfmt::skip]
        let b = Matrix4::new(
            0.0, izz / gam, 0.0, -ixz / gam,
            0.0, 0.0, 1.0 / iyy, 0.0,
            0.0, -ixz / gam, 0.0, ixx / gam,
            -theta.cos() * phi.cos() / self.mass_kg, 0.0, 0.0, 0.0,
        );
        b
    }
}

/// What the inner loop measures each period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InnerMeasurement {
    /// Euler angles φ, θ, ψ \[rad\].
    pub euler_rad: Vector3<f64>,
    /// Body rates p, q, r \[rad/s\].
    pub body_rates_rad_s: Vector3<f64>,
    /// Body-axis velocity \[m/s\] (network input).
    pub velocity_b_m_s: Vector3<f64>,
    /// z (NED) \[m\].
    pub z_m: f64,
    /// ż (NED, positive down) \[m/s\].
    pub z_rate_m_s: f64,
}

impl InnerMeasurement {
    /// x = [φ, θ, ψ, z].
    pub fn x(&self) -> Vector4<f64> {
        Vector4::new(
            self.euler_rad.x,
            self.euler_rad.y,
            self.euler_rad.z,
            self.z_m,
        )
    }

    /// ẋ: Euler rates from body rates through T_Φ (eq. 3), and ż. Eq. 24's
    /// approximation φ̇ ≈ p is kept for the nominal model only.
    pub fn x_dot(&self) -> Vector4<f64> {
        let t = crate::rigid_body::euler_rate_matrix(self.euler_rad.x, self.euler_rad.y);
        let r = t * self.body_rates_rad_s;
        Vector4::new(r.x, r.y, r.z, self.z_rate_m_s)
    }
}

/// The reference x_d with two derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InnerReference {
    /// x_d = [φ_d, θ_d, ψ_d, z_d].
    pub x: Vector4<f64>,
    /// ẋ_d.
    pub x_dot: Vector4<f64>,
    /// ẍ_d.
    pub x_ddot: Vector4<f64>,
}

/// Online z-score normalisation of the network input (§3.1): running mean and
/// variance (Welford), started from prior statistics weighted as `PRIOR_COUNT`
/// samples so the first inputs are already sensibly scaled.
#[derive(Debug, Clone)]
struct ZScore {
    count: f64,
    mean: [f64; NN_INPUTS],
    m2: [f64; NN_INPUTS],
}

const PRIOR_COUNT: f64 = 100.0;

impl ZScore {
    fn new(mean: [f64; NN_INPUTS], std: [f64; NN_INPUTS]) -> Self {
        let mut m2 = [0.0; NN_INPUTS];
        for i in 0..NN_INPUTS {
            m2[i] = std[i] * std[i] * PRIOR_COUNT;
        }
        Self {
            count: PRIOR_COUNT,
            mean,
            m2,
        }
    }

    fn push_and_normalise(&mut self, x: &[f64; NN_INPUTS], out: &mut [f64; NN_INPUTS]) {
        self.count += 1.0;
        for i in 0..NN_INPUTS {
            let d = x[i] - self.mean[i];
            self.mean[i] += d / self.count;
            self.m2[i] += d * (x[i] - self.mean[i]);
            let std = (self.m2[i] / self.count).sqrt().max(1e-9);
            out[i] = (x[i] - self.mean[i]) / std;
        }
    }
}

/// The CANCDO state of one flight.
#[derive(Debug, Clone)]
pub struct InnerLoop {
    gains: InnerLoopGains,
    model: NominalModel,
    /// Inputs in ξ: 13 with v, 9 without.
    input_dim: usize,
    /// RBF centres (ELM: drawn once, fixed), stored input-major:
    /// `input_dim` rows of N_n, so eq. 27's distances advance for all neurons
    /// side by side (independent sums, not one dependent chain per neuron),
    /// each neuron's sum in input order.
    centers_by_input: Vec<f64>,
    /// 1/(2σ_i²) per neuron.
    inv_two_sigma2: Vec<f64>,
    /// Ŵ, row-major N_n × 4 (eq. 26b), starts at zero (§4).
    weights: Vec<f64>,
    /// D̂_M (eq. 37b).
    d_m: Vector4<f64>,
    /// Observer x̂ and its rate (eq. 32).
    x_hat: Vector4<f64>,
    x_hat_dot: Vector4<f64>,
    /// γ of the modified tracking error (eq. 33).
    gamma_mte: Vector4<f64>,
    zscore: ZScore,
    /// Last applied virtual control v.
    v_applied: Vector4<f64>,
    /// The v of ξ ([`NetworkControlInput`]).
    v_network: Vector4<f64>,
    started: bool,
    // Quantities of the current period, kept for `advance`.
    work: Work,
}

#[derive(Debug, Clone, Default)]
struct Work {
    mu: Vec<f64>,
    e_c: Vector4<f64>,
    /// tanh(e_c/ε_e), shared by eqs. 35–36 and 39b.
    tanh_e_c: Vector4<f64>,
    e_dot: Vector4<f64>,
    s_s: Vector4<f64>,
    e_s_dot: Vector4<f64>,
    f: Vector4<f64>,
    b: Matrix4<f64>,
    v_c: Vector4<f64>,
    delta_hat: Vector4<f64>,
    d_hat: Vector4<f64>,
}

/// Wraps an angle difference to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut x = (a + std::f64::consts::PI) % two_pi;
    if x <= 0.0 {
        x += two_pi;
    }
    x - std::f64::consts::PI
}

/// x − y with the yaw component wrapped.
fn diff_x(x: &Vector4<f64>, y: &Vector4<f64>) -> Vector4<f64> {
    let mut d = x - y;
    d[2] = wrap_angle(d[2]);
    d
}

impl InnerLoop {
    /// A fresh inner loop; the ELM centres and widths are drawn from `rng` (§4).
    pub fn new<R: Rng + ?Sized>(gains: &InnerLoopGains, model: NominalModel, rng: &mut R) -> Self {
        let n = gains.neurons;
        let c = gains.center_range;
        let input_dim = match gains.network_control_input {
            NetworkControlInput::None => NN_STATE_INPUTS,
            NetworkControlInput::MotorLag | NetworkControlInput::Raw => NN_INPUTS,
        };
        // Drawn neuron by neuron (centre i is draws i·d … i·d + d − 1), stored
        // input-major.
        let centers: Vec<f64> = (0..n * input_dim).map(|_| rng.gen_range(-c..=c)).collect();
        let centers_by_input = (0..input_dim)
            .flat_map(|k| (0..n).map(move |i| (i, k)))
            .map(|(i, k)| centers[i * input_dim + k])
            .collect();
        let [lo, hi] = gains.width_range;
        let inv_two_sigma2 = (0..n)
            .map(|_| {
                let s: f64 = if hi > lo { rng.gen_range(lo..=hi) } else { lo };
                1.0 / (2.0 * s * s)
            })
            .collect();
        let w_hover = model.mass_kg * model.gravity_m_s2;
        // Prior z-score statistics from the nominal envelope (ours): attitude 0.1 rad,
        // yaw 2 rad, rates 0.1 rad/s, body speed 6 m/s, F_T = m g ± 10 %, torques ± 200 N m.
        let mean = [
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 6.0, 0.0, 0.0, w_hover, 0.0, 0.0, 0.0,
        ];
        let std = [
            0.1,
            0.1,
            2.0,
            0.1,
            0.1,
            0.1,
            6.0,
            3.0,
            2.0,
            0.1 * w_hover,
            200.0,
            200.0,
            200.0,
        ];
        Self {
            gains: gains.clone(),
            model,
            input_dim,
            centers_by_input,
            inv_two_sigma2,
            weights: vec![0.0; n * 4],
            d_m: Vector4::zeros(),
            x_hat: Vector4::zeros(),
            x_hat_dot: Vector4::zeros(),
            gamma_mte: Vector4::zeros(),
            zscore: ZScore::new(mean, std),
            v_applied: Vector4::new(w_hover, 0.0, 0.0, 0.0),
            v_network: Vector4::new(w_hover, 0.0, 0.0, 0.0),
            started: false,
            work: Work {
                mu: vec![0.0; n],
                ..Work::default()
            },
        }
    }

    /// The nominal model.
    pub fn model(&self) -> &NominalModel {
        &self.model
    }

    crate::isa::kernel! {
        /// Eq. 36: the desired virtual control v_c = [F_T, τ_x, τ_y, τ_z]. A
        /// kernel of [`crate::isa`] (the widest vectors the CPU has, the same bits).
        pub fn command / command_wide => command_portable(
            &mut self,
            m: &InnerMeasurement,
            r: &InnerReference,
        ) -> Vector4<f64>
    }

    /// [`Self::command`] as written, for whichever build inlines it.
    #[inline(always)]
    fn command_portable(&mut self, m: &InnerMeasurement, r: &InnerReference) -> Vector4<f64> {
        let g = &self.gains;
        let x = m.x();
        let x_dot = m.x_dot();
        if !self.started {
            self.x_hat = x;
            self.x_hat_dot = x_dot;
            self.started = true;
        }
        // Eq. 30: tracking error and sliding surface.
        let e = diff_x(&x, &r.x);
        let e_dot = x_dot - r.x_dot;
        let s = e_dot + g.lambda * e;
        // Eq. 31: observer error and its filtered form.
        let e_s = diff_x(&self.x_hat, &x);
        let e_s_dot = self.x_hat_dot - x_dot;
        let s_s = e_s_dot + g.lambda_s * e_s;
        // Eq. 34 and docs/design-choices.md §3.6: e_c = s_m − k_s s_s.
        let s_m = s - self.gamma_mte;
        let e_c = s_m - g.k_s * s_s;
        // Eq. 27 on the z-scored input ξ = [Φ, ω, v_B, v]; the RBFs read its
        // first `input_dim` entries (v only when the network is given one).
        let raw = [
            m.euler_rad.x,
            m.euler_rad.y,
            m.euler_rad.z,
            m.body_rates_rad_s.x,
            m.body_rates_rad_s.y,
            m.body_rates_rad_s.z,
            m.velocity_b_m_s.x,
            m.velocity_b_m_s.y,
            m.velocity_b_m_s.z,
            self.v_network[0],
            self.v_network[1],
            self.v_network[2],
            self.v_network[3],
        ];
        let mut xi = [0.0; NN_INPUTS];
        self.zscore.push_and_normalise(&raw, &mut xi);
        // Eq. 27's squared distances ‖ξ − c_i‖², into `mu`: input by input
        // across the neurons (each neuron's sum in input order).
        let n = g.neurons;
        let mu = &mut self.work.mu[..n];
        let (first, rest) = self.centers_by_input.split_at(n);
        for (m, &c) in mu.iter_mut().zip(first) {
            let t = xi[0] - c;
            *m = t * t;
        }
        for (row, &x) in rest.chunks_exact(n).zip(&xi[1..self.input_dim]) {
            for (m, &c) in mu.iter_mut().zip(row) {
                let t = x - c;
                *m += t * t;
            }
        }
        let mut delta_hat = Vector4::zeros();
        for ((m, &inv), w) in mu
            .iter_mut()
            .zip(&self.inv_two_sigma2)
            .zip(self.weights.chunks_exact(4))
        {
            *m = (-*m * inv).exp();
            for k in 0..4 {
                delta_hat[k] += w[k] * *m; // eq. 26b: Ŵᵀμ
            }
        }
        // Remark 3.1: tanh in place of sign in eqs. 35–36 (and 39b, in `advance`).
        let tanh_e_c = Vector4::from_fn(|i, _| (e_c[i] / g.epsilon_e[i]).tanh());
        let d_hat = self.d_m.component_mul(&tanh_e_c);
        let f = self.model.f(&x_dot);
        let b = self.model.b(m.euler_rad.x, m.euler_rad.y);
        let k = Vector4::from(g.k);
        // Eq. 36.
        let rhs = r.x_ddot - f - delta_hat - d_hat - g.lambda * e_dot - k.component_mul(&s);
        let v_c = b.try_inverse().map(|bi| bi * rhs).unwrap_or(self.v_applied);
        self.work.e_c = e_c;
        self.work.tanh_e_c = tanh_e_c;
        self.work.e_dot = e_dot;
        self.work.s_s = s_s;
        self.work.e_s_dot = e_s_dot;
        self.work.f = f;
        self.work.b = b;
        self.work.v_c = v_c;
        self.work.delta_hat = delta_hat;
        self.work.d_hat = d_hat;
        v_c
    }

    crate::isa::kernel! {
        /// Advances the observer, MTE and adaptive laws over `dt` with the virtual
        /// control `v` actually applied (after allocation limits and the safety
        /// filter). A kernel of [`crate::isa`].
        pub fn advance / advance_wide => advance_portable(&mut self, v: &Vector4<f64>, dt: f64)
    }

    /// [`Self::advance`] as written, for whichever build inlines it.
    #[inline(always)]
    fn advance_portable(&mut self, v: &Vector4<f64>, dt: f64) {
        let g = &self.gains;
        let w = &self.work;
        let k = Vector4::from(g.k);
        // Eq. 33: γ̇ = −Kγ + B(v − v_c).
        let gamma_dot = -k.component_mul(&self.gamma_mte) + w.b * (v - w.v_c);
        // Eq. 32 (second-order observer): ẍ̂ = F + B v + Δ̂ + D̂ − k_c s_s − λ_s ė_s.
        let x_hat_ddot =
            w.f + w.b * v + w.delta_hat + w.d_hat - g.k_c * w.s_s - g.lambda_s * w.e_s_dot;
        self.gamma_mte += dt * gamma_dot;
        self.x_hat_dot += dt * x_hat_ddot;
        self.x_hat += dt * self.x_hat_dot;
        self.x_hat[2] = wrap_angle(self.x_hat[2]);
        // Eq. 39a: Ŵ̇ = Γ(μ e_cᵀ − σ_W |e_c|ᵀ ⊙ Ŵ), column j scaled by |e_c,j|.
        let rate = dt * g.gamma;
        let leak = w.e_c.map(|e| g.sigma_w * e.abs());
        for (row, &mu) in self.weights.chunks_exact_mut(4).zip(&w.mu) {
            for j in 0..4 {
                row[j] += rate * (mu * w.e_c[j] - leak[j] * row[j]);
            }
        }
        // Eq. 39b: D̂̇_M = k_D(e_c ⊙ tanh(e_c/ε_e) − σ_DM |e_c| ⊙ D̂_M), with the
        // tanh `command` formed from the same e_c.
        for j in 0..4 {
            let ec = w.e_c[j];
            self.d_m[j] += dt * g.k_d * (ec * w.tanh_e_c[j] - g.sigma_dm * ec.abs() * self.d_m[j]);
        }
        self.v_network = match g.network_control_input {
            NetworkControlInput::None => self.v_network,
            NetworkControlInput::MotorLag => {
                let a = dt / (g.control_input_lag_s + dt);
                self.v_network + a * (v - self.v_network)
            }
            NetworkControlInput::Raw => *v,
        };
        self.v_applied = *v;
    }

    /// B(x) of eq. 25b at the attitude the current period's command measured.
    pub fn input_matrix(&self) -> Matrix4<f64> {
        self.work.b
    }

    /// Û = Ŵᵀμ + D̂_M ⊙ tanh(e_c/ε_e) of the current period (eq. 74c).
    pub fn uncertainty_estimate(&self) -> Vector4<f64> {
        self.work.delta_hat + self.work.d_hat
    }

    /// Ŵ (row-major N_n × 4).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// D̂_M.
    pub fn disturbance_bound(&self) -> Vector4<f64> {
        self.d_m
    }

    /// e_c of the current period.
    pub fn composite_error(&self) -> Vector4<f64> {
        self.work.e_c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn model() -> NominalModel {
        NominalModel {
            mass_kg: 450.0,
            inertia: [780.0, 790.0, 1200.0, 14.0],
            gravity_m_s2: 9.80665,
        }
    }

    #[test]
    fn b_inverts_to_hover_thrust() {
        // Hover: ẍ_d = 0, F = [0, 0, 0, g] → v_c = B⁻¹(−F) gives F_T = m g and zero torques.
        let m = model();
        let v = m.b(0.0, 0.0).try_inverse().unwrap() * (-m.f(&Vector4::zeros()));
        assert!((v - Vector4::new(450.0 * 9.80665, 0.0, 0.0, 0.0)).norm() < 1e-9);
    }

    #[test]
    fn f_matches_euler_equations() {
        // F rows 1–3 are J⁻¹(−ω × Jω) with J₁₃ = +I_xz (vehicle.rs), at ω = Euler rates.
        let m = model();
        let w = Vector3::new(0.2, -0.1, 0.3);
        let j = nalgebra::Matrix3::new(780.0, 0.0, 14.0, 0.0, 790.0, 0.0, 14.0, 0.0, 1200.0);
        let expected = j.try_inverse().unwrap() * (-w.cross(&(j * w)));
        let f = m.f(&Vector4::new(w.x, w.y, w.z, 0.0));
        assert!((Vector3::new(f[0], f[1], f[2]) - expected).norm() < 1e-12);
    }

    #[test]
    fn zero_error_update_only_decays_by_the_e_modification() {
        // With e_c = 0 eq. 39 gives Ŵ̇ = 0 and D̂̇_M = 0; with e_c ≠ 0 and μ = 0 (a
        // neuron far from the input) Ŵ decays at exactly −Γ σ_W |e_c| Ŵ.
        let gains = InnerLoopGains::default();
        let mut l = InnerLoop::new(
            &gains,
            model(),
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
        );
        l.weights.iter_mut().for_each(|w| *w = 0.5);
        l.d_m = Vector4::repeat(0.2);
        l.work.mu = vec![0.0; gains.neurons];
        l.work.e_c = Vector4::zeros();
        l.work.b = l.model.b(0.0, 0.0);
        l.advance(&Vector4::zeros(), 0.01);
        assert!(l.weights.iter().all(|&w| w == 0.5));
        assert_eq!(l.d_m, Vector4::repeat(0.2));
        let e_c = Vector4::new(0.1, -0.2, 0.0, 0.4);
        l.work.e_c = e_c;
        l.advance(&Vector4::zeros(), 0.01);
        for j in 0..4 {
            let expected = 0.5 * (1.0 - 0.01 * 2.0 * 0.02 * e_c[j].abs());
            assert!((l.weights[j] - expected).abs() < 1e-15, "column {j}");
        }
    }

    #[test]
    fn command_and_advance_kernel_builds_agree_bit_for_bit() {
        // `crate::isa`: the AVX2 builds of the two kernels against the portable
        // ones over 2000 periods of random measurements and references, the
        // applied control differing from the command (input limits, eq. 33).
        if !crate::isa::wide_vectors() {
            eprintln!("this CPU has no AVX2: only the portable build exists here");
            return;
        }
        use rand::Rng;
        let gains = InnerLoopGains::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut portable = InnerLoop::new(&gains, model(), &mut rng);
        let mut wide = portable.clone();
        let mut r3 = |s: f64| Vector3::from_fn(|_, _| s * (rng.gen::<f64>() - 0.5));
        for k in 0..2000 {
            let m = InnerMeasurement {
                euler_rad: r3(0.3),
                body_rates_rad_s: r3(0.2),
                velocity_b_m_s: r3(20.0),
                z_m: -100.0 + r3(2.0).x,
                z_rate_m_s: r3(1.0).y,
            };
            let r = InnerReference {
                x: Vector4::new(r3(0.2).x, r3(0.2).y, r3(0.5).z, -100.0),
                x_dot: Vector4::new(r3(0.1).x, r3(0.1).y, 0.0, r3(1.0).z),
                x_ddot: Vector4::new(r3(0.1).x, r3(0.1).y, 0.0, 0.0),
            };
            let v_p = portable.command_portable(&m, &r);
            // SAFETY: `wide_vectors()` checked above.
            let v_w = unsafe { wide.command_wide(&m, &r) };
            assert_eq!(
                format!("{v_w:?}"),
                format!("{v_p:?}"),
                "command, period {k}"
            );
            let v = v_p.component_mul(&Vector4::new(0.9, 1.0, 0.8, 1.0));
            portable.advance_portable(&v, 0.01);
            // SAFETY: as above.
            unsafe { wide.advance_wide(&v, 0.01) };
            assert_eq!(
                format!("{wide:?}"),
                format!("{portable:?}"),
                "advance, period {k}"
            );
        }
    }

    #[test]
    fn wrap_angle_by_hand() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.1) + 0.1).abs() < 1e-15);
        assert!((wrap_angle(2.0 * std::f64::consts::PI + 0.3) - 0.3).abs() < 1e-12);
    }
}
