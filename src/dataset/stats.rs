//! Normalisation statistics (training split only) and the `stats` report of a table: counts by
//! split, sector and sea state, label ranges, non-finite values, and the histograms.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use serde::Serialize;

use super::plot::{histogram, Bars, Chart, XAxis};
use super::{Split, Window, SECTORS};
use crate::inspect::Moments;

/// Mean and population standard deviation of one channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChannelStats {
    /// Mean, in the channel's unit.
    pub mean: f64,
    /// Population standard deviation, in the channel's unit.
    pub std: f64,
}

/// Per channel, the mean and standard deviation over every sample of the training windows,
/// so nothing of validation or test leaks into the model's input scaling. Empty when there is
/// no training window.
pub fn normalisation(windows: &[Window], names: &[&str]) -> BTreeMap<String, ChannelStats> {
    let mut m = vec![Moments::default(); names.len()];
    for w in windows.iter().filter(|w| w.split == Some(Split::Train)) {
        for (acc, s) in m.iter_mut().zip(&w.signals) {
            for &x in s {
                acc.push(f64::from(x));
            }
        }
    }
    names
        .iter()
        .zip(m)
        .filter(|(_, m)| m.n > 0)
        .map(|(n, m)| {
            (
                n.to_string(),
                ChannelStats {
                    mean: m.mean,
                    std: m.std(),
                },
            )
        })
        .collect()
}

/// The fields of one row that the report needs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StatRow {
    /// The row's case id.
    pub case_id: String,
    /// The `split` column; `None` when null.
    pub split: Option<String>,
    /// The `origin` column; `None` when null.
    pub origin: Option<String>,
    /// Direction sector, 1..12; `None` unlabelled.
    pub sector: Option<u8>,
    /// Table 3 sea state; `None` unlabelled or without one (a regular wave).
    pub sea_state: Option<u8>,
    /// Hs \[m\]; `None` unlabelled.
    pub hs_m: Option<f64>,
    /// Tp \[s\]; `None` unlabelled.
    pub tp_s: Option<f64>,
    /// Relative wave direction \[deg\]; `None` unlabelled.
    pub direction_deg: Option<f64>,
    /// The one-hot vector agrees with the sector (1 at sector − 1, 0 elsewhere, length 12).
    pub onehot_ok: bool,
}

/// What a check of one signal column found.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct SignalCheck {
    /// The signal column.
    pub name: String,
    /// Samples read, non-finite ones included.
    pub samples: u64,
    /// Samples that are NaN or infinite.
    pub non_finite: u64,
    /// Rows whose list is null or not N samples long.
    pub wrong_length: u64,
    /// Smallest finite sample, in the channel's unit (+∞ when there is none).
    pub min: f64,
    /// Largest finite sample, in the channel's unit (−∞ when there is none).
    pub max: f64,
}

impl SignalCheck {
    /// A check of the column `name` that has seen no row.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            ..Self::default()
        }
    }

    /// Takes one row's samples (`None` for a null list) against the expected length.
    pub fn push(&mut self, samples: Option<&[f32]>, expected: usize) {
        let Some(s) = samples else {
            self.wrong_length += 1;
            return;
        };
        if s.len() != expected {
            self.wrong_length += 1;
        }
        for &x in s {
            self.samples += 1;
            if x.is_finite() {
                self.min = self.min.min(f64::from(x));
                self.max = self.max.max(f64::from(x));
            } else {
                self.non_finite += 1;
            }
        }
    }
}

/// Split names in report order, then rows without a split.
const SPLIT_COLUMNS: [&str; 4] = ["train", "validation", "test", "none"];

fn split_column(s: &Option<String>) -> usize {
    s.as_deref()
        .and_then(|s| SPLIT_COLUMNS.iter().position(|x| *x == s))
        .unwrap_or(3)
}

/// Range and mean of one label over the rows that have it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Range {
    /// Rows with a finite value.
    pub count: u64,
    /// Smallest finite value.
    pub min: f64,
    /// Largest finite value.
    pub max: f64,
    /// Mean of the finite values.
    pub mean: f64,
    /// Rows whose value is NaN or infinite.
    pub non_finite: u64,
}

fn range_of(values: impl Iterator<Item = Option<f64>>) -> Range {
    let mut m = Moments::default();
    let mut bad = 0;
    for v in values.flatten() {
        if v.is_finite() {
            m.push(v);
        } else {
            bad += 1;
        }
    }
    Range {
        count: m.n,
        min: m.min,
        max: m.max,
        mean: m.mean,
        non_finite: bad,
    }
}

