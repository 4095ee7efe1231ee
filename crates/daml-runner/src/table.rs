//! Cell results and the finished table, in JSON and markdown.

use std::collections::BTreeMap;
use std::marker::PhantomData;

use daml_pipeline::{Condition, ConditionSummary, EvalSummary};
use daml_sim::OutcomeCounts;
use serde::{Deserialize, Serialize};

use crate::Experiment;

/// The result of one cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    /// Scene.
    pub scene: String,
    /// The `[[columns]]` key of its column (`None`: the column is the scene; left out of the
    /// JSON then).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub column: Option<String>,
    /// Row key.
    pub row: String,
    /// Row label.
    pub label: String,
    /// `measured` or `not-implemented`.
    pub status: String,
    /// Measured success rate in percent.
    pub success_percent: Option<f64>,
    /// Outcome counts.
    pub counts: Option<OutcomeCounts>,
    /// The evaluated conditions by name (`adapted`, and with controls `unadapted`,
    /// `shuffled`, `oracle`): outcome counts, success rate and chosen-target rate.
    #[serde(default)]
    pub controls: BTreeMap<String, ConditionSummary>,
    /// The paper's number in percent.
    pub paper_percent: Option<f64>,
    /// Meta-training iterations.
    pub iterations: Option<u64>,
    /// Iteration of the selected model and its validation loss.
    pub selected: Option<(u64, f64)>,
    /// Seconds spent on this cell when it was computed (its run's meta-training, counted in
    /// every cell of the columns that share the run, and its evaluation; its dataset is
    /// generated before, for every cell of the scene).
    pub seconds: Option<f64>,
    /// The run directory, relative to the output folder.
    pub run_dir: Option<String>,
    /// Fingerprint of the cell's settings (a cached cell is reused only when it matches).
    pub fingerprint: String,
    /// The evaluation summary.
    pub eval: Option<EvalSummary>,
}

/// A finished (or partly finished) table of experiment `E`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Table<E> {
    /// Preset name.
    pub preset: String,
    /// Seed.
    pub seed: u64,
    /// Scenes (the columns, unless `columns` is given).
    pub scenes: Vec<String>,
    /// The columns when they are not the scenes: (key, label) of the preset's `[[columns]]`
    /// (left out of the JSON when empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub columns: Vec<(String, String)>,
    /// Rows: (key, label).
    pub rows: Vec<(String, String)>,
    /// Every cell.
    pub cells: Vec<CellResult>,
    /// The experiment (not part of the file).
    #[serde(skip)]
    pub experiment: PhantomData<fn() -> E>,
}

impl CellResult {
    /// The key of the cell's column: its `[[columns]]` key, or the scene.
    pub fn column_key(&self) -> &str {
        self.column.as_deref().unwrap_or(&self.scene)
    }
}

impl<E: Experiment> Table<E> {
    /// The cell of a column (a scene, or a `[[columns]]` key) and row.
    pub fn cell(&self, column: &str, row: &str) -> Option<&CellResult> {
        self.cells
            .iter()
            .find(|c| c.column_key() == column && c.row == row)
    }

    /// The columns as (key, label): the `[[columns]]`, or the scenes.
    pub fn column_list(&self) -> Vec<(String, String)> {
        if self.columns.is_empty() {
            self.scenes.iter().map(|s| (s.clone(), s.clone())).collect()
        } else {
            self.columns.clone()
        }
    }

    /// The label of a column key.
    fn column_label(&self, key: &str) -> String {
        self.columns
            .iter()
            .find(|(k, _)| k == key)
            .map_or_else(|| key.to_string(), |(_, l)| l.clone())
    }

