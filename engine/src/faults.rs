//! Actuator faults as data (eq. 72): per-rotor effectiveness α_j(t) scaling the
//! rotor's thrust, drag torque and horizontal force, and stuck throttles.

use serde::{Deserialize, Serialize};

use crate::config_error::{finite, ConfigError};

/// One scheduled fault on one rotor (rotors numbered 1..N_R as the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultEvent {
    /// α_j jumps to `alpha` at `start_s` and stays there.
    Step {
        /// Rotor number, 1-based.
        rotor: usize,
        /// Onset \[s\].
        start_s: f64,
        /// Effectiveness after the onset, in \[0, 1\].
        alpha: f64,
    },
    /// α_j goes linearly from `from` at `start_s` to `to` at `end_s`, then holds `to`.
    Ramp {
        /// Rotor number, 1-based.
        rotor: usize,
        /// Ramp start \[s\].
        start_s: f64,
        /// Ramp end \[s\], after `start_s`.
        end_s: f64,
        /// α at the start, in \[0, 1\].
        from: f64,
        /// α at the end and after, in \[0, 1\].
        to: f64,
    },
    /// The motor's throttle freezes at `throttle` from `start_s` on, whatever is commanded.
    Stuck {
        /// Rotor number, 1-based.
        rotor: usize,
        /// Onset \[s\].
        start_s: f64,
        /// Frozen throttle σ, in \[0, 1\].
        throttle: f64,
    },
}

impl FaultEvent {
    /// The rotor this event affects (1-based).
    pub fn rotor(&self) -> usize {
        match *self {
            Self::Step { rotor, .. } | Self::Ramp { rotor, .. } | Self::Stuck { rotor, .. } => {
                rotor
            }
        }
    }

    /// When the event starts \[s\].
    pub fn start_s(&self) -> f64 {
        match *self {
            Self::Step { start_s, .. }
            | Self::Ramp { start_s, .. }
            | Self::Stuck { start_s, .. } => start_s,
        }
    }
}

/// A list of fault events. For each rotor, the event that started last (at or
/// before t) decides α_j(t); before any event α_j = 1 and the throttle is free.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSchedule {
    /// The events, in any order.
    #[serde(default)]
    pub events: Vec<FaultEvent>,
}

impl FaultSchedule {
    /// The paper's eq. 71 written as a schedule.
    pub fn paper_eq71() -> Self {
        use FaultEvent::{Ramp, Step};
        Self {
            events: vec![
                Step {
                    rotor: 1,
                    start_s: 40.0,
                    alpha: 0.0,
                },
                Step {
                    rotor: 3,
                    start_s: 90.0,
                    alpha: 0.0,
                },
                // α_6 = 1 − 0.01(t − 90) from 90 s, which reaches 0.5 at 140 s ...
                Ramp {
                    rotor: 6,
                    start_s: 90.0,
                    end_s: 140.0,
                    from: 1.0,
                    to: 0.5,
                },
                Step {
                    rotor: 14,
                    start_s: 140.0,
                    alpha: 0.0,
                },
                Step {
                    rotor: 18,
                    start_s: 140.0,
                    alpha: 0.0,
                },
                // ... where eq. 71 sets it to 0.5 and holds it.
                Step {
                    rotor: 6,
                    start_s: 140.0,
                    alpha: 0.5,
                },
                Step {
                    rotor: 7,
                    start_s: 180.0,
                    alpha: 0.0,
                },
                Step {
                    rotor: 11,
                    start_s: 180.0,
                    alpha: 0.0,
                },
                Step {
                    rotor: 16,
                    start_s: 180.0,
                    alpha: 0.6,
                },
            ],
        }
    }

    /// Checks rotor numbers against `rotor_count` and every value's range.
    pub fn validate(&self, rotor_count: usize) -> Result<(), ConfigError> {
        for (k, e) in self.events.iter().enumerate() {
            let f = |name: &str| format!("events[{k}].{name}");
            let in_unit = |name: &str, v: f64| -> Result<(), ConfigError> {
                finite(&f(name), v)?;
                if (0.0..=1.0).contains(&v) {
                    Ok(())
                } else {
                    Err(ConfigError::new(
                        f(name),
                        format!("must be in [0, 1], got {v}"),
                    ))
                }
            };
            if e.rotor() < 1 || e.rotor() > rotor_count {
                return Err(ConfigError::new(
                    f("rotor"),
                    format!(
                        "must be a rotor number in 1..={rotor_count}, got {}",
                        e.rotor()
                    ),
                ));
            }
            finite(&f("start_s"), e.start_s())?;
            match *e {
                FaultEvent::Step { alpha, .. } => in_unit("alpha", alpha)?,
                FaultEvent::Ramp {
                    start_s,
                    end_s,
                    from,
                    to,
                    ..
                } => {
                    finite(&f("end_s"), end_s)?;
                    if end_s <= start_s {
                        return Err(ConfigError::new(
                            f("end_s"),
                            format!("must be after start_s ({start_s}), got {end_s}"),
                        ));
                    }
                    in_unit("from", from)?;
                    in_unit("to", to)?;
                }
                FaultEvent::Stuck { throttle, .. } => in_unit("throttle", throttle)?,
            }
        }
        Ok(())
    }

