//! Which windows a dataset keeps: filters on the label and the source, de-duplication of
//! identical windows, and balancing by sector.

use std::collections::hash_map::DefaultHasher;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::hash::{Hash, Hasher};

use serde::Serialize;

use super::split::case_key;
use super::{count, Counts, DatasetError, Origin, Window};

/// Windows dropped because a filter left them out.
pub const DROP_FILTERED: &str = "left out by a filter";
/// Windows dropped because an earlier window had the same samples.
pub const DROP_DUPLICATE: &str = "duplicate of an earlier window";
/// Windows dropped to balance the sectors.
pub const DROP_BALANCE: &str = "left out to balance the sectors";

/// Filters on the label and the source. A label filter leaves out unlabelled windows.
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct Filters {
    /// Table 3 sea states to keep; a label without one (a simulated regular wave, an Hs outside
    /// Table 3) is left out.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sea_states: Option<BTreeSet<u8>>,
    /// Inclusive [min, max] of Hs \[m\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hs_m: Option<(f64, f64)>,
    /// Inclusive [min, max] of Tp \[s\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tp_s: Option<(f64, f64)>,
    /// Direction sectors (1..12) to keep.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sectors: Option<BTreeSet<u8>>,
    /// Keep only windows from simulation or only from the lab.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub origin: Option<Origin>,
}

impl Filters {
    /// Whether no filter is set.
    pub fn is_empty(&self) -> bool {
        *self == Filters::default()
    }

    fn on_label(&self) -> bool {
        self.sea_states.is_some() || self.hs_m.is_some() || self.tp_s.is_some() || self.sectors.is_some()
    }

    /// Whether `w` passes every filter (a label filter leaves out an unlabelled window).
    pub fn keeps(&self, w: &Window) -> bool {
        if self.origin.is_some_and(|o| o != w.origin) {
            return false;
        }
        let Some(l) = &w.label else {
            return !self.on_label();
        };
        let within = |r: Option<(f64, f64)>, v: f64| r.is_none_or(|(lo, hi)| v >= lo && v <= hi);
        self.sea_states
            .as_ref()
            .is_none_or(|s| l.sea_state.is_some_and(|x| s.contains(&x)))
            && self.sectors.as_ref().is_none_or(|s| s.contains(&l.sector))
            && within(self.hs_m, l.hs_m)
            && within(self.tp_s, l.tp_s)
    }
}

/// `"MIN:MAX"` (either side may be empty) as an inclusive range.
pub fn parse_range(what: &str, s: &str) -> Result<(f64, f64), DatasetError> {
    let bad = || {
        DatasetError::Options(format!(
            "{what} {s:?}: give MIN:MAX, e.g. 0.02:0.06 (either side may be left empty)"
        ))
    };
    let (lo, hi) = s.split_once(':').ok_or_else(bad)?;
    let side = |x: &str, default: f64| -> Result<f64, DatasetError> {
        let x = x.trim();
        if x.is_empty() {
            Ok(default)
        } else {
            x.parse::<f64>().ok().filter(|v| !v.is_nan()).ok_or_else(bad)
        }
    };
    let r = (side(lo, f64::NEG_INFINITY)?, side(hi, f64::INFINITY)?);
    if r.0 > r.1 {
        return Err(bad());
    }
    Ok(r)
}

/// `"3,4"` as a set of numbers in `lo..=hi`.
pub fn parse_set(what: &str, s: &str, lo: u8, hi: u8) -> Result<BTreeSet<u8>, DatasetError> {
    s.split(',')
        .map(|x| {
            x.trim()
                .parse::<u8>()
                .ok()
                .filter(|v| (lo..=hi).contains(v))
                .ok_or_else(|| {
                    DatasetError::Options(format!(
                        "{what} {s:?}: give numbers from {lo} to {hi}, comma separated"
                    ))
                })
        })
        .collect()
}

/// Keeps the windows the filters keep; counts the others.
pub fn apply_filters(windows: Vec<Window>, f: &Filters, dropped: &mut Counts) -> Vec<Window> {
    let before = windows.len();
    let kept: Vec<Window> = windows.into_iter().filter(|w| f.keeps(w)).collect();
    count(dropped, DROP_FILTERED, before - kept.len());
    kept
}