/// The report of a table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Rows of the table.
    pub rows: usize,
    /// Cases per split column (train, validation, test, none).
    pub cases: [usize; 4],
    /// Cases seen on more than one side: must be none.
    pub cases_on_two_sides: usize,
    /// [sector 1..12, then unlabelled][split column].
    pub by_sector: Vec<[usize; 4]>,
    /// Sea state (None: without a Table 3 number) → counts per split column.
    pub by_sea_state: BTreeMap<Option<u8>, [usize; 4]>,
    /// Rows by `origin` (`null` for a null value).
    pub by_origin: BTreeMap<String, usize>,
    /// Hs \[m\] over the labelled rows.
    pub hs_m: Range,
    /// Tp \[s\] over the labelled rows.
    pub tp_s: Range,
    /// Relative wave direction \[deg\] over the labelled rows.
    pub direction_deg: Range,
    /// Rows whose one-hot vector disagrees with the sector.
    pub onehot_mismatch: usize,
    /// The check of each signal column, in column order.
    pub signals: Vec<SignalCheck>,
}

impl Report {
    /// The report of `rows`, with the checks of the signal columns.
    pub fn new(rows: &[StatRow], signals: Vec<SignalCheck>) -> Self {
        let mut by_sector = vec![[0usize; 4]; SECTORS + 1];
        let mut by_sea_state: BTreeMap<Option<u8>, [usize; 4]> = BTreeMap::new();
        let mut by_origin: BTreeMap<String, usize> = BTreeMap::new();
        let mut sides: BTreeMap<&str, BTreeSet<usize>> = BTreeMap::new();
        for r in rows {
            let col = split_column(&r.split);
            let s = r.sector.filter(|s| (1..=SECTORS as u8).contains(s));
            by_sector[s.map_or(SECTORS, |s| usize::from(s) - 1)][col] += 1;
            by_sea_state.entry(r.sea_state).or_default()[col] += 1;
            *by_origin
                .entry(r.origin.clone().unwrap_or_else(|| "null".into()))
                .or_default() += 1;
            sides.entry(&r.case_id).or_default().insert(col);
        }
        let mut cases = [0usize; 4];
        for s in sides.values() {
            for &c in s {
                cases[c] += 1;
            }
        }
        Self {
            rows: rows.len(),
            cases,
            cases_on_two_sides: sides.values().filter(|s| s.len() > 1).count(),
            by_sector,
            by_sea_state,
            by_origin,
            hs_m: range_of(rows.iter().map(|r| r.hs_m)),
            tp_s: range_of(rows.iter().map(|r| r.tp_s)),
            direction_deg: range_of(rows.iter().map(|r| r.direction_deg)),
            onehot_mismatch: rows.iter().filter(|r| r.sector.is_some() && !r.onehot_ok).count(),
            signals,
        }
    }

    /// Problems a training run must not meet: non-finite values, wrong lengths, a case on two
    /// sides, one-hot vectors that disagree with the sector.
    pub fn problems(&self) -> Vec<String> {
        let mut p = Vec::new();
        for s in &self.signals {
            if s.non_finite > 0 {
                p.push(format!("{}: {} NaN or infinite samples", s.name, s.non_finite));
            }
            if s.wrong_length > 0 {
                p.push(format!(
                    "{}: {} rows null or of the wrong length",
                    s.name, s.wrong_length
                ));
            }
        }
        for (name, r) in [
            ("hs_m", &self.hs_m),
            ("tp_s", &self.tp_s),
            ("direction_deg", &self.direction_deg),
        ] {
            if r.non_finite > 0 {
                p.push(format!("{name}: {} NaN or infinite labels", r.non_finite));
            }
        }
        if self.cases_on_two_sides > 0 {
            p.push(format!(
                "{} cases sit on more than one side of the split",
                self.cases_on_two_sides
            ));
        }
        if self.onehot_mismatch > 0 {
            p.push(format!(
                "{} rows have a one-hot vector that disagrees with the sector",
                self.onehot_mismatch
            ));
        }
        p
    }