    /// Effectiveness α_j(t) of rotor `rotor` (1-based), eq. 72.
    pub fn alpha(&self, rotor: usize, t: f64) -> f64 {
        let mut latest: Option<&FaultEvent> = None;
        for e in &self.events {
            if e.rotor() == rotor && e.start_s() <= t && !matches!(e, FaultEvent::Stuck { .. }) {
                if latest.map_or(true, |l| e.start_s() >= l.start_s()) {
                    latest = Some(e);
                }
            }
        }
        match latest {
            None => 1.0,
            Some(FaultEvent::Step { alpha, .. }) => *alpha,
            Some(FaultEvent::Ramp {
                start_s,
                end_s,
                from,
                to,
                ..
            }) => {
                let s = ((t - start_s) / (end_s - start_s)).clamp(0.0, 1.0);
                from + (to - from) * s
            }
            Some(FaultEvent::Stuck { .. }) => unreachable!("stuck events are filtered out above"),
        }
    }

    /// The frozen throttle of rotor `rotor` at t, if a stuck fault has begun.
    pub fn stuck_throttle(&self, rotor: usize, t: f64) -> Option<f64> {
        self.events
            .iter()
            .filter_map(|e| match *e {
                FaultEvent::Stuck {
                    rotor: r,
                    start_s,
                    throttle,
                } if r == rotor && start_s <= t => Some((start_s, throttle)),
                _ => None,
            })
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, throttle)| throttle)
    }

    /// Fills `alpha` (one per rotor) with α_j(t), in one pass over the events.
    pub fn alphas_into(&self, t: f64, alpha: &mut [f64]) {
        alpha.fill(1.0);
        if self.events.is_empty() {
            return;
        }
        // Start time of the event that currently decides each rotor.
        let mut deciding = [f64::NEG_INFINITY; 64];
        for e in &self.events {
            let j = e.rotor().wrapping_sub(1);
            if j >= alpha.len() || e.start_s() > t || matches!(e, FaultEvent::Stuck { .. }) {
                continue;
            }
            if j >= deciding.len() {
                alpha[j] = self.alpha(j + 1, t); // more rotors than the fast path holds
                continue;
            }
            if e.start_s() >= deciding[j] {
                deciding[j] = e.start_s();
                alpha[j] = match *e {
                    FaultEvent::Step { alpha, .. } => alpha,
                    FaultEvent::Ramp {
                        start_s,
                        end_s,
                        from,
                        to,
                        ..
                    } => from + (to - from) * ((t - start_s) / (end_s - start_s)).clamp(0.0, 1.0),
                    FaultEvent::Stuck { .. } => unreachable!("skipped above"),
                };
            }
        }
    }

    /// Replaces commanded throttles of stuck rotors by their frozen values.
    pub fn apply_stuck(&self, t: f64, throttle: &mut [f64]) {
        for e in &self.events {
            if let FaultEvent::Stuck { rotor, .. } = *e {
                if let (Some(v), Some(slot)) =
                    (self.stuck_throttle(rotor, t), throttle.get_mut(rotor - 1))
                {
                    *slot = v;
                }
            }
        }
    }
}

/// One faulted rotor of a flown schedule (see [`FaultSchedule::flown`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RotorFault {
    /// Rotor number, 1-based.
    pub rotor: usize,
    /// Start of its earliest event \[s\].
    pub first_onset_s: f64,
    /// α_j at the flight's planned end, by the schedule's rule (eq. 72): the
    /// effectiveness it finished the flight with. A stuck throttle is not a loss
    /// of effectiveness, so a rotor that is only stuck reads 1.0 here (see
    /// `stuck_throttle`); a ramp still under way at the end reads its α there.
    pub final_alpha: f64,
    /// The throttle it was frozen at by the end, if a stuck event had begun.
    pub stuck_throttle: Option<f64>,
}

/// The faults a flight had: every rotor with an event that started by the
/// planned end, and those events. Events starting after the planned end are
/// not part of the flight and are left out (of both lists).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlownFaults {
    /// The faulted rotors, ascending.
    pub rotors: Vec<RotorFault>,
    /// Their events, by rotor, then start; events of one rotor starting at
    /// the same instant keep the schedule's order (the last of them decides α).
    pub events: Vec<FaultEvent>,
}

