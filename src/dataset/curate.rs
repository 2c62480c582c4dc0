//! Curation for retraining: which annotated windows to add to the next training set. Where a
//! window has a label, those whose estimate is off (Hs or Tp by more than a relative tolerance,
//! or the wrong sector); where it has none, those the model is least sure of (lowest largest
//! sector probability).

use serde::Serialize;

use super::{EstimateTrace, Label, SECTORS};
use crate::messages::SeaStateEstimate;

/// When a window is picked.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Criteria {
    /// |Hs estimate − Hs| / Hs above this picks a labelled window.
    pub hs_rel: f64,
    /// |Tp estimate − Tp| / Tp above this picks a labelled window.
    pub tp_rel: f64,
    /// A wrong sector picks a labelled window.
    pub sector: bool,
    /// An unlabelled window whose largest sector probability is below this is picked.
    pub max_probability: f64,
}

impl Default for Criteria {
    /// 20 % on Hs, 10 % on Tp, any wrong sector; unlabelled below 0.5 (the model gives no
    /// sector even odds).
    fn default() -> Self {
        Self {
            hs_rel: 0.2,
            tp_rel: 0.1,
            sector: true,
            max_probability: 0.5,
        }
    }
}

/// Largest sector probability.
pub fn max_probability(p: &[f64; SECTORS]) -> f64 {
    p.iter().copied().fold(0.0, f64::max)
}

/// Entropy of the sector probabilities over ln 12: 0 when one sector has it all, 1 when all
/// are equal. Probabilities are renormalised (a model's softmax may not sum to 1 exactly).
pub fn normalised_entropy(p: &[f64; SECTORS]) -> f64 {
    let total: f64 = p.iter().filter(|x| **x > 0.0).sum();
    if total <= 0.0 || total.is_nan() {
        return 1.0;
    }
    let h: f64 = p
        .iter()
        .filter(|x| **x > 0.0)
        .map(|x| {
            let q = x / total;
            -q * q.ln()
        })
        .sum();
    h / (SECTORS as f64).ln()
}

/// Whether `e` is picked against `label`, why, and how badly: the score is the largest of
/// the relative errors over their tolerances and, for a wrong sector, 1 plus the probability
/// the model gave the wrong sector over the true one; for an unlabelled window 1 − the
/// largest probability. Picks are ranked by score when a limit keeps only the worst.
pub fn judge(e: &SeaStateEstimate, label: Option<&Label>, c: &Criteria) -> Option<EstimateTrace> {
    let maxp = max_probability(&e.sector_probabilities);
    let mut reasons = Vec::new();
    let mut score: f64 = 0.0;
    match label {
        Some(l) => {
            let hs_err = (e.hs - l.hs_m).abs() / l.hs_m.abs().max(f64::MIN_POSITIVE);
            let tp_err = (e.tp - l.tp_s).abs() / l.tp_s.abs().max(f64::MIN_POSITIVE);
            if hs_err > c.hs_rel {
                reasons.push("hs");
                score = score.max(hs_err / c.hs_rel);
            }
            if tp_err > c.tp_rel {
                reasons.push("tp");
                score = score.max(tp_err / c.tp_rel);
            }
            if c.sector && e.sector != l.sector {
                reasons.push("sector");
                let p_true = if (1..=SECTORS as u8).contains(&l.sector) {
                    e.sector_probabilities[usize::from(l.sector - 1)]
                } else {
                    0.0
                };
                score = score.max(1.0 + maxp - p_true);
            }
        }
        None => {
            if maxp < c.max_probability {
                reasons.push("uncertain");
                score = 1.0 - maxp;
            }
        }
    }
    if reasons.is_empty() {
        return None;
    }
    Some(EstimateTrace {
        hs_m: e.hs,
        tp_s: e.tp,
        sector: e.sector,
        max_probability: maxp,
        entropy: normalised_entropy(&e.sector_probabilities),
        reasons: reasons.join(","),
        score,
        model: e.model.name.clone(),
        model_sha256: e.model.sha256.clone(),
    })
}

/// Keeps the `limit` highest scores (all when `None`); ties keep the earlier pick.
pub fn worst<T>(mut picks: Vec<T>, score: impl Fn(&T) -> f64, limit: Option<usize>) -> Vec<T> {
    if let Some(n) = limit {
        picks.sort_by(|a, b| {
            score(b)
                .partial_cmp(&score(a))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        picks.truncate(n);
    }
    picks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::testing::label;
    use crate::messages::{ModelId, Time};

    fn estimate(hs: f64, tp: f64, sector: u8, p_sector: f64) -> SeaStateEstimate {
        let mut p = [(1.0 - p_sector) / 11.0; 12];
        p[usize::from(sector - 1)] = p_sector;
        SeaStateEstimate {
            timestamp: Time::default(),
            window_start: Time::default(),
            window_end: Time::from_nanos(40_000_000_000),
            hs,
            tp,
            sector,
            sector_probabilities: p,
            direction_deg: None,
            horizon_s: None,
            hs_log_std: None,
            hs_interval_90: None,
            tp_log_std: None,
            tp_interval_90: None,
            in_domain: None,
            flags: Vec::new(),
            model: ModelId {
                name: "cnn".into(),
                sha256: "ab".into(),
            },
        }
    }

    #[test]
    fn labelled_windows_are_picked_where_the_estimate_is_off() {
        let l = label(0.05, 1.2, 4, Some(3));
        let c = Criteria::default();
        assert_eq!(judge(&estimate(0.055, 1.25, 4, 0.9), Some(&l), &c), None);
        let p = judge(&estimate(0.065, 1.25, 4, 0.9), Some(&l), &c).unwrap();
        assert_eq!(p.reasons, "hs");
        assert!(
            (p.score - 1.5).abs() < 1e-9,
            "30 % over a 20 % tolerance: {}",
            p.score
        );
        let p = judge(&estimate(0.05, 1.5, 5, 0.9), Some(&l), &c).unwrap();
        assert_eq!(p.reasons, "tp,sector");
        assert!((p.score - 2.5).abs() < 1e-9, "{}", p.score);
        let no_sector = Criteria { sector: false, ..c };
        assert_eq!(judge(&estimate(0.05, 1.2, 5, 0.9), Some(&l), &no_sector), None);
    }

    #[test]
    fn unlabelled_windows_are_picked_where_the_model_is_least_sure() {
        let c = Criteria::default();
        assert_eq!(judge(&estimate(0.05, 1.2, 4, 0.8), None, &c), None);
        let p = judge(&estimate(0.05, 1.2, 4, 0.3), None, &c).unwrap();
        assert_eq!(p.reasons, "uncertain");
        assert!((p.max_probability - 0.3).abs() < 1e-12);
        assert!((p.score - 0.7).abs() < 1e-12);
        assert!(p.entropy > 0.5 && p.entropy < 1.0);
    }

    #[test]
    fn entropy_runs_from_sure_to_uniform() {
        let mut sure = [0.0; 12];
        sure[2] = 1.0;
        assert_eq!(normalised_entropy(&sure), 0.0);
        assert!((normalised_entropy(&[1.0 / 12.0; 12]) - 1.0).abs() < 1e-12);
        assert!(
            (normalised_entropy(&[2.0; 12]) - 1.0).abs() < 1e-12,
            "renormalised"
        );
    }

    #[test]
    fn a_limit_keeps_the_worst() {
        let kept = worst(vec![0.2, 0.9, 0.5, 0.7], |x| *x, Some(2));
        assert_eq!(kept, [0.9, 0.7]);
        assert_eq!(worst(vec![0.2, 0.9], |x| *x, None), [0.2, 0.9]);
    }
}
