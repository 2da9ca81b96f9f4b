//! Reading scenario files from disk (layering with `base = "..."` is the engine's).

use std::path::Path;

use gauntlet_engine::control::scenario::Scenario;

/// Loads and validates the scenario in `path`, following its `base` files.
pub fn load_scenario(path: &Path) -> anyhow::Result<Scenario> {
    Ok(Scenario::load_layered(path, &|p| {
        std::fs::read_to_string(p)
    })?)
}
