//! Vehicle parameters (docs/design-choices.md §2) and the immutable vehicle every run shares.
//!
//! [`VehicleParams`] is what a user writes (TOML, SI units, degrees only in
//! `_deg` fields); [`Vehicle`] is the validated, derived form the physics uses:
//! rotor positions relative to the CoG (eq. 6), the inertia tensor and its
//! inverse, the hover coefficients b_s and d_s of eq. 16.

use nalgebra::{Cholesky, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::config_error::{finite, non_negative, positive, ConfigError};

/// Everything that defines the airframe, its rotors, motors and sensors.
///
/// Defaults are the Volocopter-2X-class values of docs/design-choices.md §2; a
/// TOML file may override any subset of fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Free-form name, shown in reports.
    pub name: String,
    /// Total mass m \[kg\] (MTOW: 290 empty + 160 payload).
    pub mass_kg: f64,
    /// Inertia tensor about the CoG in body axes.
    pub inertia: Inertia,
    /// CoG position relative to the geometric reference point, body FRD \[m\];
    /// rotor arms (eq. 6) are measured from the reference point.
    pub cog_offset_m: [f64; 3],
    /// Rotor layout.
    pub geometry: Geometry,
    /// Propeller aerodynamics (eqs. 16–19) and the rods under each rotor (eq. 9).
    pub rotor: RotorParams,
    /// BLDC motor (eqs. 21–23).
    pub motor: MotorParams,
    /// Airframe drag areas (eq. 9).
    pub body_drag: BodyDrag,
    /// Air density ρ \[kg/m³\].
    pub air_density_kg_m3: f64,
    /// Gravitational acceleration g \[m/s²\].
    pub gravity_m_s2: f64,
    /// Sensor noise, 1σ (docs/design-choices.md §2, est).
    pub sensors: SensorNoise,
}

/// Inertia tensor entries \[kg m²\]. `ixz_kg_m2` is the (1,3) element of J, the
/// sign convention eq. 25 implies (B₁₄ = −I_xz/(I_xx I_zz − I_xz²)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Inertia {
    /// I_xx \[kg m²\] (component build-up, est).
    pub ixx_kg_m2: f64,
    /// I_yy \[kg m²\].
    pub iyy_kg_m2: f64,
    /// I_zz \[kg m²\].
    pub izz_kg_m2: f64,
    /// I_xz \[kg m²\].
    pub ixz_kg_m2: f64,
}

/// Rotor layout: rings of rotors around the reference point (eq. 6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Geometry {
    /// h_r: rotor plane above the CoG \[m\] (est).
    pub rotor_plane_above_cog_m: f64,
    /// h_b: rotor plane above the skid bottom \[m\], used for ground contact and
    /// ground effect (est).
    pub rotor_plane_above_skids_m: f64,
    /// Rings, numbered in order: the first ring's rotors are 1..n₁, and so on.
    /// A ring of one rotor places a rotor anywhere.
    pub rings: Vec<Ring>,
    /// Spin directions ε_j (±1) per rotor; empty means ε_j = (−1)^j (docs/design-choices.md §1).
    pub spins: Vec<i8>,
}

/// `count` rotors at arm length `arm_m`, azimuths β_j = first + spacing·k.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ring {
    /// Number of rotors on the ring.
    pub count: usize,
    /// Arm length ℓ_j from the reference point \[m\].
    pub arm_m: f64,
    /// β of the ring's first rotor, from the nose toward the right \[deg\].
    pub first_azimuth_deg: f64,
    /// β step between neighbours \[deg\].
    pub spacing_deg: f64,
}