fn signal_hash(w: &Window) -> u64 {
    let mut h = DefaultHasher::new();
    for s in &w.signals {
        s.len().hash(&mut h);
        for x in s {
            x.to_bits().hash(&mut h);
        }
    }
    h.finish()
}

/// Drops every window whose samples equal, bit for bit, those of another one: labelled windows
/// are kept before unlabelled ones, otherwise the earlier in the order given. Windows are
/// hashed; equal hashes are compared sample by sample, so a hash collision never drops one.
pub fn dedup(windows: Vec<Window>, dropped: &mut Counts) -> Vec<Window> {
    let same = |a: &Window, b: &Window| {
        a.signals.len() == b.signals.len()
            && a.signals
                .iter()
                .zip(&b.signals)
                .all(|(x, y)| x.len() == y.len() && x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()))
    };
    let mut order: Vec<usize> = (0..windows.len()).collect();
    order.sort_by_key(|&i| (windows[i].label.is_none(), i));
    let mut seen: HashMap<u64, Vec<usize>> = HashMap::new();
    let mut keep = vec![false; windows.len()];
    for i in order {
        let slot = seen.entry(signal_hash(&windows[i])).or_default();
        if !slot.iter().any(|&j| same(&windows[j], &windows[i])) {
            slot.push(i);
            keep[i] = true;
        }
    }
    count(dropped, DROP_DUPLICATE, keep.iter().filter(|k| !**k).count());
    windows
        .into_iter()
        .zip(keep)
        .filter_map(|(w, k)| k.then_some(w))
        .collect()
}

