//! Reading scenario files, with `base = "other.toml"` layering resolved
//! relative to each file's folder.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use gauntlet_engine::control::scenario::{merge_toml, Scenario, BASE_KEY};

/// Deepest chain of `base` files followed before giving up (a cycle).
const MAX_DEPTH: usize = 16;

/// Loads and validates the scenario in `path`.
pub fn load_scenario(path: &Path) -> anyhow::Result<Scenario> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading scenario {}", path.display()))?;
    let table: toml::Table =
        toml::from_str(&text).with_context(|| format!("in scenario {}", path.display()))?;
    if !table.contains_key(BASE_KEY) {
        // No layering: parse the text itself so errors keep their line numbers.
        return Scenario::from_toml_str(&text)
            .with_context(|| format!("in scenario {}", path.display()));
    }
    let merged = resolve(path, table, 0)?;
    Scenario::from_toml_table(merged)
        .with_context(|| format!("in scenario {} (with its base files)", path.display()))
}

fn resolve(path: &Path, mut table: toml::Table, depth: usize) -> anyhow::Result<toml::Table> {
    let Some(base) = table.remove(BASE_KEY) else {
        return Ok(table);
    };
    if depth >= MAX_DEPTH {
        bail!(
            "{}: `base` files nest deeper than {MAX_DEPTH} (a cycle?)",
            path.display()
        );
    }
    let Some(name) = base.as_str() else {
        bail!(
            "{}: `base` must be a file name (a string), got {base}",
            path.display()
        );
    };
    let base_path: PathBuf = path.parent().unwrap_or(Path::new(".")).join(name);
    let text = std::fs::read_to_string(&base_path).with_context(|| {
        format!(
            "reading {} (the base of {})",
            base_path.display(),
            path.display()
        )
    })?;
    let base_table: toml::Table =
        toml::from_str(&text).with_context(|| format!("in scenario {}", base_path.display()))?;
    let mut merged = resolve(&base_path, base_table, depth + 1)?;
    merge_toml(&mut merged, table);
    Ok(merged)
}
