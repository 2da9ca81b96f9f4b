//! A scenario: everything one flight needs — the nominal vehicle, how the real
//! one differs from it, the environment, the controller variant and gains, the
//! safety limits, the trajectory and the plant settings. Read from TOML.

use serde::{Deserialize, Serialize};

use crate::config_error::{finite, non_negative, positive, ConfigError};
use crate::control::allocation::{AllocationMode, Saturation};
use crate::control::cancdo::InnerLoopGains;
use crate::control::fdd::FddConfig;
use crate::control::navigation::NavigationConfig;
use crate::control::outer::{OuterLaw, OuterLoopGains};
use crate::control::safety::SafetyConfig;
use crate::control::trajectory::{TrajectorySpec, PAPER_LOOP_DURATION_S};
use crate::plant::{Environment, PlantConfig};
use crate::vehicle::VehicleParams;

/// One flight's full definition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Short name (`s3`).
    pub name: String,
    /// What it is for.
    pub description: String,
    /// Flight length \[s\].
    pub duration_s: f64,
    /// The nominal vehicle: what the controller's model believes (the defaults
    /// of docs/design-choices.md §2).
    pub vehicle: VehicleParams,
    /// How the flown vehicle differs from the nominal one (§4: up to ±20 %).
    pub uncertainty: Uncertainty,
    /// Wind, torques and faults.
    pub environment: Environment,
    /// Sensor noise level.
    pub sensors: SensorSettings,
    /// Controller variant, gains and rates.
    pub controller: ControllerConfig,
    /// Barrier limits and the safety filter switch.
    pub safety: SafetyConfig,
    /// The reference trajectory.
    pub trajectory: TrajectorySpec,
    /// Integration step and envelope.
    pub plant: PlantConfig,
}

/// Scale factors from the nominal vehicle to the flown one (plant only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Uncertainty {
    /// Flown mass / nominal mass.
    pub mass_scale: f64,
    /// Flown I_xx / nominal (I_xz scales with √(I_xx I_zz) scales, keeping J positive definite).
    pub ixx_scale: f64,
    /// Flown I_yy / nominal.
    pub iyy_scale: f64,
    /// Flown I_zz / nominal.
    pub izz_scale: f64,
    /// CoG offset of the flown vehicle, body FRD \[m\].
    pub cog_offset_m: [f64; 3],
}

impl Default for Uncertainty {
    fn default() -> Self {
        Self {
            mass_scale: 1.0,
            ixx_scale: 1.0,
            iyy_scale: 1.0,
            izz_scale: 1.0,
            cog_offset_m: [0.0; 3],
        }
    }
}

/// Sensor settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSettings {
    /// Multiplier on the vehicle's sensor noise (0 = perfect sensors).
    pub noise_scale: f64,
}

impl Default for SensorSettings {
    fn default() -> Self {
        Self { noise_scale: 1.0 }
    }
}