    /// The report as text for a person.
    pub fn to_text(&self) -> String {
        let mut t = String::new();
        let totals = |c: &[usize; 4]| c.iter().sum::<usize>();
        let mut per_split = [0usize; 4];
        for c in &self.by_sector {
            for k in 0..4 {
                per_split[k] += c[k];
            }
        }
        let _ = writeln!(t, "rows: {}", self.rows);
        let _ = writeln!(
            t,
            "{:<14}{:>10}{:>12}{:>10}{:>10}{:>10}",
            "", "train", "validation", "test", "none", "total"
        );
        let line = |t: &mut String, name: &str, c: &[usize; 4]| {
            let _ = writeln!(
                t,
                "{name:<14}{:>10}{:>12}{:>10}{:>10}{:>10}",
                c[0],
                c[1],
                c[2],
                c[3],
                totals(c)
            );
        };
        line(&mut t, "windows", &per_split);
        line(&mut t, "cases", &self.cases);
        let _ = writeln!(t, "\nwindows by sector");
        for (i, c) in self.by_sector.iter().enumerate() {
            if i == SECTORS && totals(c) == 0 {
                continue;
            }
            let name = if i < SECTORS {
                format!("sector {}", i + 1)
            } else {
                "unlabelled".to_string()
            };
            line(&mut t, &name, c);
        }
        let _ = writeln!(t, "\nwindows by sea state");
        for (s, c) in &self.by_sea_state {
            let name = s.map_or("none".to_string(), |s| format!("sea state {s}"));
            line(&mut t, &name, c);
        }
        let origins: Vec<String> = self.by_origin.iter().map(|(k, v)| format!("{k} {v}")).collect();
        let _ = writeln!(t, "\norigin: {}", origins.join(", "));
        let _ = writeln!(t, "\nlabels");
        for (name, r) in [
            ("hs_m", &self.hs_m),
            ("tp_s", &self.tp_s),
            ("direction_deg", &self.direction_deg),
        ] {
            if r.count == 0 {
                let _ = writeln!(t, "  {name:<14} none");
            } else {
                let _ = writeln!(
                    t,
                    "  {name:<14} {:.4} .. {:.4} (mean {:.4}, {} rows, {} non-finite)",
                    r.min, r.max, r.mean, r.count, r.non_finite
                );
            }
        }
        let _ = writeln!(t, "\nsignals");
        for s in &self.signals {
            let _ = writeln!(
                t,
                "  {:<20} {} samples, range {:.4e} .. {:.4e}, {} non-finite, {} rows of the wrong length",
                s.name, s.samples, s.min, s.max, s.non_finite, s.wrong_length
            );
        }
        let problems = self.problems();
        let _ = writeln!(
            t,
            "\nchecks: {}",
            if problems.is_empty() {
                "no NaN or infinite values, every list N samples long, no case on two sides, one-hot vectors agree".to_string()
            } else {
                problems.join("; ")
            }
        );
        t
    }
}

fn split_bars(
    rows: &[StatRow],
    bins: usize,
    value: impl Fn(&StatRow) -> Option<f64>,
    lo: f64,
    hi: f64,
) -> Vec<Bars> {
    SPLIT_COLUMNS
        .iter()
        .enumerate()
        .map(|(k, name)| Bars {
            name: name.to_string(),
            counts: histogram(
                rows.iter()
                    .filter(|r| split_column(&r.split) == k)
                    .filter_map(&value),
                lo,
                hi,
                bins,
            ),
        })
        .filter(|b| b.counts.iter().any(|c| *c > 0.0))
        .collect()
}

/// Bounds for a histogram of a label: its range, widened when it is a single value.
fn bounds(r: &Range) -> (f64, f64) {
    if r.count == 0 {
        (0.0, 1.0)
    } else if r.max > r.min {
        (r.min, r.max)
    } else {
        (
            r.min - 0.5 * r.min.abs().max(1e-3),
            r.max + 0.5 * r.max.abs().max(1e-3),
        )
    }
}