/// Propeller (T-MOTOR NS47x18 fit of eq. 17) and rod parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RotorParams {
    /// Propeller radius R_p \[m\] (47 in).
    pub radius_m: f64,
    /// Eq. 17a: C_f = cf0 + cf_mu2 μ² + cf_lambda λ. Eq. 19's c1, c2, c3 are
    /// cf0, cf_lambda, cf_mu2 (docs/design-choices.md §3.1).
    pub cf0: f64,
    /// Eq. 17a μ² coefficient.
    pub cf_mu2: f64,
    /// Eq. 17a λ coefficient.
    pub cf_lambda: f64,
    /// Eq. 17b: C_τ = ctau0 + ctau_mu2 μ² + ctau_lambda2 λ² + ctau_lambda λ.
    pub ctau0: f64,
    /// Eq. 17b μ² coefficient.
    pub ctau_mu2: f64,
    /// Eq. 17b λ² coefficient.
    pub ctau_lambda2: f64,
    /// Eq. 17b λ coefficient.
    pub ctau_lambda: f64,
    /// Eq. 17c: C_H = ch_mu μ + ch_lambda_mu λ μ.
    pub ch_mu: f64,
    /// Eq. 17c λμ coefficient.
    pub ch_lambda_mu: f64,
    /// Below this speed a rotor makes no force (docs/design-choices.md §3.3) \[rad/s\].
    pub min_speed_rad_s: f64,
    /// C_D,rod of each rod under a rotor (eq. 9, est).
    pub rod_drag_coefficient: f64,
    /// S_rod, reference area of one rod \[m²\] (est).
    pub rod_area_m2: f64,
    /// Rods under each rotor (eq. 9: three).
    pub rods_per_rotor: u32,
}

/// BLDC motor and battery (eqs. 21–23).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorParams {
    /// Torque constant K_t \[N m/A\] (43 KV class, est).
    pub kt_nm_per_a: f64,
    /// Back-EMF constant K_e \[V s/rad\]; equal to K_t in SI (docs/design-choices.md §3.4).
    pub ke_v_s_per_rad: f64,
    /// Armature resistance R_a \[Ω\] (est).
    pub resistance_ohm: f64,
    /// Viscous damping B_m \[N m s\] (est).
    pub damping_nm_s: f64,
    /// Rotor + propeller axial inertia I_R \[kg m²\] (est).
    pub rotor_inertia_kg_m2: f64,
    /// Current limit I_max \[A\] (est).
    pub max_current_a: f64,
    /// Battery voltage V_b \[V\] (est).
    pub battery_voltage_v: f64,
}

/// C_D S products of the airframe along body axes \[m²\] (eq. 9, est).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyDrag {
    /// C_Dx S_x \[m²\].
    pub cd_s_x_m2: f64,
    /// C_Dy S_y \[m²\].
    pub cd_s_y_m2: f64,
    /// C_Dz S_z \[m²\].
    pub cd_s_z_m2: f64,
}

/// Sensor noise standard deviations (docs/design-choices.md §2, est).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoise {
    /// Euler angles \[deg\].
    pub attitude_deg: f64,
    /// Body rates \[rad/s\].
    pub body_rate_rad_s: f64,
    /// Position \[m\].
    pub position_m: f64,
    /// Velocity \[m/s\].
    pub velocity_m_s: f64,
    /// Rotor speed \[rad/s\].
    pub rotor_speed_rad_s: f64,
    /// Motor current \[A\].
    pub current_a: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            name: "volocopter-2x-class".into(),
            mass_kg: 450.0,
            inertia: Inertia::default(),
            cog_offset_m: [0.0; 3],
            geometry: Geometry::default(),
            rotor: RotorParams::default(),
            motor: MotorParams::default(),
            body_drag: BodyDrag::default(),
            air_density_kg_m3: 1.225,
            gravity_m_s2: 9.80665,
            sensors: SensorNoise::default(),
        }
    }
}

impl Default for Inertia {
    fn default() -> Self {
        Self {
            ixx_kg_m2: 780.0,
            iyy_kg_m2: 790.0,
            izz_kg_m2: 1200.0,
            ixz_kg_m2: 14.0,
        }
    }
}