/// Controller variant, gains and loop rates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Outer-loop law (Table 3).
    pub outer_law: OuterLaw,
    /// Control allocation (Table 4).
    pub allocation: AllocationMode,
    /// What the allocation gives up when v is out of reach (ours,
    /// docs/design-choices.md §7): "least_squares" (default),
    /// "redistribute", "attitude_first" or "airmode". Left out of the
    /// serialised scenario at the default.
    #[serde(skip_serializing_if = "Saturation::is_default")]
    pub allocation_saturation: Saturation,
    /// Inner-loop gains (Table 1).
    pub inner: InnerLoopGains,
    /// Outer-loop gains (Table 1).
    pub outer: OuterLoopGains,
    /// FDD settings (Table 1's λ_m, λ_f).
    pub fdd: FddConfig,
    /// The vertical navigation filter before the inner loop (ours, navigation.rs).
    pub navigation: NavigationConfig,
    /// Inner loop, FDD and safety filter rate \[Hz\] (docs/design-choices.md §2: 100).
    pub inner_rate_hz: f64,
    /// Outer loop rate \[Hz\] (docs/design-choices.md §2: 50).
    pub outer_rate_hz: f64,
    /// Lowest rotor thrust the allocator commands \[N\].
    pub min_rotor_thrust_n: f64,
    /// Highest rotor thrust the allocator commands, as a fraction of the
    /// motor's current-limited steady thrust (docs/design-choices.md §2:
    /// f_max ≈ 589 N).
    pub max_rotor_thrust_fraction: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            outer_law: OuterLaw::EsoPd,
            allocation: AllocationMode::Dynamic,
            allocation_saturation: Saturation::default(),
            inner: InnerLoopGains::default(),
            outer: OuterLoopGains::default(),
            fdd: FddConfig::default(),
            navigation: NavigationConfig::default(),
            inner_rate_hz: 100.0,
            outer_rate_hz: 50.0,
            min_rotor_thrust_n: 0.0,
            max_rotor_thrust_fraction: 0.95,
        }
    }
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "default".into(),
            description: String::new(),
            duration_s: PAPER_LOOP_DURATION_S,
            vehicle: VehicleParams::default(),
            uncertainty: Uncertainty::default(),
            environment: Environment::default(),
            sensors: SensorSettings::default(),
            controller: ControllerConfig::default(),
            safety: SafetyConfig::default(),
            trajectory: TrajectorySpec::default(),
            plant: PlantConfig::default(),
        }
    }
}

impl Scenario {
    /// Parses TOML (unknown fields refused; toml's message gives the line) and validates.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let s: Self =
            toml::from_str(text).map_err(|e| ConfigError::new("scenario file", e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// Checks every part; the error names the field by its dotted path.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("duration_s", self.duration_s)?;
        self.vehicle.validate().map_err(|e| e.within("vehicle"))?;
        self.uncertainty
            .validate()
            .map_err(|e| e.within("uncertainty"))?;
        self.flown_vehicle()
            .validate()
            .map_err(|e| e.within("uncertainty"))?;
        self.environment
            .validate(self.vehicle.rotor_count())
            .map_err(|e| e.within("environment"))?;
        non_negative("sensors.noise_scale", self.sensors.noise_scale)?;
        self.controller
            .validate()
            .map_err(|e| e.within("controller"))?;
        self.safety.validate().map_err(|e| e.within("safety"))?;
        self.trajectory
            .validate()
            .map_err(|e| e.within("trajectory"))?;
        self.plant.validate().map_err(|e| e.within("plant"))?;
        let inner_dt = 1.0 / self.controller.inner_rate_hz;
        let ratio = inner_dt / self.plant.dt_s;
        if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 {
            return Err(ConfigError::new(
                "controller.inner_rate_hz",
                format!(
                    "its period must be a whole multiple of plant.dt_s ({} s)",
                    self.plant.dt_s
                ),
            ));
        }
        let outer_ratio = self.controller.inner_rate_hz / self.controller.outer_rate_hz;
        if outer_ratio < 1.0 - 1e-9 || (outer_ratio - outer_ratio.round()).abs() > 1e-6 {
            return Err(ConfigError::new(
                "controller.outer_rate_hz",
                "must divide inner_rate_hz a whole number of times",
            ));
        }
        Ok(())
    }

    /// The vehicle actually flown: nominal × uncertainty.
    pub fn flown_vehicle(&self) -> VehicleParams {
        let mut v = self.vehicle.clone();
        let u = &self.uncertainty;
        v.mass_kg *= u.mass_scale;
        v.inertia.ixx_kg_m2 *= u.ixx_scale;
        v.inertia.iyy_kg_m2 *= u.iyy_scale;
        v.inertia.izz_kg_m2 *= u.izz_scale;
        v.inertia.ixz_kg_m2 *= (u.ixx_scale * u.izz_scale).sqrt();
        for k in 0..3 {
            v.cog_offset_m[k] += u.cog_offset_m[k];
        }
        v
    }
}

impl Uncertainty {
    fn validate(&self) -> Result<(), ConfigError> {
        positive("mass_scale", self.mass_scale)?;
        positive("ixx_scale", self.ixx_scale)?;
        positive("iyy_scale", self.iyy_scale)?;
        positive("izz_scale", self.izz_scale)?;
        for k in 0..3 {
            finite(&format!("cog_offset_m[{k}]"), self.cog_offset_m[k])?;
        }
        Ok(())
    }
}

impl ControllerConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.inner.validate().map_err(|e| e.within("inner"))?;
        self.outer.validate().map_err(|e| e.within("outer"))?;
        self.fdd.validate().map_err(|e| e.within("fdd"))?;
        self.navigation
            .validate()
            .map_err(|e| e.within("navigation"))?;
        positive("inner_rate_hz", self.inner_rate_hz)?;
        positive("outer_rate_hz", self.outer_rate_hz)?;
        non_negative("min_rotor_thrust_n", self.min_rotor_thrust_n)?;
        positive("max_rotor_thrust_fraction", self.max_rotor_thrust_fraction)?;
        if self.max_rotor_thrust_fraction > 1.0 {
            return Err(ConfigError::new(
                "max_rotor_thrust_fraction",
                "must be in (0, 1]",
            ));
        }
        Ok(())
    }
}

