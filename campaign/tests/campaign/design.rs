//! Crossed and cycled variants through the runner and the campaign
//! directory: what the rows say they flew, and how a `campaign.json` written
//! before designs existed is read.

use std::sync::atomic::AtomicBool;

use gauntlet_campaign::parquet_io::read_part;
use gauntlet_campaign::runner::{fly_plan, run_missing, Progress};
use gauntlet_campaign::spec_file::{open_campaign, parse_spec, resolve, SpecFormat};
use gauntlet_campaign::store::{CampaignDir, CampaignMeta, CampaignStatus};
use gauntlet_engine::campaign::spec::Design;

struct Quiet;
impl Progress for Quiet {
    fn tick(&self, _: u64, _: u64) {}
}

const SPEC: &str = r#"name = "crossed"
seed = 11
runs = 6
sampling = "latin_hypercube"

[scenario]
name = "hover"
duration_s = 1.0
trajectory = { kind = "hover", north_m = 0.0, east_m = 0.0, altitude_m = 30.0, yaw_deg = 0.0 }

[dispersions]
mass_scale = { dist = "uniform", low = 0.9, high = 1.1 }

[[variants]]
name = "eso-pd"

[[variants]]
name = "pd"
outer_law = "pd"
"#;

#[test]
fn crossed_rows_pair_up_on_their_sample_and_a_legacy_spec_reads_as_cycled() {
    let tmp = tempfile::tempdir().unwrap();
    let scenarios = tmp.path().join("no-named-scenarios");
    let resolved = resolve(parse_spec(SPEC, SpecFormat::Toml).unwrap(), &scenarios).unwrap();
    let campaign = resolved.campaign;
    assert_eq!(campaign.spec.design, Some(Design::Crossed));
    let meta = CampaignMeta::fresh(
        "c".into(),
        &campaign,
        "inline".into(),
        CampaignStatus::Running,
    );
    let dir = CampaignDir::create(&tmp.path().join("c"), &meta).unwrap();
    run_missing(
        &dir,
        meta,
        &campaign,
        2,
        &AtomicBool::new(false),
        &Quiet,
        &fly_plan,
    )
    .unwrap();
    let mut rows = Vec::new();
    for p in dir.parts().unwrap() {
        rows.extend(read_part(&p).unwrap());
    }
    rows.sort_by_key(|r| r.run_index);
    assert_eq!(rows.len(), 6);
    for pair in rows.chunks(2) {
        let (a, b) = (&pair[0], &pair[1]);
        assert_eq!(a.sample_index, a.run_index / 2);
        assert_eq!((a.sample_index, a.seed), (b.sample_index, b.seed));
        assert_eq!(a.parameters, b.parameters);
        assert_eq!((a.variant.as_str(), b.variant.as_str()), ("eso-pd", "pd"));
    }
    // campaign.json says which design it flew.
    let (_, stored, reopened) = open_campaign(dir.root()).unwrap();
    assert_eq!(stored.spec.design, Some(Design::Crossed));
    assert_eq!(reopened.run(3).sample, 1);

    // A campaign.json from before designs: variants, no `design` — its runs
    // took turns by run index, and it must replay as it flew.
    let mut legacy = stored.clone();
    legacy.spec.design = None;
    let old = tmp.path().join("old");
    std::fs::create_dir_all(old.join("runs")).unwrap();
    std::fs::write(
        old.join("campaign.json"),
        serde_json::to_string_pretty(&legacy).unwrap(),
    )
    .unwrap();
    let text = std::fs::read_to_string(old.join("campaign.json")).unwrap();
    assert!(!text.contains("\"design\""));
    let (_, _, c) = open_campaign(&old).unwrap();
    assert_eq!(c.spec.design, Some(Design::Cycled));
    let r3 = c.run(3);
    assert_eq!((r3.sample, r3.variant.as_str()), (3, "pd"));
}
