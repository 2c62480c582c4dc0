//! Train, validation and test by case: every window of a case lands on the same side, so the
//! overlapping windows of one recording never sit on both. Cases are stratified by (sector,
//! sea state): each side gets the whole part of its fraction of every stratum, and the cases
//! left over go, stratum by stratum, to the sides furthest behind their fraction of all cases
//! so far (cumulative rounding). So each side holds its fraction of every stratum to within
//! one case, and of the whole to within one case, however small the strata. The order inside
//! a stratum is a keyed ChaCha8 draw per case id: deterministic from the seed, independent of
//! the input order, and stable for a case when others are added (as far as its stratum's
//! counts allow).

use std::collections::BTreeMap;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::{DatasetError, Label, Window};
use crate::simulate::waves::thesis_sea_state;

/// A side of the split: what a row is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training rows; the normalisation statistics come from these alone.
    Train,
    /// Validation rows.
    Validation,
    /// Test rows.
    Test,
}

impl Split {
    /// The sides in report order: train, validation, test.
    pub const ALL: [Split; 3] = [Split::Train, Split::Validation, Split::Test];

    /// The `split` column's value: `train`, `validation` or `test`.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Validation => "validation",
            Split::Test => "test",
        }
    }

    /// From its column value; `None` for any other text.
    pub fn parse(s: &str) -> Option<Self> {
        Split::ALL.into_iter().find(|x| x.name() == s)
    }
}

/// Fractions of the cases for train, validation and test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct SplitFractions {
    /// Fraction of the cases for training (default: 0.7).
    pub train: f64,
    /// Fraction of the cases for validation (default: 0.2).
    pub validation: f64,
    /// Fraction of the cases for testing (default: 0.1).
    pub test: f64,
}

impl Default for SplitFractions {
    /// 70/20/10, the issue's reading of section 7.2 of the reference thesis.
    fn default() -> Self {
        Self {
            train: 0.7,
            validation: 0.2,
            test: 0.1,
        }
    }
}

impl SplitFractions {
    /// From `"0.7,0.2,0.1"`: three non-negative numbers that add up to 1.
    pub fn parse(s: &str) -> Result<Self, DatasetError> {
        let bad = || {
            DatasetError::Options(format!(
                "split fractions {s:?}: give train,validation,test fractions adding up to 1, e.g. 0.7,0.2,0.1"
            ))
        };
        let v: Vec<f64> = s
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad())?;
        let [train, validation, test] = v[..] else {
            return Err(bad());
        };
        let f = Self {
            train,
            validation,
            test,
        };
        let ok = f.as_array().iter().all(|x| *x >= 0.0 && x.is_finite())
            && (f.as_array().iter().sum::<f64>() - 1.0).abs() < 1e-6;
        if ok {
            Ok(f)
        } else {
            Err(bad())
        }
    }

    /// The fractions as [train, validation, test].
    pub fn as_array(&self) -> [f64; 3] {
        [self.train, self.validation, self.test]
    }
}

/// The stratum of a case: (sector, sea state). A label without a Table 3 number (a regular
/// wave) takes the sea state whose Hs range holds its height, so it is stratified too.
pub type Stratum = (u8, Option<u8>);

/// The stratum of a case with this label: its sector and its sea state, or, without one, the
/// sea state whose Hs range holds its `hs_m`.
pub fn stratum_of(label: &Label) -> Stratum {
    (
        label.sector,
        label.sea_state.or_else(|| thesis_sea_state(label.hs_m)),
    )
}

/// How many of `n` cases go to each side: the integer parts of n·f, and the cases left over
/// to the largest fractional parts (ties to the earlier side). Each count is within one of n·f.
pub fn apportion(n: usize, f: &SplitFractions) -> [usize; 3] {
    apportion_strata(&[n], f)[0]
}

