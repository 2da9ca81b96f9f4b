//! Issue 19: every row describes the faults the flight had, whatever their
//! source. Expected values are read by hand from the paper's eq. 71:
//! α1 = 0 from 40 s; α3 = 0 and α6 = 1 − 0.01 (t − 90) from 90 s; α14 = α18
//! = 0 and α6 = 0.5 from 140 s; α7 = α11 = 0 and α16 = 0.6 from 180 s.

use gauntlet_engine::faults::FaultEvent;

use crate::support;

/// The rows of `spec` flown into `dir`.
fn fly(spec: &str, dir: &std::path::Path) -> Vec<gauntlet_campaign::row::RunRow> {
    support::fly(spec, dir).1
}

const EQ71_ROTORS: [u32; 8] = [1, 3, 6, 7, 11, 14, 16, 18];
const EQ71_FINAL: [f64; 8] = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.6, 0.0];
const EQ71_ONSETS: [f64; 8] = [40.0, 90.0, 90.0, 180.0, 180.0, 140.0, 180.0, 140.0];

#[test]
fn scenario_faults_alone_fill_the_fault_columns() {
    let dir = tempfile::tempdir().unwrap();
    let rows = fly(
        "name = \"s3\"\nseed = 3\nruns = 4\nscenario = \"paper/s3\"\n\
         [dispersions]\nmass_scale = { dist = \"uniform\", low = 0.95, high = 1.05 }\n",
        dir.path(),
    );
    assert_eq!(rows.len(), 4);
    for r in &rows {
        assert_eq!(r.fault_count, 8, "run {}", r.run_index);
        assert_eq!(r.failed_rotors, EQ71_ROTORS);
        assert_eq!(r.fault_severities, EQ71_FINAL);
        assert_eq!(r.fault_onsets_s, EQ71_ONSETS);
        // Nine events; rotor 6 has the ramp from 90 s, then the 140 s step.
        assert_eq!(r.fault_events.len(), 9);
        let six: Vec<&FaultEvent> = r.fault_events.iter().filter(|e| e.rotor() == 6).collect();
        assert_eq!(
            six,
            [
                &FaultEvent::Ramp {
                    rotor: 6,
                    start_s: 90.0,
                    end_s: 140.0,
                    from: 1.0,
                    to: 0.5
                },
                &FaultEvent::Step {
                    rotor: 6,
                    start_s: 140.0,
                    alpha: 0.5
                },
            ]
        );
    }
}

#[test]
fn dispersed_faults_keep_their_values() {
    let dir = tempfile::tempdir().unwrap();
    // S2 has no eq. 71 faults: the columns are the dispersed ones alone.
    let rows = fly(
        "name = \"s2\"\nseed = 3\nruns = 2\nscenario = \"paper/s2\"\n\
         [faults]\nwhich = { sets = [[5, 2]] }\nseverity = { dist = \"fixed\", value = 0.25 }\n\
         onset_s = { dist = \"fixed\", value = 60.0 }\n",
        dir.path(),
    );
    for r in &rows {
        assert_eq!(
            (r.fault_count, r.failed_rotors.as_slice()),
            (2, &[2, 5][..])
        );
        assert_eq!(r.fault_severities, [0.25, 0.25]);
        assert_eq!(r.fault_onsets_s, [60.0, 60.0]);
        assert_eq!(
            r.fault_events,
            [
                FaultEvent::Step {
                    rotor: 2,
                    start_s: 60.0,
                    alpha: 0.25
                },
                FaultEvent::Step {
                    rotor: 5,
                    start_s: 60.0,
                    alpha: 0.25
                },
            ]
        );
    }
}

#[test]
fn scenario_and_dispersed_faults_merge_the_later_event_deciding() {
    let dir = tempfile::tempdir().unwrap();
    // Eq. 71 kept, plus a total loss of rotors 6 and 9 at 100 s. Rotor 6:
    // ramp from 90 s, the dispersed step to 0 at 100 s, eq. 71's step to 0.5
    // at 140 s — the event that started last decides, so it ends at 0.5.
    let rows = fly(
        "name = \"both\"\nseed = 3\nruns = 2\nscenario = \"paper/s3\"\n\
         [faults]\nscenario_faults = \"keep\"\nwhich = { sets = [[6, 9]] }\n\
         severity = { dist = \"fixed\", value = 0.0 }\nonset_s = { dist = \"fixed\", value = 100.0 }\n",
        dir.path(),
    );
    for r in &rows {
        assert_eq!(r.fault_count, 9);
        assert_eq!(r.failed_rotors, [1, 3, 6, 7, 9, 11, 14, 16, 18]);
        assert_eq!(
            r.fault_severities,
            [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.6, 0.0]
        );
        assert_eq!(
            r.fault_onsets_s,
            [40.0, 90.0, 90.0, 180.0, 100.0, 180.0, 140.0, 180.0, 140.0]
        );
        assert_eq!(r.fault_events.len(), 11);
        let six: Vec<&FaultEvent> = r.fault_events.iter().filter(|e| e.rotor() == 6).collect();
        assert_eq!(six.len(), 3);
        assert_eq!(
            six[1],
            &FaultEvent::Step {
                rotor: 6,
                start_s: 100.0,
                alpha: 0.0
            }
        );
    }
}