impl Default for Geometry {
    fn default() -> Self {
        Self {
            rotor_plane_above_cog_m: 0.92,
            rotor_plane_above_skids_m: 2.0,
            rings: vec![
                // Outer ring: ℓ = (9.15 m span − 1.8 m)/2, β_j = 15° + 30°(j−1), j = 1..12.
                Ring {
                    count: 12,
                    arm_m: 3.675,
                    first_azimuth_deg: 15.0,
                    spacing_deg: 30.0,
                },
                // Inner ring: ℓ = 1.95 m, β_j = 60°(j−13), j = 13..18.
                Ring {
                    count: 6,
                    arm_m: 1.95,
                    first_azimuth_deg: 0.0,
                    spacing_deg: 60.0,
                },
            ],
            spins: Vec::new(),
        }
    }
}

impl Default for RotorParams {
    fn default() -> Self {
        Self {
            radius_m: 0.5969,
            cf0: 0.0386,
            cf_mu2: 0.0705,
            cf_lambda: -0.182,
            ctau0: 0.00077,
            ctau_mu2: 0.00118,
            ctau_lambda2: -0.148,
            ctau_lambda: 0.031,
            ch_mu: 0.00236,
            ch_lambda_mu: 0.0546,
            min_speed_rad_s: 10.0,
            rod_drag_coefficient: 1.2,
            rod_area_m2: 0.027,
            rods_per_rotor: 3,
        }
    }
}

impl Default for MotorParams {
    fn default() -> Self {
        Self {
            kt_nm_per_a: 0.2221,
            ke_v_s_per_rad: 0.2221,
            resistance_ohm: 0.05,
            damping_nm_s: 1e-3,
            rotor_inertia_kg_m2: 0.045,
            max_current_a: 150.0,
            battery_voltage_v: 88.8,
        }
    }
}

impl Default for BodyDrag {
    fn default() -> Self {
        Self {
            cd_s_x_m2: 1.1,
            cd_s_y_m2: 1.9,
            cd_s_z_m2: 4.0,
        }
    }
}

impl Default for SensorNoise {
    fn default() -> Self {
        Self {
            attitude_deg: 0.1,
            body_rate_rad_s: 0.005,
            position_m: 0.1,
            velocity_m_s: 0.05,
            rotor_speed_rad_s: 0.5,
            current_a: 0.2,
        }
    }
}

/// Fewest rotors a vehicle may have: four independent controls (F_T, τ_x, τ_y, τ_z).
pub const MIN_ROTORS: usize = 4;

impl VehicleParams {
    /// Parses a TOML document (any subset of fields; the rest keep their defaults)
    /// and validates it. Parse errors carry toml's line and column.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let params: Self =
            toml::from_str(text).map_err(|e| ConfigError::new("vehicle file", e.to_string()))?;
        params.validate()?;
        Ok(params)
    }

    /// Checks every field; the error names the first bad one and what is allowed.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("mass_kg", self.mass_kg)?;
        self.inertia.validate().map_err(|e| e.within("inertia"))?;
        for (k, c) in self.cog_offset_m.iter().enumerate() {
            finite(&format!("cog_offset_m[{k}]"), *c)?;
        }
        self.geometry.validate().map_err(|e| e.within("geometry"))?;
        self.rotor.validate().map_err(|e| e.within("rotor"))?;
        self.motor.validate().map_err(|e| e.within("motor"))?;
        let d = &self.body_drag;
        non_negative("body_drag.cd_s_x_m2", d.cd_s_x_m2)?;
        non_negative("body_drag.cd_s_y_m2", d.cd_s_y_m2)?;
        non_negative("body_drag.cd_s_z_m2", d.cd_s_z_m2)?;
        positive("air_density_kg_m3", self.air_density_kg_m3)?;
        positive("gravity_m_s2", self.gravity_m_s2)?;
        let s = &self.sensors;
        for (name, v) in [
            ("attitude_deg", s.attitude_deg),
            ("body_rate_rad_s", s.body_rate_rad_s),
            ("position_m", s.position_m),
            ("velocity_m_s", s.velocity_m_s),
            ("rotor_speed_rad_s", s.rotor_speed_rad_s),
            ("current_a", s.current_a),
        ] {
            non_negative(&format!("sensors.{name}"), v)?;
        }
        Ok(())
    }

    /// The inertia tensor J (eq. 1c), with I_xz in the (1,3) and (3,1) entries.
    pub fn inertia_matrix(&self) -> Matrix3<f64> {
        let i = &self.inertia;
        Matrix3::new(
            i.ixx_kg_m2,
            0.0,
            i.ixz_kg_m2, //
            0.0,
            i.iyy_kg_m2,
            0.0, //
            i.ixz_kg_m2,
            0.0,
            i.izz_kg_m2,
        )
    }

    /// Number of rotors N_R.
    pub fn rotor_count(&self) -> usize {
        self.geometry.rings.iter().map(|r| r.count).sum()
    }
}