impl FlownFaults {
    /// Number of distinct faulted rotors.
    pub fn count(&self) -> usize {
        self.rotors.len()
    }

    /// The faulted rotors (1-based), ascending.
    pub fn failed_rotors(&self) -> Vec<usize> {
        self.rotors.iter().map(|r| r.rotor).collect()
    }

    /// Each faulted rotor's α at the planned end, rotor order.
    pub fn final_alphas(&self) -> Vec<f64> {
        self.rotors.iter().map(|r| r.final_alpha).collect()
    }

    /// Each faulted rotor's first onset \[s\], rotor order.
    pub fn first_onsets_s(&self) -> Vec<f64> {
        self.rotors.iter().map(|r| r.first_onset_s).collect()
    }
}

impl FaultSchedule {
    /// What a flight planned to end at `end_s` (the scenario's `duration_s`)
    /// flies of this schedule: the events starting at or before `end_s`, and
    /// per rotor its first onset, its α_j(end_s) and its stuck throttle.
    pub fn flown(&self, end_s: f64) -> FlownFaults {
        let mut events: Vec<FaultEvent> = self
            .events
            .iter()
            .filter(|e| e.start_s() <= end_s)
            .cloned()
            .collect();
        // Stable: same-rotor events at one instant keep their order.
        events.sort_by(|a, b| {
            a.rotor()
                .cmp(&b.rotor())
                .then(a.start_s().total_cmp(&b.start_s()))
        });
        let mut rotors: Vec<RotorFault> = Vec::new();
        for e in &events {
            if rotors.last().map_or(true, |r| r.rotor != e.rotor()) {
                rotors.push(RotorFault {
                    rotor: e.rotor(),
                    first_onset_s: e.start_s(),
                    final_alpha: self.alpha(e.rotor(), end_s),
                    stuck_throttle: self.stuck_throttle(e.rotor(), end_s),
                });
            }
        }
        FlownFaults { rotors, events }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq71_values_by_hand() {
        let s = FaultSchedule::paper_eq71();
        assert_eq!(s.alpha(1, 39.99), 1.0);
        assert_eq!(s.alpha(1, 40.0), 0.0);
        assert_eq!(s.alpha(6, 89.0), 1.0);
        // α_6 = 1 − 0.01(t − 90): 0.8 at 110 s.
        assert!((s.alpha(6, 110.0) - 0.8).abs() < 1e-12);
        assert_eq!(s.alpha(6, 150.0), 0.5);
        assert_eq!(s.alpha(14, 141.0), 0.0);
        assert_eq!(s.alpha(16, 179.0), 1.0);
        assert_eq!(s.alpha(16, 200.0), 0.6);
        assert_eq!(s.alpha(2, 200.0), 1.0);
        assert!(s.validate(18).is_ok());
    }

    #[test]
    fn alphas_into_agrees_with_alpha() {
        let s = FaultSchedule::paper_eq71();
        let mut a = [0.0; 18];
        for k in 0..2300 {
            let t = k as f64 * 0.1;
            s.alphas_into(t, &mut a);
            for j in 0..18 {
                assert_eq!(a[j], s.alpha(j + 1, t), "rotor {} at {t}", j + 1);
            }
        }
    }

    #[test]
    fn stuck_throttle_overrides_the_command() {
        let s = FaultSchedule {
            events: vec![FaultEvent::Stuck {
                rotor: 2,
                start_s: 5.0,
                throttle: 0.3,
            }],
        };
        let mut th = [0.5; 4];
        s.apply_stuck(4.0, &mut th);
        assert_eq!(th, [0.5; 4]);
        s.apply_stuck(5.0, &mut th);
        assert_eq!(th, [0.5, 0.3, 0.5, 0.5]);
        assert_eq!(
            s.alpha(2, 10.0),
            1.0,
            "a stuck throttle is not a loss of effectiveness"
        );
    }

    #[test]
    fn bad_events_name_the_field() {
        let s = FaultSchedule {
            events: vec![FaultEvent::Step {
                rotor: 19,
                start_s: 1.0,
                alpha: 0.0,
            }],
        };
        assert_eq!(s.validate(18).unwrap_err().field, "events[0].rotor");
        let s = FaultSchedule {
            events: vec![FaultEvent::Ramp {
                rotor: 1,
                start_s: 5.0,
                end_s: 5.0,
                from: 1.0,
                to: 0.0,
            }],
        };
        assert_eq!(s.validate(18).unwrap_err().field, "events[0].end_s");
        let s = FaultSchedule {
            events: vec![FaultEvent::Step {
                rotor: 1,
                start_s: 1.0,
                alpha: 1.5,
            }],
        };
        assert_eq!(s.validate(18).unwrap_err().field, "events[0].alpha");
    }

    #[test]
    fn schedule_reads_from_toml() {
        let s: FaultSchedule = toml::from_str(
            r#"
            [[events]]
            kind = "step"
            rotor = 1
            start_s = 40.0
            alpha = 0.0
            [[events]]
            kind = "ramp"
            rotor = 6
            start_s = 90.0
            end_s = 140.0
            from = 1.0
            to = 0.5
            "#,
        )
        .unwrap();
        assert_eq!(s.events.len(), 2);
        assert_eq!(s.alpha(6, 140.0), 0.5);
    }

    #[test]
    fn eq71_as_flown_by_hand() {
        // Eq. 71 read off the paper: α1 = 0 from 40 s; α3 = 0, α6 = 1 − 0.01(t − 90)
        // from 90 s; α14 = α18 = 0, α6 = 0.5 from 140 s; α7 = α11 = 0, α16 = 0.6
        // from 180 s. Over the 220 s loop: 8 rotors, 9 events.
        let f = FaultSchedule::paper_eq71().flown(220.0);
        assert_eq!(f.count(), 8);
        assert_eq!(f.failed_rotors(), vec![1, 3, 6, 7, 11, 14, 16, 18]);
        assert_eq!(
            f.final_alphas(),
            vec![0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.6, 0.0]
        );
        assert_eq!(
            f.first_onsets_s(),
            vec![40.0, 90.0, 90.0, 180.0, 180.0, 140.0, 180.0, 140.0]
        );
        assert!(f.rotors.iter().all(|r| r.stuck_throttle.is_none()));
        assert_eq!(f.events.len(), 9);
        let six: Vec<&FaultEvent> = f.events.iter().filter(|e| e.rotor() == 6).collect();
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
                }
            ]
        );
        let order: Vec<(usize, f64)> = f.events.iter().map(|e| (e.rotor(), e.start_s())).collect();
        assert_eq!(
            order,
            [
                (1, 40.0),
                (3, 90.0),
                (6, 90.0),
                (6, 140.0),
                (7, 180.0),
                (11, 180.0),
                (14, 140.0),
                (16, 180.0),
                (18, 140.0)
            ]
        );
    }

    #[test]
    fn flown_stops_at_the_planned_end() {
        // A 150 s flight of eq. 71: the 180 s events (7, 11, 16) never happen.
        let f = FaultSchedule::paper_eq71().flown(150.0);
        assert_eq!(f.failed_rotors(), vec![1, 3, 6, 14, 18]);
        assert_eq!(f.events.len(), 6);
        // A 110 s flight: rotor 6 ends mid-ramp at 1 − 0.01 (110 − 90) = 0.8.
        let f = FaultSchedule::paper_eq71().flown(110.0);
        assert_eq!(f.failed_rotors(), vec![1, 3, 6]);
        assert!((f.rotors[2].final_alpha - 0.8).abs() < 1e-12);
        // An event at exactly the end is flown (α_j(t) counts start_s <= t).
        assert_eq!(
            FaultSchedule::paper_eq71().flown(40.0).failed_rotors(),
            vec![1]
        );
        assert_eq!(
            FaultSchedule::default().flown(220.0),
            FlownFaults::default()
        );
    }

    #[test]
    fn a_stuck_rotor_keeps_its_alpha_and_reports_its_throttle() {
        let s = FaultSchedule {
            events: vec![
                FaultEvent::Step {
                    rotor: 5,
                    start_s: 20.0,
                    alpha: 0.3,
                },
                FaultEvent::Stuck {
                    rotor: 2,
                    start_s: 5.0,
                    throttle: 0.4,
                },
                // Same rotor, same instant: the later one in the list decides.
                FaultEvent::Step {
                    rotor: 5,
                    start_s: 20.0,
                    alpha: 0.7,
                },
            ],
        };
        let f = s.flown(60.0);
        assert_eq!(
            f.rotors,
            vec![
                RotorFault {
                    rotor: 2,
                    first_onset_s: 5.0,
                    final_alpha: 1.0,
                    stuck_throttle: Some(0.4)
                },
                RotorFault {
                    rotor: 5,
                    first_onset_s: 20.0,
                    final_alpha: 0.7,
                    stuck_throttle: None
                },
            ]
        );
        assert_eq!(f.events[1], s.events[0]);
        assert_eq!(f.events[2], s.events[2]);
    }
}
