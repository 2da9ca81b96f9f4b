//! Loading the vehicle and plant settings the commands fly.

use std::path::Path;

use anyhow::Context;
use gauntlet_engine::plant::{Plant, PlantConfig};
use gauntlet_engine::vehicle::{Vehicle, VehicleParams};

/// The vehicle in `path` (TOML, any subset of fields), or the default vehicle (docs/design-choices.md §2).
pub fn load_vehicle(path: Option<&Path>) -> anyhow::Result<Vehicle> {
    let params = match path {
        None => VehicleParams::default(),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("reading vehicle file {}", p.display()))?;
            VehicleParams::from_toml_str(&text)
                .with_context(|| format!("in vehicle file {}", p.display()))?
        }
    };
    Ok(Vehicle::new(params)?)
}

/// A plant for the vehicle in `path` with `config`.
pub fn load_plant(path: Option<&Path>, config: PlantConfig) -> anyhow::Result<Plant> {
    Ok(Plant::new(load_vehicle(path)?, config)?)
}
