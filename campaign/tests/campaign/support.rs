//! Flying a spec into a fresh campaign directory and reading its rows back.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use gauntlet_campaign::parquet_io::read_part;
use gauntlet_campaign::row::RunRow;
use gauntlet_campaign::runner::{fly_plan, run_missing, Progress};
use gauntlet_campaign::spec_file::{parse_spec, resolve, SpecFormat};
use gauntlet_campaign::store::{CampaignDir, CampaignMeta, CampaignStatus};

struct Quiet;
impl Progress for Quiet {
    fn tick(&self, _: u64, _: u64) {}
}

/// The repository's scenarios (`paper/s3` and the others).
pub fn scenarios() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../campaigns")
}

/// Flies `spec` (TOML) on two threads into `<dir>/c`; the directory and its
/// rows by run index.
pub fn fly(spec: &str, dir: &Path) -> (CampaignDir, Vec<RunRow>) {
    let resolved = resolve(parse_spec(spec, SpecFormat::Toml).unwrap(), &scenarios()).unwrap();
    let meta = CampaignMeta::fresh(
        "c".into(),
        &resolved.campaign,
        resolved.scenario_source.clone(),
        CampaignStatus::Running,
    );
    let d = CampaignDir::create(&dir.join("c"), &meta).unwrap();
    run_missing(
        &d,
        meta,
        &resolved.campaign,
        2,
        &AtomicBool::new(false),
        &Quiet,
        &fly_plan,
    )
    .unwrap();
    let mut rows = Vec::new();
    for part in d.parts().unwrap() {
        rows.extend(read_part(&part).unwrap());
    }
    rows.sort_by_key(|r| r.run_index);
    (d, rows)
}