impl Inertia {
    fn validate(&self) -> Result<(), ConfigError> {
        positive("ixx_kg_m2", self.ixx_kg_m2)?;
        positive("iyy_kg_m2", self.iyy_kg_m2)?;
        positive("izz_kg_m2", self.izz_kg_m2)?;
        finite("ixz_kg_m2", self.ixz_kg_m2)?;
        let det_xz = self.ixx_kg_m2 * self.izz_kg_m2 - self.ixz_kg_m2 * self.ixz_kg_m2;
        if det_xz <= 0.0 {
            return Err(ConfigError::new(
                "ixz_kg_m2",
                format!(
                    "the inertia tensor must be positive definite: need ixz² < ixx·izz, got ixz = {} with ixx·izz = {}",
                    self.ixz_kg_m2,
                    self.ixx_kg_m2 * self.izz_kg_m2
                ),
            ));
        }
        Ok(())
    }
}

impl Geometry {
    fn validate(&self) -> Result<(), ConfigError> {
        finite("rotor_plane_above_cog_m", self.rotor_plane_above_cog_m)?;
        positive("rotor_plane_above_skids_m", self.rotor_plane_above_skids_m)?;
        for (k, ring) in self.rings.iter().enumerate() {
            let f = |name: &str| format!("rings[{k}].{name}");
            if ring.count == 0 {
                return Err(ConfigError::new(f("count"), "must be at least 1"));
            }
            positive(&f("arm_m"), ring.arm_m)?;
            finite(&f("first_azimuth_deg"), ring.first_azimuth_deg)?;
            finite(&f("spacing_deg"), ring.spacing_deg)?;
        }
        let n: usize = self.rings.iter().map(|r| r.count).sum();
        if n < MIN_ROTORS {
            return Err(ConfigError::new(
                "rings",
                format!("a vehicle needs at least {MIN_ROTORS} rotors, these rings give {n}"),
            ));
        }
        if !self.spins.is_empty() {
            if self.spins.len() != n {
                return Err(ConfigError::new(
                    "spins",
                    format!(
                        "needs one entry per rotor ({n}) or none, got {}",
                        self.spins.len()
                    ),
                ));
            }
            if let Some(k) = self.spins.iter().position(|&s| s != 1 && s != -1) {
                return Err(ConfigError::new(format!("spins[{k}]"), "must be +1 or -1"));
            }
        }
        Ok(())
    }
}

impl RotorParams {
    fn validate(&self) -> Result<(), ConfigError> {
        positive("radius_m", self.radius_m)?;
        positive("cf0", self.cf0)?;
        for (name, v) in [
            ("cf_mu2", self.cf_mu2),
            ("cf_lambda", self.cf_lambda),
            ("ctau0", self.ctau0),
            ("ctau_mu2", self.ctau_mu2),
            ("ctau_lambda2", self.ctau_lambda2),
            ("ctau_lambda", self.ctau_lambda),
            ("ch_mu", self.ch_mu),
            ("ch_lambda_mu", self.ch_lambda_mu),
        ] {
            finite(name, v)?;
        }
        if self.cf_lambda >= 0.0 {
            return Err(ConfigError::new(
                "cf_lambda",
                format!(
                    "must be < 0 (more inflow, less thrust) for eq. 19 to have a root, got {}",
                    self.cf_lambda
                ),
            ));
        }
        non_negative("min_speed_rad_s", self.min_speed_rad_s)?;
        non_negative("rod_drag_coefficient", self.rod_drag_coefficient)?;
        non_negative("rod_area_m2", self.rod_area_m2)?;
        Ok(())
    }
}