/// Counts per side for strata of `sizes` cases, in order: the integer part of each fraction,
/// then each stratum's leftover cases to the sides whose running deviation from their
/// fraction of all cases so far, plus this stratum's fractional part, is largest (ties to the
/// earlier side). Every count is within one of its stratum's ideal, and every side's total
/// within one of its fraction of all cases.
pub fn apportion_strata(sizes: &[usize], f: &SplitFractions) -> Vec<[usize; 3]> {
    let fr = f.as_array();
    let mut behind = [0.0f64; 3];
    sizes
        .iter()
        .map(|&n| {
            let ideal = fr.map(|x| x * n as f64);
            let mut counts = ideal.map(|x| x.floor() as usize);
            let frac: Vec<f64> = (0..3).map(|k| ideal[k] - counts[k] as f64).collect();
            let left = n - counts.iter().sum::<usize>();
            let mut order: Vec<usize> = (0..3).filter(|&k| frac[k] > 0.0).collect();
            order.sort_by(|&a, &b| {
                (behind[b] + frac[b])
                    .partial_cmp(&(behind[a] + frac[a]))
                    .unwrap_or(std::cmp::Ordering::Equal)
                    .then(a.cmp(&b))
            });
            for &k in order.iter().take(left) {
                counts[k] += 1;
            }
            for k in 0..3 {
                behind[k] += ideal[k] - counts[k] as f64;
            }
            counts
        })
        .collect()
}

/// FNV-1a of a case id: the ChaCha8 stream that orders it.
fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// A case's place in the draw: the first word of ChaCha8 seeded with `seed` on the case's
/// stream. Also orders cases for balancing.
pub fn case_key(seed: u64, case_id: &str) -> u64 {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(fnv1a(case_id));
    r.next_u64()
}

/// Assigns each case to a side. `cases` is (case id, stratum); ids need not be sorted.
pub fn split_cases(cases: &[(String, Stratum)], f: &SplitFractions, seed: u64) -> BTreeMap<String, Split> {
    let mut strata: BTreeMap<Stratum, Vec<(u64, &str)>> = BTreeMap::new();
    for (id, s) in cases {
        strata.entry(*s).or_default().push((case_key(seed, id), id));
    }
    let sizes: Vec<usize> = strata.values().map(Vec::len).collect();
    let counts = apportion_strata(&sizes, f);
    let mut out = BTreeMap::new();
    for (members, [train, validation, _]) in strata.values_mut().zip(counts) {
        members.sort_unstable();
        for (i, (_, id)) in members.iter().enumerate() {
            let side = if i < train {
                Split::Train
            } else if i < train + validation {
                Split::Validation
            } else {
                Split::Test
            };
            out.insert(id.to_string(), side);
        }
    }
    out
}

