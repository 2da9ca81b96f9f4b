//! Crossed and cycled variants through the runner and the campaign
//! directory: what the rows say they flew, and how a `campaign.json` written
//! before designs existed is read.

use gauntlet_campaign::spec_file::open_campaign;
use gauntlet_engine::campaign::spec::Design;

use crate::support;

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
    let (dir, rows) = support::fly(SPEC, tmp.path());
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
    assert_eq!(reopened.spec.design, Some(Design::Crossed));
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