impl MotorParams {
    fn validate(&self) -> Result<(), ConfigError> {
        positive("kt_nm_per_a", self.kt_nm_per_a)?;
        positive("ke_v_s_per_rad", self.ke_v_s_per_rad)?;
        positive("resistance_ohm", self.resistance_ohm)?;
        non_negative("damping_nm_s", self.damping_nm_s)?;
        positive("rotor_inertia_kg_m2", self.rotor_inertia_kg_m2)?;
        positive("max_current_a", self.max_current_a)?;
        positive("battery_voltage_v", self.battery_voltage_v)?;
        Ok(())
    }
}

/// One rotor's fixed geometry, relative to the CoG.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorGeometry {
    /// Arm length ℓ_j from the reference point \[m\].
    pub arm_m: f64,
    /// Azimuth β_j \[rad\].
    pub azimuth_rad: f64,
    /// ε_j = ±1 (eq. 11).
    pub spin: f64,
    /// s_RjB: hub position relative to the CoG, body FRD (eq. 6, minus the CoG offset) \[m\].
    pub position_b: Vector3<f64>,
}

/// A validated vehicle with its derived quantities. Immutable; shared by every
/// run of a campaign (each run owns only its state).
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// The parameters it was built from.
    pub params: VehicleParams,
    /// Rotors in the paper's order 1..N_R (index 0 is rotor 1).
    pub rotors: Vec<RotorGeometry>,
    /// Inertia tensor J \[kg m²\].
    pub inertia: Matrix3<f64>,
    /// J⁻¹.
    pub inertia_inv: Matrix3<f64>,
    /// ½ρπR⁴ \[kg/m\·m³\]: f = (½ρπR⁴) C_f ω² (eq. 16a).
    pub disc_force_factor: f64,
    /// ½ρπR⁵: τ = (½ρπR⁵) C_τ ω² (eq. 16c).
    pub disc_torque_factor: f64,
    /// Hover thrust coefficient b_s = ½ρπR⁴C_f at the static inflow \[N s²\].
    pub b_hover: f64,
    /// Hover drag coefficient d_s = ½ρπR⁵C_τ at the static inflow \[N m s²\].
    pub d_hover: f64,
    /// Static-hover induced inflow ratio λ_i (eq. 19 with λ_c = μ = 0).
    pub lambda_i_hover: f64,
    /// `rotors`' hub positions, one array per axis, for the vectorised rotor
    /// loads (derived once here; the vehicle is immutable).
    pub(crate) hubs: HubLanes,
}

/// Hub positions s_RjB (eq. 6) as structure of arrays: x, y, z, N_R each.
#[derive(Debug, Clone)]
pub(crate) struct HubLanes {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
}