/// Key naming the file a scenario builds on (resolved by the caller, relative
/// to the scenario's own file).
pub const BASE_KEY: &str = "base";

/// Deepest chain of `base` files followed (a longer one is taken for a cycle).
const MAX_BASE_DEPTH: usize = 16;

fn resolve_base(
    path: &std::path::Path,
    mut table: toml::Table,
    read: &dyn Fn(&std::path::Path) -> std::io::Result<String>,
    depth: usize,
) -> Result<toml::Table, ConfigError> {
    let shown = path.display().to_string();
    let Some(base) = table.remove(BASE_KEY) else {
        return Ok(table);
    };
    if depth >= MAX_BASE_DEPTH {
        return Err(ConfigError::new(
            format!("{shown}: base"),
            format!("files nest deeper than {MAX_BASE_DEPTH} (a cycle?)"),
        ));
    }
    let Some(name) = base.as_str() else {
        return Err(ConfigError::new(
            format!("{shown}: base"),
            format!("must be a file name (a string), got {base}"),
        ));
    };
    let base_path = path
        .parent()
        .unwrap_or(std::path::Path::new("."))
        .join(name);
    let base_shown = base_path.display().to_string();
    let text = read(&base_path).map_err(|e| {
        ConfigError::new(
            format!("{shown}: base"),
            format!("cannot read {base_shown}: {e}"),
        )
    })?;
    let base_table: toml::Table =
        toml::from_str(&text).map_err(|e| ConfigError::new(base_shown, e.to_string()))?;
    let mut merged = resolve_base(&base_path, base_table, read, depth + 1)?;
    merge_toml(&mut merged, table);
    Ok(merged)
}