    /// The table in markdown under the experiment's caption, rows by columns, with the
    /// paper's number beside every measured one, then the failures (beside the paper's split,
    /// where it gives one), the controls and how often the target was chosen first.
    pub fn markdown(&self) -> String {
        let columns = self.column_list();
        let mut s = E::caption(&self.preset, self.seed);
        s.push_str("\n\n| method |");
        for (_, label) in &columns {
            s.push_str(&format!(" {label} |"));
        }
        s.push_str("\n|---|");
        for _ in &columns {
            s.push_str("---|");
        }
        s.push('\n');
        for (key, label) in &self.rows {
            s.push_str(&format!("| {label} |"));
            for (sc, _) in &columns {
                let paper = E::paper_number(key, sc)
                    .map_or_else(|| "paper: n/a".to_string(), |p| format!("paper {p:.1}%"));
                let text = match self.cell(sc, key) {
                    Some(c) if c.status == "measured" => {
                        let counts = c
                            .counts
                            .map_or_else(String::new, |n| format!(" {}/{}", n.success, n.episodes));
                        format!(
                            "{:.1}%{counts}{} ({paper})",
                            c.success_percent.unwrap_or(f64::NAN),
                            c.controls_text()
                        )
                    }
                    Some(_) => format!("not yet implemented ({paper})"),
                    None => format!("not run ({paper})"),
                };
                s.push_str(&format!(" {text} |"));
            }
            s.push('\n');
        }
        let other_domain: Vec<String> = self
            .cells
            .iter()
            .filter_map(|c| {
                let domain = c.eval.as_ref()?.config.domain;
                (domain != E::caption_domain()).then(|| {
                    format!(
                        "{} / {}: {}",
                        self.column_label(c.column_key()),
                        c.label,
                        domain.as_str()
                    )
                })
            })
            .collect();
        if !other_domain.is_empty() {
            s.push_str(&format!(
                "\nConditioning demo other than the caption's ({}): ",
                E::caption_domain().as_str()
            ));
            s.push_str(&other_domain.join("; "));
            s.push('\n');
        }
        let failures: Vec<String> = self
            .cells
            .iter()
            .filter_map(|c| {
                c.counts.map(|n| {
                    let paper = E::paper_failures(&c.row, c.column_key()).map_or_else(
                        String::new,
                        |(id, control)| {
                            format!(" (paper: {id} task identification, {control} control)")
                        },
                    );
                    format!(
                        "{} / {}: {} misidentified task, {} control failure{paper}",
                        self.column_label(c.column_key()),
                        c.label,
                        n.misidentified_task,
                        n.control_failure
                    )
                })
            })
            .collect();
        if !failures.is_empty() {
            s.push_str("\nFailures: ");
            s.push_str(&failures.join("; "));
            s.push('\n');
        }
        let chosen = self.condition_lines(|k, r| {
            Some(format!(
                "{} {}",
                k.name(),
                r.chosen_target_rate
                    .map_or_else(|| "-".into(), |t| format!("{:.0}%", 100.0 * t))
            ))
        });
        if !chosen.is_empty() {
            s.push_str(
                "\nControls: `shuffled` adapts to a demo of the mirrored task (target and distractor swapped), `unadapted` uses no demo, `oracle` adapts to a robot demo; same placements.\n",
            );
            s.push_str(
                "\nTarget chosen first (of the episodes that chose an object or container): ",
            );
            s.push_str(&chosen.join("; "));
            s.push('\n');
        }
        let same = self.same_choice_lines();
        if !same.is_empty() {
            s.push_str(
                "\nThe same object or container as the adapted policy (of the paired episodes in which both chose one; a policy that follows the video changes its choice with it): ",
            );
            s.push_str(&same.join("; "));
            s.push('\n');
        }
        let reached = self.condition_lines(|k, r| {
            r.reached_item
                .map(|n| format!("{} {n}/{}", k.name(), r.counts.episodes))
        });
        if !reached.is_empty() {
            s.push_str(&format!(
                "\nThe grip point within {:.1} cm of the item before any grasp (the grasp radius; in the other episodes the arm never reached the item): ",
                100.0 * daml_sim::world::GRASP_RADIUS
            ));
            s.push_str(&reached.join("; "));
            s.push('\n');
        }
        s
    }

    /// One entry per cell with at least one condition for which `item` gives a text:
    /// `column / row: item, item, ...`, over the conditions in [`Condition::ALL`]'s order.
    fn condition_lines(
        &self,
        item: impl Fn(Condition, &ConditionSummary) -> Option<String>,
    ) -> Vec<String> {
        self.cells
            .iter()
            .filter_map(|c| {
                let items: Vec<String> = Condition::ALL
                    .iter()
                    .filter_map(|k| item(*k, c.controls.get(k.name())?))
                    .collect();
                (!items.is_empty()).then(|| {
                    format!(
                        "{} / {}: {}",
                        self.column_label(c.column_key()),
                        c.label,
                        items.join(", ")
                    )
                })
            })
            .collect()
    }

    /// Per cell, how often each control chose what the adapted policy chose in the same
    /// placements (cells evaluated before the count existed have none).
    fn same_choice_lines(&self) -> Vec<String> {
        self.condition_lines(|k, r| {
            (r.paired_with_adapted > 0).then(|| {
                format!(
                    "{} {}/{}",
                    k.name(),
                    r.same_choice_as_adapted,
                    r.paired_with_adapted
                )
            })
        })
    }
}

impl CellResult {
    /// The controls beside the main number, e.g. ` (shuffled 8.3%, unadapted 41.7%, oracle
    /// 75.0%; 3 misidentified, 6 control)`; empty for a cell without counts.
    pub fn controls_text(&self) -> String {
        let Some(n) = self.counts else {
            return String::new();
        };
        let controls: Vec<String> = [Condition::Shuffled, Condition::Unadapted, Condition::Oracle]
            .iter()
            .filter_map(|k| {
                self.controls
                    .get(k.name())
                    .map(|c| format!("{} {:.1}%", k.name(), 100.0 * c.success_rate))
            })
            .collect();
        let failures = format!(
            "{} misidentified, {} control",
            n.misidentified_task, n.control_failure
        );
        if controls.is_empty() {
            format!(" ({failures})")
        } else {
            format!(" ({}; {failures})", controls.join(", "))
        }
    }
}