/// The histograms of the report, each named for its file: Hs, Tp, direction, sector and the
/// per-split counts, stacked by split.
pub fn charts(report: &Report, rows: &[StatRow]) -> Vec<(&'static str, Chart)> {
    let (hs_lo, hs_hi) = bounds(&report.hs_m);
    let (tp_lo, tp_hi) = bounds(&report.tp_s);
    let chart = |title: &str, x_label: &str, x: XAxis, series: Vec<Bars>| Chart {
        title: title.into(),
        x_label: x_label.into(),
        y_label: "windows".into(),
        x,
        series,
    };
    let sector_series: Vec<Bars> = SPLIT_COLUMNS
        .iter()
        .enumerate()
        .map(|(k, name)| Bars {
            name: name.to_string(),
            counts: report.by_sector[..SECTORS].iter().map(|c| c[k] as f64).collect(),
        })
        .filter(|b| b.counts.iter().any(|c| *c > 0.0))
        .collect();
    let split_counts: Vec<f64> = (0..4)
        .map(|k| report.by_sector.iter().map(|c| c[k] as f64).sum())
        .collect();
    let label_chart =
        |title: &str, x_label: &str, bins: usize, lo: f64, hi: f64, value: fn(&StatRow) -> Option<f64>| {
            chart(
                title,
                x_label,
                XAxis::Bins { lo, hi },
                split_bars(rows, bins, value, lo, hi),
            )
        };
    vec![
        (
            "hs",
            label_chart("Significant wave height Hs", "Hs [m]", 30, hs_lo, hs_hi, |r| {
                r.hs_m
            }),
        ),
        (
            "tp",
            label_chart("Peak period Tp", "Tp [s]", 30, tp_lo, tp_hi, |r| r.tp_s),
        ),
        (
            "direction",
            label_chart(
                "Relative wave direction (waves going to; 0 following, 180 head sea)",
                "direction [deg]",
                72,
                0.0,
                360.0,
                |r| r.direction_deg,
            ),
        ),
        (
            "sector",
            chart(
                "Windows by direction sector",
                "sector",
                XAxis::Categories((1..=SECTORS).map(|s| s.to_string()).collect()),
                sector_series,
            ),
        ),
        (
            "splits",
            chart(
                "Windows by split",
                "split",
                XAxis::Categories(SPLIT_COLUMNS.iter().map(|s| s.to_string()).collect()),
                vec![Bars {
                    name: "windows".into(),
                    counts: split_counts,
                }],
            ),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::testing::{label, window};

    #[test]
    fn normalisation_comes_from_the_training_split_only() {
        // Training windows around 1 (±0.5), validation around 100: the statistics must be those
        // of the training samples alone, to rounding.
        let mut w = Vec::new();
        for k in 0..10 {
            let mut x = window("t", k, Some(label(0.03, 1.0, 1, Some(2))), 0.0, 4);
            x.signals[0] = vec![0.5, 1.5, 0.5, 1.5];
            x.split = Some(Split::Train);
            w.push(x);
            let mut v = window("v", k, Some(label(0.03, 1.0, 1, Some(2))), 100.0, 4);
            v.split = Some(Split::Validation);
            w.push(v);
        }
        let n = normalisation(&w, &["linear_z"]);
        assert!((n["linear_z"].mean - 1.0).abs() < 1e-12);
        assert!((n["linear_z"].std - 0.5).abs() < 1e-12);
        for x in &mut w {
            x.split = Some(Split::Validation);
        }
        assert!(normalisation(&w, &["linear_z"]).is_empty());
    }

    fn row(case: &str, split: &str, sector: u8, ss: u8, hs: f64) -> StatRow {
        StatRow {
            case_id: case.into(),
            split: Some(split.into()),
            origin: Some("simulation".into()),
            sector: Some(sector),
            sea_state: Some(ss),
            hs_m: Some(hs),
            tp_s: Some(1.0),
            direction_deg: Some(f64::from(sector - 1) * 30.0),
            onehot_ok: true,
        }
    }

    #[test]
    fn the_report_counts_and_flags_problems() {
        let rows = vec![
            row("a", "train", 1, 2, 0.03),
            row("a", "train", 1, 2, 0.03),
            row("b", "validation", 7, 4, 0.08),
            row("c", "test", 7, 1, 0.02),
        ];
        let mut sig = SignalCheck::new("linear_z");
        sig.push(Some(&[0.0, 1.0]), 2);
        let r = Report::new(&rows, vec![sig.clone()]);
        assert_eq!(r.rows, 4);
        assert_eq!(r.cases, [1, 1, 1, 0]);
        assert_eq!(r.by_sector[0], [2, 0, 0, 0]);
        assert_eq!(r.by_sector[6], [0, 1, 1, 0]);
        assert_eq!(r.by_sea_state[&Some(2)], [2, 0, 0, 0]);
        assert_eq!((r.hs_m.min, r.hs_m.max), (0.02, 0.08));
        assert!(r.problems().is_empty(), "{:?}", r.problems());
        assert!(r.to_text().contains("sector 7"));
        // A case on two sides, a NaN sample, a short list, a NaN label, a bad one-hot.
        let mut bad = rows.clone();
        bad.push(row("a", "test", 1, 2, f64::NAN));
        bad[0].onehot_ok = false;
        sig.push(Some(&[f32::NAN]), 2);
        let r = Report::new(&bad, vec![sig]);
        let p = r.problems().join("; ");
        for want in [
            "1 NaN or infinite samples",
            "1 rows null or of the wrong length",
            "hs_m: 1 NaN",
            "1 cases sit on more",
            "one-hot",
        ] {
            assert!(p.contains(want), "{want} not in: {p}");
        }
    }

    #[test]
    fn charts_cover_every_row() {
        let rows = vec![row("a", "train", 1, 2, 0.03), row("b", "test", 12, 4, 0.08)];
        let r = Report::new(&rows, vec![]);
        let charts = charts(&r, &rows);
        assert_eq!(charts.len(), 5);
        for (name, c) in &charts {
            let total: f64 = c.series.iter().flat_map(|s| &s.counts).sum();
            assert_eq!(total, 2.0, "{name}");
        }
    }
}