/// Brings every sector down to the smallest sector's window count, dropping whole cases in a
/// seeded order, so no case is cut in half. Each sector keeps cases while it holds fewer
/// windows than the target: it ends at the target or above it by less than one case. A case
/// counts for the sector of its first labelled window; unlabelled windows are kept as they are.
pub fn balance_sectors(windows: Vec<Window>, seed: u64, dropped: &mut Counts) -> Vec<Window> {
    // sector → case → windows
    let mut by_sector: BTreeMap<u8, BTreeMap<&str, usize>> = BTreeMap::new();
    let mut case_sector: BTreeMap<&str, u8> = BTreeMap::new();
    for w in &windows {
        if let Some(s) = w.sector() {
            let s = *case_sector.entry(w.case_id.as_str()).or_insert(s);
            *by_sector
                .entry(s)
                .or_default()
                .entry(w.case_id.as_str())
                .or_default() += 1;
        }
    }
    let Some(target) = by_sector.values().map(|c| c.values().sum::<usize>()).min() else {
        return windows;
    };
    let mut keep_case: BTreeSet<String> = BTreeSet::new();
    for cases in by_sector.values() {
        let mut order: Vec<(u64, &str, usize)> = cases
            .iter()
            .map(|(id, n)| (case_key(seed, id), *id, *n))
            .collect();
        order.sort_unstable();
        let mut kept = 0;
        for (_, id, n) in order {
            if kept >= target {
                break;
            }
            kept += n;
            keep_case.insert(id.to_string());
        }
    }
    let before = windows.len();
    let kept: Vec<Window> = windows
        .into_iter()
        .filter(|w| w.label.is_none() || keep_case.contains(&w.case_id))
        .collect();
    count(dropped, DROP_BALANCE, before - kept.len());
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::testing::{label, window};

    #[test]
    fn filters_select_by_label_and_origin() {
        let mut lab = window("lab", 0, Some(label(0.05, 1.2, 4, Some(3))), 0.0, 2);
        lab.origin = Origin::Lab;
        let w = vec![
            window("a", 0, Some(label(0.02, 0.9, 1, Some(1))), 0.0, 2),
            window("b", 0, Some(label(0.07, 1.3, 7, Some(4))), 0.0, 2),
            lab,
            window("u", 0, None, 0.0, 2),
        ];
        let ids = |f: &Filters| {
            let mut d = Counts::new();
            apply_filters(w.clone(), f, &mut d)
                .iter()
                .map(|w| w.case_id.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(ids(&Filters::default()), ["a", "b", "lab", "u"]);
        let f = Filters {
            sea_states: Some(parse_set("--sea-state", "3,4", 1, 4).unwrap()),
            ..Filters::default()
        };
        assert_eq!(ids(&f), ["b", "lab"]);
        let f = Filters {
            hs_m: Some(parse_range("--hs", "0.04:").unwrap()),
            tp_s: Some(parse_range("--tp", ":1.25").unwrap()),
            ..Filters::default()
        };
        assert_eq!(ids(&f), ["lab"]);
        let f = Filters {
            sectors: Some(parse_set("--sector", "1,7", 1, 12).unwrap()),
            ..Filters::default()
        };
        assert_eq!(ids(&f), ["a", "b"]);
        let f = Filters {
            origin: Some(Origin::Simulation),
            ..Filters::default()
        };
        assert_eq!(ids(&f), ["a", "b", "u"]);
        let mut d = Counts::new();
        apply_filters(w.clone(), &f, &mut d);
        assert_eq!(d[DROP_FILTERED], 1);
    }

    #[test]
    fn bad_filter_options_are_refused() {
        assert!(parse_range("--hs", "0.05").is_err());
        assert!(parse_range("--hs", "0.05:0.01").is_err());
        assert!(parse_range("--hs", "a:b").is_err());
        assert!(parse_set("--sector", "0,13", 1, 12).is_err());
        assert!(parse_set("--sea-state", "5", 1, 4).is_err());
    }

    #[test]
    fn identical_windows_are_dropped_and_near_identical_kept() {
        let l = || Some(label(0.03, 1.0, 1, Some(2)));
        let mut near = window("c", 0, l(), 1.0, 8);
        near.signals[0][7] = f32::from_bits(1.0f32.to_bits() + 1);
        let w = vec![
            window("u", 0, None, 1.0, 8),
            window("a", 0, l(), 1.0, 8),
            window("b", 0, l(), 1.0, 8),
            near,
        ];
        let mut d = Counts::new();
        let kept = dedup(w, &mut d);
        let ids: Vec<_> = kept.iter().map(|w| w.case_id.as_str()).collect();
        assert_eq!(ids, ["a", "c"], "the labelled copy wins over the unlabelled one");
        assert_eq!(d[DROP_DUPLICATE], 2);
    }

    #[test]
    fn balancing_brings_sectors_to_the_smallest_by_whole_cases() {
        let mut w = Vec::new();
        // Sector 1: 10 cases of 2 windows; sector 2: 3 cases of 2; sector 3: 7 cases of 1.
        for (sector, cases, per) in [(1u8, 10, 2), (2, 3, 2), (3, 7, 1)] {
            for c in 0..cases {
                for k in 0..per {
                    let id = format!("s{sector}-{c}");
                    w.push(window(&id, k, Some(label(0.03, 1.0, sector, Some(2))), 0.0, 2));
                }
            }
        }
        w.push(window("u", 0, None, 0.0, 2));
        let mut d = Counts::new();
        let kept = balance_sectors(w.clone(), 1, &mut d);
        let per_sector = |s: u8| kept.iter().filter(|w| w.sector() == Some(s)).count();
        assert_eq!(per_sector(2), 6);
        assert_eq!(per_sector(1), 6);
        assert_eq!(per_sector(3), 6);
        assert!(kept.iter().any(|w| w.label.is_none()), "unlabelled windows stay");
        assert_eq!(d[DROP_BALANCE], 14 + 1);
        // Whole cases: every kept case has all its windows.
        for x in &kept {
            let n = kept.iter().filter(|y| y.case_id == x.case_id).count();
            let m = w.iter().filter(|y| y.case_id == x.case_id).count();
            assert_eq!(n, m);
        }
        // Deterministic, and another seed keeps other cases.
        let again = balance_sectors(w.clone(), 1, &mut Counts::new());
        assert_eq!(kept, again);
        let other = balance_sectors(w, 2, &mut Counts::new());
        assert_ne!(
            kept.iter().map(|w| &w.case_id).collect::<Vec<_>>(),
            other.iter().map(|w| &w.case_id).collect::<Vec<_>>()
        );
    }
}