/// Overlays `over` on `base`: tables merge key by key (recursively), anything
/// else — numbers, strings, arrays such as fault lists — is replaced.
pub fn merge_toml(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_toml(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

impl Scenario {
    /// Loads the scenario file `path`, following `base = "other.toml"` (relative
    /// to each file's folder, at most 16 deep) and overlaying each file on its
    /// base. `read` does the I/O, so this stays pure and testable. Errors name
    /// the file; a file without a base keeps toml's line numbers.
    pub fn load_layered(
        path: &std::path::Path,
        read: &dyn Fn(&std::path::Path) -> std::io::Result<String>,
    ) -> Result<Self, ConfigError> {
        let shown = path.display().to_string();
        let text = read(path).map_err(|e| {
            ConfigError::new(shown.clone(), format!("cannot read the scenario: {e}"))
        })?;
        let table: toml::Table =
            toml::from_str(&text).map_err(|e| ConfigError::new(shown.clone(), e.to_string()))?;
        if !table.contains_key(BASE_KEY) {
            return Self::from_toml_str(&text).map_err(|e| e.within(&shown));
        }
        let merged = resolve_base(path, table, read, 0)?;
        Self::from_toml_table(merged).map_err(|e| e.within(&shown))
    }

    /// Builds and validates a scenario from a merged TOML table (no `base` key left).
    pub fn from_toml_table(table: toml::Table) -> Result<Self, ConfigError> {
        let s: Self = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::new("", e.to_string()))?;
        s.validate()?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_overrides_scalars_and_keeps_siblings() {
        let mut base: toml::Table = toml::from_str("a = 1\n[t]\nx = 1\ny = 2\n").unwrap();
        let over: toml::Table = toml::from_str("[t]\ny = 3\nz = 4\n").unwrap();
        merge_toml(&mut base, over);
        assert_eq!(base["a"].as_integer(), Some(1));
        assert_eq!(base["t"]["x"].as_integer(), Some(1));
        assert_eq!(base["t"]["y"].as_integer(), Some(3));
        assert_eq!(base["t"]["z"].as_integer(), Some(4));
    }

    #[test]
    fn bad_scenarios_name_the_field() {
        let e = Scenario::from_toml_str("duration_s = -1.0").unwrap_err();
        assert_eq!(e.field, "duration_s");
        let e = Scenario::from_toml_str("[uncertainty]\nmass_scale = 0.0").unwrap_err();
        assert_eq!(e.field, "uncertainty.mass_scale");
        let e = Scenario::from_toml_str("[controller]\ninner_rate_hz = 150.0").unwrap_err();
        assert_eq!(e.field, "controller.inner_rate_hz");
        let e = Scenario::from_toml_str("[[environment.faults.events]]\nkind = \"step\"\nrotor = 20\nstart_s = 1.0\nalpha = 0.0").unwrap_err();
        assert_eq!(e.field, "environment.faults.events[0].rotor");
        let e = Scenario::from_toml_str("[controller]\nouter_law = \"lqr\"").unwrap_err();
        assert!(
            e.message.contains("lqr") && e.message.contains("line 2"),
            "{e}"
        );
    }

    #[test]
    fn layered_files_overlay_their_base() {
        let read = |p: &std::path::Path| -> std::io::Result<String> {
            match p.file_name().and_then(|n| n.to_str()) {
                Some("a.toml") => {
                    Ok("name = \"a\"\nduration_s = 10.0\n[uncertainty]\nmass_scale = 1.1\n".into())
                }
                Some("b.toml") => {
                    Ok("base = \"a.toml\"\nname = \"b\"\n[uncertainty]\nixx_scale = 0.9\n".into())
                }
                Some("loop.toml") => Ok("base = \"loop.toml\"\n".into()),
                _ => Err(std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "no such file",
                )),
            }
        };
        let s = Scenario::load_layered(std::path::Path::new("dir/b.toml"), &read).unwrap();
        assert_eq!((s.name.as_str(), s.duration_s), ("b", 10.0));
        assert_eq!(
            (s.uncertainty.mass_scale, s.uncertainty.ixx_scale),
            (1.1, 0.9)
        );
        let e = Scenario::load_layered(std::path::Path::new("dir/loop.toml"), &read).unwrap_err();
        assert!(e.message.contains("cycle"), "{e}");
        let e =
            Scenario::load_layered(std::path::Path::new("dir/missing.toml"), &read).unwrap_err();
        assert!(e.message.contains("cannot read"), "{e}");
    }

    #[test]
    fn flown_vehicle_applies_the_scales() {
        let s =
            Scenario::from_toml_str("[uncertainty]\nmass_scale = 1.2\nixx_scale = 0.8\n").unwrap();
        let v = s.flown_vehicle();
        assert!((v.mass_kg - 540.0).abs() < 1e-9);
        assert!((v.inertia.ixx_kg_m2 - 624.0).abs() < 1e-9);
        assert!((v.inertia.iyy_kg_m2 - 790.0).abs() < 1e-9);
    }
}
