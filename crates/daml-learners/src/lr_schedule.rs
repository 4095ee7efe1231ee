//! A piecewise-constant learning rate, shared by DAML's Adam and the baselines'.
//!
//! `schedule = [{ from = 7500, lr = 0.0005 }]` in an `adam` table keeps the table's `lr`
//! for the first 7,500 updates and uses 0.0005 from the 7,501st on (iteration 7,500 when
//! counting from 0). The rate is a function of the number of updates already made, which a
//! checkpoint stores, so a resumed run takes the same steps as an uninterrupted one.

use serde::{Deserialize, Serialize};

/// From iteration `from` on (0-based: the number of updates already made), the rate is `lr`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LrStep {
    /// First iteration at the new rate (at least 1).
    pub from: u64,
    /// The rate from there on.
    pub lr: f64,
}

/// The steps of a learning-rate schedule, in increasing `from` order (default: none, a
/// constant rate).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct LrSchedule(pub Vec<LrStep>);

impl LrSchedule {
    /// No steps: the base rate throughout.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The rate of the update made after `iteration` earlier ones.
    pub fn lr_at(&self, base: f64, iteration: u64) -> f64 {
        self.0
            .iter()
            .take_while(|s| s.from <= iteration)
            .last()
            .map_or(base, |s| s.lr)
    }

    /// Checks that every rate is positive and the iterations increase; the message names the
    /// offending entry (`what` is the table's name, such as `adam.schedule`).
    pub fn validate(&self, what: &str) -> Result<(), String> {
        let mut previous = 0;
        for (i, s) in self.0.iter().enumerate() {
            if !(s.lr.is_finite() && s.lr > 0.0) {
                return Err(format!("{what}[{i}].lr must be positive, got {}", s.lr));
            }
            if s.from <= previous {
                return Err(format!(
                    "{what}[{i}].from must be above {previous} (the iterations increase), got {}",
                    s.from
                ));
            }
            previous = s.from;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schedule(steps: &[(u64, f64)]) -> LrSchedule {
        LrSchedule(
            steps
                .iter()
                .map(|&(from, lr)| LrStep { from, lr })
                .collect(),
        )
    }

    #[test]
    fn rate_changes_at_each_step_and_not_before() {
        let s = schedule(&[(3, 0.5), (5, 0.25)]);
        let rates: Vec<f64> = (0..7).map(|i| s.lr_at(1.0, i)).collect();
        assert_eq!(rates, [1.0, 1.0, 1.0, 0.5, 0.5, 0.25, 0.25]);
        assert_eq!(LrSchedule::default().lr_at(2.0, 10_000), 2.0);
    }

    #[test]
    fn bad_entries_are_named() {
        let e = schedule(&[(3, 0.5), (3, 0.25)])
            .validate("adam.schedule")
            .unwrap_err();
        assert!(e.contains("adam.schedule[1].from"), "{e}");
        let e = schedule(&[(0, 0.5)]).validate("adam.schedule").unwrap_err();
        assert!(e.contains("adam.schedule[0].from"), "{e}");
        let e = schedule(&[(4, f64::NAN)])
            .validate("adam.schedule")
            .unwrap_err();
        assert!(e.contains("adam.schedule[0].lr"), "{e}");
        assert!(schedule(&[(4, 0.1), (9, 0.01)])
            .validate("adam.schedule")
            .is_ok());
    }

    #[test]
    fn config_form_reads_and_refuses_unknown_keys() {
        let s: LrSchedule = serde_json::from_str(r#"[{ "from": 7500, "lr": 0.0005 }]"#).unwrap();
        assert_eq!(s, schedule(&[(7500, 0.0005)]));
        assert!(
            serde_json::from_str::<LrSchedule>(r#"[{ "from": 1, "lr": 0.1, "by": 2 }]"#).is_err()
        );
    }
}