impl Vehicle {
    /// Validates `params` and derives the vehicle.
    pub fn new(params: VehicleParams) -> Result<Self, ConfigError> {
        params.validate()?;
        let n = params.rotor_count();
        let h_r = params.geometry.rotor_plane_above_cog_m;
        let cog = Vector3::from(params.cog_offset_m);
        let mut rotors = Vec::with_capacity(n);
        for ring in &params.geometry.rings {
            for k in 0..ring.count {
                let j = rotors.len() + 1; // the paper's 1-based rotor number
                let beta = (ring.first_azimuth_deg + ring.spacing_deg * k as f64).to_radians();
                let spin = match params.geometry.spins.get(j - 1) {
                    Some(&s) => f64::from(s),
                    None => {
                        if j % 2 == 0 {
                            1.0
                        } else {
                            -1.0
                        }
                    } // ε_j = (−1)^j
                };
                // Eq. 6: [ℓ cos β, ℓ sin β, −h_r], shifted to the CoG.
                let position_b =
                    Vector3::new(ring.arm_m * beta.cos(), ring.arm_m * beta.sin(), -h_r) - cog;
                rotors.push(RotorGeometry {
                    arm_m: ring.arm_m,
                    azimuth_rad: beta,
                    spin,
                    position_b,
                });
            }
        }
        let inertia = params.inertia_matrix();
        let inertia_inv = Cholesky::new(inertia)
            .ok_or_else(|| {
                ConfigError::new("inertia", "the inertia tensor must be positive definite")
            })?
            .inverse();
        let rho = params.air_density_kg_m3;
        let r = params.rotor.radius_m;
        let disc_force_factor = 0.5 * rho * std::f64::consts::PI * r.powi(4);
        let disc_torque_factor = disc_force_factor * r;
        let lambda_i_hover = crate::rotor::static_inflow(&params.rotor);
        let cf = params.rotor.cf0 + params.rotor.cf_lambda * lambda_i_hover;
        let ctau = params.rotor.ctau0
            + params.rotor.ctau_lambda2 * lambda_i_hover * lambda_i_hover
            + params.rotor.ctau_lambda * lambda_i_hover;
        let hubs = HubLanes {
            x: rotors.iter().map(|r| r.position_b.x).collect(),
            y: rotors.iter().map(|r| r.position_b.y).collect(),
            z: rotors.iter().map(|r| r.position_b.z).collect(),
        };
        Ok(Self {
            rotors,
            hubs,
            inertia,
            inertia_inv,
            disc_force_factor,
            disc_torque_factor,
            b_hover: disc_force_factor * cf,
            d_hover: disc_torque_factor * ctau,
            lambda_i_hover,
            params,
        })
    }

    /// Number of rotors N_R.
    pub fn rotor_count(&self) -> usize {
        self.rotors.len()
    }

    /// Weight m g \[N\].
    pub fn weight_n(&self) -> f64 {
        self.params.mass_kg * self.params.gravity_m_s2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_layout_matches_design_md() {
        let v = Vehicle::new(VehicleParams::default()).unwrap();
        assert_eq!(v.rotor_count(), 18);
        // Rotor 1: β = 15°, ℓ = 3.675; rotor 13: β = 0, ℓ = 1.95; ε_1 = −1, ε_2 = +1.
        assert!((v.rotors[0].azimuth_rad - 15f64.to_radians()).abs() < 1e-12);
        assert!((v.rotors[12].position_b.x - 1.95).abs() < 1e-12);
        assert_eq!(v.rotors[0].spin, -1.0);
        assert_eq!(v.rotors[1].spin, 1.0);
        assert!((v.rotors[5].position_b.z + 0.92).abs() < 1e-12);
        // Nine rotors spin each way: no net yaw at equal speeds.
        assert_eq!(v.rotors.iter().map(|r| r.spin).sum::<f64>(), 0.0);
    }

    #[test]
    fn hover_coefficients_match_design_md() {
        let v = Vehicle::new(VehicleParams::default()).unwrap();
        // docs/design-choices.md §2: b_s = 5.957e-3, d_s = 3.336e-4, λ_i = 0.0781.
        assert!(
            (v.b_hover / 5.957e-3 - 1.0).abs() < 2e-3,
            "b = {}",
            v.b_hover
        );
        assert!(
            (v.d_hover / 3.336e-4 - 1.0).abs() < 3e-3,
            "d = {}",
            v.d_hover
        );
        assert!((v.lambda_i_hover - 0.0781).abs() < 1e-4);
    }

    #[test]
    fn inertia_inverse_is_inverse() {
        let v = Vehicle::new(VehicleParams::default()).unwrap();
        let id = v.inertia * v.inertia_inv;
        assert!((id - Matrix3::identity()).norm() < 1e-12);
    }
}