/// Sets the split of every labelled window by its case; unlabelled windows get none. A case's
/// stratum is that of its first labelled window (windows in time order).
pub fn assign_splits(windows: &mut [Window], f: &SplitFractions, seed: u64) {
    let mut first: BTreeMap<&str, Stratum> = BTreeMap::new();
    for w in windows.iter() {
        if let Some(l) = &w.label {
            first.entry(w.case_id.as_str()).or_insert_with(|| stratum_of(l));
        }
    }
    let cases: Vec<(String, Stratum)> = first.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    let sides = split_cases(&cases, f, seed);
    for w in windows.iter_mut() {
        w.split = if w.label.is_some() {
            sides.get(&w.case_id).copied()
        } else {
            None
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::testing::{label, window};
    use std::collections::BTreeSet;

    /// 12 sectors × 4 sea states, a varying number of cases each, 1–3 windows per case.
    fn campaign() -> Vec<Window> {
        let mut out = Vec::new();
        for sector in 1..=12u8 {
            for ss in 1..=4u8 {
                let cases = 5 + usize::from(sector * ss) % 17;
                for c in 0..cases {
                    let id = format!("s{sector}-ss{ss}-c{c}");
                    for k in 0..1 + c % 3 {
                        out.push(window(&id, k, Some(label(0.03, 1.0, sector, Some(ss))), 0.0, 4));
                    }
                }
            }
        }
        out
    }

    #[test]
    fn fractions_parse_and_must_add_up_to_one() {
        let f = SplitFractions::parse("0.7, 0.2, 0.1").unwrap();
        assert_eq!(f, SplitFractions::default());
        assert!(SplitFractions::parse("0.7,0.2").is_err());
        assert!(SplitFractions::parse("0.7,0.2,0.2").is_err());
        assert!(SplitFractions::parse("1.1,-0.1,0").is_err());
        assert!(SplitFractions::parse("1,0,0").is_ok());
    }

    #[test]
    fn apportioning_is_within_one_of_the_ideal() {
        let f = SplitFractions::default();
        for n in 0..200 {
            let c = apportion(n, &f);
            assert_eq!(c.iter().sum::<usize>(), n);
            for (k, x) in f.as_array().iter().enumerate() {
                assert!((c[k] as f64 - x * n as f64).abs() < 1.0, "n {n}: {c:?}");
            }
        }
        assert_eq!(apportion(1, &f), [1, 0, 0]);
        assert_eq!(apportion(10, &f), [7, 2, 1]);
        let only_train = SplitFractions::parse("1,0,0").unwrap();
        assert_eq!(apportion(7, &only_train), [7, 0, 0]);
    }

    #[test]
    fn small_strata_still_reach_every_side_and_totals_stay_within_one_case() {
        // Singleton strata alone would all go to train; cumulative rounding spreads them.
        let f = SplitFractions::parse("0.5,0.25,0.25").unwrap();
        let c = apportion_strata(&[1, 1, 1, 1], &f);
        let totals = |c: &[[usize; 3]]| {
            (0..3)
                .map(|k| c.iter().map(|x| x[k]).sum::<usize>())
                .collect::<Vec<_>>()
        };
        assert_eq!(totals(&c), [2, 1, 1]);
        let f = SplitFractions::default();
        let sizes: Vec<usize> = (0..200).map(|i| 1 + (i * 7919) % 13).collect();
        let c = apportion_strata(&sizes, &f);
        let n: usize = sizes.iter().sum();
        for (k, t) in totals(&c).iter().enumerate() {
            assert!(
                (*t as f64 - f.as_array()[k] * n as f64).abs() < 1.0,
                "side {k}: {t} of {n}"
            );
        }
        for (s, x) in sizes.iter().zip(&c) {
            assert_eq!(x.iter().sum::<usize>(), *s);
            for k in 0..3 {
                assert!(
                    (x[k] as f64 - f.as_array()[k] * *s as f64).abs() < 1.0,
                    "{s}: {x:?}"
                );
            }
        }
    }

    #[test]
    fn no_case_sits_on_two_sides() {
        let mut w = campaign();
        assign_splits(&mut w, &SplitFractions::default(), 3);
        let mut side: BTreeMap<&str, BTreeSet<Split>> = BTreeMap::new();
        for x in &w {
            side.entry(&x.case_id).or_default().insert(x.split.unwrap());
        }
        assert!(side.values().all(|s| s.len() == 1));
        assert!(Split::ALL.iter().all(|s| side.values().any(|x| x.contains(s))));
    }

    #[test]
    fn every_stratum_holds_its_fractions_to_within_one_case() {
        let mut w = campaign();
        let f = SplitFractions::default();
        assign_splits(&mut w, &f, 11);
        let mut cases: BTreeMap<Stratum, BTreeMap<&str, Split>> = BTreeMap::new();
        for x in &w {
            cases
                .entry(stratum_of(x.label.as_ref().unwrap()))
                .or_default()
                .insert(&x.case_id, x.split.unwrap());
        }
        assert_eq!(cases.len(), 48);
        for (stratum, members) in &cases {
            let n = members.len() as f64;
            for (k, s) in Split::ALL.iter().enumerate() {
                let got = members.values().filter(|x| *x == s).count() as f64;
                let want = f.as_array()[k] * n;
                assert!(
                    (got - want).abs() < 1.0,
                    "{stratum:?} {s:?}: {got} of {n}, want {want}"
                );
            }
        }
    }

    #[test]
    fn the_split_is_fixed_by_the_seed_and_changes_with_it() {
        let f = SplitFractions::default();
        let sides = |seed: u64, reverse: bool| {
            let mut w = campaign();
            if reverse {
                w.reverse();
            }
            assign_splits(&mut w, &f, seed);
            w.iter()
                .map(|x| (x.case_id.clone(), x.split.unwrap()))
                .collect::<BTreeMap<_, _>>()
        };
        let a = sides(5, false);
        assert_eq!(a, sides(5, false));
        assert_eq!(a, sides(5, true), "the input order must not matter");
        let b = sides(6, false);
        let moved = a.iter().filter(|(k, v)| b[*k] != **v).count();
        assert!(
            moved > a.len() / 5,
            "another seed moved only {moved} of {} cases",
            a.len()
        );
    }

    #[test]
    fn unlabelled_windows_get_no_split_and_regular_waves_are_stratified_by_height() {
        let mut reg = label(0.05, 1.2, 3, None);
        reg.kind = crate::messages::SeaKind::Regular;
        assert_eq!(stratum_of(&reg), (3, Some(3)));
        let mut w = vec![window("u", 0, None, 0.0, 2), window("r", 0, Some(reg), 0.0, 2)];
        assign_splits(&mut w, &SplitFractions::default(), 0);
        assert_eq!(w[0].split, None);
        assert_eq!(w[1].split, Some(Split::Train));
    }
}
