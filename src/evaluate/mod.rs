//! `evaluate`: how far estimates are from their labels, in the reference thesis' terms
//! (section 9: mean absolute percentage error of Hs and Tp with its standard deviation; sector
//! accuracy and the confusion matrix) and more: bias, 90th percentile, ±1-sector accuracy, per
//! sea state. The pure core takes (estimate, label) pairs; [`output`] gathers them from annotated
//! recordings.

pub mod dataset;
pub mod floor;
pub mod output;
pub mod plots;

use std::collections::BTreeMap;

use serde::Serialize;

/// One estimate with the label it should match.
#[derive(Debug, Clone, PartialEq)]
pub struct Pair {
    /// The label's significant wave height Hs \[m\].
    pub hs_true: f64,
    /// The label's peak period Tp \[s\].
    pub tp_true: f64,
    /// The label's direction sector, 1 to 12.
    pub sector_true: u8,
    /// The label's relative wave direction β \[deg\].
    pub direction_true: f64,
    /// The label's sea state code (Table 3 of the reference thesis), when it has one.
    pub sea_state: Option<u8>,
    /// Estimated Hs \[m\].
    pub hs: f64,
    /// Estimated Tp \[s\].
    pub tp: f64,
    /// Estimated direction sector, 1 to 12.
    pub sector: u8,
    /// The estimate's standard deviation of ln Hs, when it has one.
    pub hs_log_std: Option<f64>,
    /// The estimate's standard deviation of ln Tp, when it has one.
    pub tp_log_std: Option<f64>,
    /// The probability the estimate gave its sector.
    pub confidence: Option<f64>,
    /// Whether the estimate said its window was in the model's domain.
    pub in_domain: Option<bool>,
}

impl Pair {
    /// The pair as a bare estimate: no uncertainty, no confidence, no domain.
    pub fn bare(self) -> Self {
        Self {
            hs_log_std: None,
            tp_log_std: None,
            confidence: None,
            in_domain: None,
            ..self
        }
    }
}

/// How honest the stated uncertainty is: the share of truths inside the central 50 % and 90 %
/// intervals (a calibrated model covers 50 % and 90 %); the sectors' calibration is
/// [`SectorCalibration`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// Number of pairs that state both standard deviations.
    pub n: usize,
    /// Share of true Hs inside the central 50 % interval hs·exp(±Z50 σ), 0 to 1.
    pub hs_coverage_50: f64,
    /// Share of true Hs inside the central 90 % interval hs·exp(±Z90 σ), 0 to 1.
    pub hs_coverage_90: f64,
    /// Share of true Tp inside the central 50 % interval tp·exp(±Z50 σ), 0 to 1.
    pub tp_coverage_50: f64,
    /// Share of true Tp inside the central 90 % interval tp·exp(±Z90 σ), 0 to 1.
    pub tp_coverage_90: f64,
    /// Mean stated standard deviation of ln Hs.
    pub hs_mean_log_std: f64,
    /// Mean stated standard deviation of ln Tp.
    pub tp_mean_log_std: f64,
}

/// The standard normal's 75th percentile: a central 50 % interval is ±Z50 σ.
pub const Z50: f64 = 0.674_489_750_196_081_7;

/// Coverage of the pairs that state standard deviations; `None` when none does.
pub fn calibration(pairs: &[Pair]) -> Option<Calibration> {
    let with: Vec<(&Pair, f64, f64)> = pairs
        .iter()
        .filter_map(|p| Some((p, p.hs_log_std?, p.tp_log_std?)))
        .collect();
    if with.is_empty() {
        return None;
    }
    let n = with.len() as f64;
    // |ln(truth / estimate)| in standard deviations, once per pair and quantity.
    let z = |est: f64, truth: f64, s: f64| (truth / est).ln().abs() / s.max(1e-12);
    let z_hs: Vec<f64> = with.iter().map(|(p, s, _)| z(p.hs, p.hs_true, *s)).collect();
    let z_tp: Vec<f64> = with.iter().map(|(p, _, s)| z(p.tp, p.tp_true, *s)).collect();
    let cover = |z: &[f64], k: f64| z.iter().filter(|v| **v <= k).count() as f64 / n;
    let z90 = crate::annotate::Z90;
    Some(Calibration {
        n: with.len(),
        hs_coverage_50: cover(&z_hs, Z50),
        hs_coverage_90: cover(&z_hs, z90),
        tp_coverage_50: cover(&z_tp, Z50),
        tp_coverage_90: cover(&z_tp, z90),
        hs_mean_log_std: with.iter().map(|w| w.1).sum::<f64>() / n,
        tp_mean_log_std: with.iter().map(|w| w.2).sum::<f64>() / n,
    })
}

/// One confidence bin of the reliability diagram.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReliabilityBin {
    /// Lower edge of the bin's confidences (lo, hi]; the first bin holds 0 too.
    pub lo: f64,
    /// Upper edge of the bin's confidences, included.
    pub hi: f64,
    /// Number of estimates in the bin.
    pub n: usize,
    /// Mean stated probability of the chosen sector.
    pub confidence: f64,
    /// Share of those sectors that were right.
    pub accuracy: f64,
}

/// The sectors' calibration: expected calibration error over ten equal-width confidence bins
/// (Guo et al. 2017, "On calibration of modern neural networks": Σ_b n_b/n |acc_b − conf_b|).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SectorCalibration {
    /// Number of pairs that state the probability of their sector.
    pub n: usize,
    /// Expected calibration error, 0 to 1.
    pub ece: f64,
    /// The bins 0.1 wide over [0, 1] that hold an estimate, in order.
    pub bins: Vec<ReliabilityBin>,
}

/// Calibration of the pairs that state the probability of their sector; `None` when none does.
pub fn sector_calibration(pairs: &[Pair]) -> Option<SectorCalibration> {
    let with: Vec<(f64, bool)> = pairs
        .iter()
        .filter_map(|p| Some((p.confidence?, p.sector == p.sector_true)))
        .collect();
    if with.is_empty() {
        return None;
    }
    let mut bins = Vec::new();
    let mut ece = 0.0;
    for b in 0..10 {
        let (lo, hi) = (b as f64 / 10.0, (b + 1) as f64 / 10.0);
        let inside: Vec<&(f64, bool)> = with
            .iter()
            .filter(|(c, _)| (*c > lo || b == 0) && *c <= hi)
            .collect();
        if inside.is_empty() {
            continue;
        }
        let m = inside.len() as f64;
        let confidence = inside.iter().map(|x| x.0).sum::<f64>() / m;
        let accuracy = inside.iter().filter(|x| x.1).count() as f64 / m;
        ece += m / with.len() as f64 * (accuracy - confidence).abs();
        bins.push(ReliabilityBin {
            lo,
            hi,
            n: inside.len(),
            confidence,
            accuracy,
        });
    }
    Some(SectorCalibration {
        n: with.len(),
        ece,
        bins,
    })
}

/// Statistics of percentage errors 100·(estimate − truth)/truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Number of pairs.
    pub n: usize,
    /// Mean of |error| [%] (the thesis' figure).
    pub mean_abs_pct: f64,
    /// Standard deviation of |error| [%] (as the thesis reports it).
    pub std_abs_pct: f64,
    /// Mean signed error [%].
    pub bias_pct: f64,
    /// 90th percentile of |error| [%].
    pub p90_abs_pct: f64,
    /// Largest |error| [%].
    pub max_abs_pct: f64,
}

/// Percentage-error statistics; `None` for no pairs.
pub fn error_stats(pct: &[f64]) -> Option<ErrorStats> {
    if pct.is_empty() {
        return None;
    }
    let n = pct.len() as f64;
    let abs: Vec<f64> = pct.iter().map(|e| e.abs()).collect();
    let mean = abs.iter().sum::<f64>() / n;
    let var = abs.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    Some(ErrorStats {
        n: pct.len(),
        mean_abs_pct: mean,
        std_abs_pct: var.sqrt(),
        bias_pct: pct.iter().sum::<f64>() / n,
        p90_abs_pct: percentile(&abs, 0.9),
        max_abs_pct: abs.iter().copied().fold(0.0, f64::max),
    })
}

/// The q-quantile by linear interpolation between order statistics (Hyndman & Fan type 7).
pub fn percentile(x: &[f64], q: f64) -> f64 {
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    let h = (s.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    s[lo] + (h - lo as f64) * (s[hi] - s[lo])
}

/// Cyclic distance between two sectors (1–12): 0 to 6.
pub fn sector_distance(a: u8, b: u8) -> u8 {
    let d = (i16::from(a) - i16::from(b)).rem_euclid(12) as u8;
    d.min(12 - d)
}

/// Sector scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SectorStats {
    /// Number of pairs.
    pub n: usize,
    /// Share of pairs whose sector is right, 0 to 1.
    pub accuracy: f64,
    /// Right or one sector off (30° sectors: within ±45° of the true direction's sector centre).
    pub within_one: f64,
    /// confusion[true − 1][estimated − 1]
    pub confusion: [[usize; 12]; 12],
}

/// Sector scores of the pairs (sectors outside 1 to 12 taken as the nearest); `None` for no pairs.
pub fn sector_stats(pairs: &[Pair]) -> Option<SectorStats> {
    if pairs.is_empty() {
        return None;
    }
    let mut confusion = [[0usize; 12]; 12];
    let (mut right, mut near) = (0usize, 0usize);
    for p in pairs {
        let (t, e) = (p.sector_true.clamp(1, 12), p.sector.clamp(1, 12));
        confusion[usize::from(t) - 1][usize::from(e) - 1] += 1;
        let d = sector_distance(t, e);
        right += usize::from(d == 0);
        near += usize::from(d <= 1);
    }
    let n = pairs.len() as f64;
    Some(SectorStats {
        n: pairs.len(),
        accuracy: right as f64 / n,
        within_one: near as f64 / n,
        confusion,
    })
}

fn pct(est: f64, truth: f64) -> f64 {
    100.0 * (est - truth) / truth
}

/// Hs, Tp and sector scores of a set of pairs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scores {
    /// Percentage errors of Hs; `None` for no pairs.
    pub hs: Option<ErrorStats>,
    /// Percentage errors of Tp; `None` for no pairs.
    pub tp: Option<ErrorStats>,
    /// Sector scores; `None` for no pairs.
    pub sector: Option<SectorStats>,
    /// Coverage of the stated Hs and Tp intervals; `None` when no estimate states them.
    pub calibration: Option<Calibration>,
    /// Calibration of the stated sector probabilities; `None` when no estimate states one.
    pub sector_calibration: Option<SectorCalibration>,
    /// Share of the estimates flagged outside their model's domain, where they say.
    pub flagged: Option<f64>,
}

/// Every score of `pairs`: Hs, Tp, sector, calibration and the flagged share.
pub fn scores(pairs: &[Pair]) -> Scores {
    let said: Vec<bool> = pairs.iter().filter_map(|p| p.in_domain).collect();
    Scores {
        hs: error_stats(&pairs.iter().map(|p| pct(p.hs, p.hs_true)).collect::<Vec<_>>()),
        tp: error_stats(&pairs.iter().map(|p| pct(p.tp, p.tp_true)).collect::<Vec<_>>()),
        sector: sector_stats(pairs),
        calibration: calibration(pairs),
        sector_calibration: sector_calibration(pairs),
        flagged: (!said.is_empty()).then(|| said.iter().filter(|d| !**d).count() as f64 / said.len() as f64),
    }
}

/// The whole report: overall and per sea state (Table 3 numbers; `unknown` for others).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// What was evaluated, in words.
    pub what: String,
    /// Scores of all the pairs.
    pub overall: Scores,
    /// Scores of the pairs of each sea state, keyed by its code as text (`unknown`: none).
    pub by_sea_state: BTreeMap<String, Scores>,
}

/// The report on `pairs`, titled `what`: overall and per sea state.
pub fn report(what: &str, pairs: &[Pair]) -> Report {
    let mut groups: BTreeMap<String, Vec<Pair>> = BTreeMap::new();
    for p in pairs {
        let key = p
            .sea_state
            .map_or_else(|| "unknown".to_string(), |s| s.to_string());
        groups.entry(key).or_default().push(p.clone());
    }
    Report {
        what: what.to_string(),
        overall: scores(pairs),
        by_sea_state: groups.into_iter().map(|(k, v)| (k, scores(&v))).collect(),
    }
}

/// A line a person reads: the thesis' three figures and the rest.
pub fn summary_line(s: &Scores) -> String {
    let e = |x: &Option<ErrorStats>| {
        x.as_ref().map_or_else(
            || "-".to_string(),
            |x| {
                format!(
                    "{:.3} % (std {:.3}, bias {:+.3}, p90 {:.3})",
                    x.mean_abs_pct, x.std_abs_pct, x.bias_pct, x.p90_abs_pct
                )
            },
        )
    };
    let sec = s.sector.as_ref().map_or_else(
        || "-".to_string(),
        |x| {
            format!(
                "{:.2} % (±1 sector {:.2} %)",
                100.0 * x.accuracy,
                100.0 * x.within_one
            )
        },
    );
    let mut line = format!("Hs {}; Tp {}; sector {}", e(&s.hs), e(&s.tp), sec);
    if let Some(c) = &s.calibration {
        line += &format!(
            "; 50/90 % intervals cover Hs {:.1}/{:.1} %, Tp {:.1}/{:.1} %",
            100.0 * c.hs_coverage_50,
            100.0 * c.hs_coverage_90,
            100.0 * c.tp_coverage_50,
            100.0 * c.tp_coverage_90
        );
    }
    if let Some(c) = &s.sector_calibration {
        line += &format!("; sector ECE {:.3}", c.ece);
    }
    if let Some(f) = s.flagged {
        line += &format!("; {:.1} % flagged", 100.0 * f);
    }
    line
}

/// Least-squares line y = a + b x (for the estimate-against-truth plots).
pub fn regression(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = x.len() as f64;
    if x.len() < 2 {
        return None;
    }
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let b = sxy / sxx;
    Some((my - b * mx, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(hs_true: f64, hs: f64, sector_true: u8, sector: u8) -> Pair {
        Pair {
            hs_true,
            tp_true: 1.0,
            sector_true,
            direction_true: 0.0,
            sea_state: Some(3),
            hs,
            tp: 1.0,
            sector,
            hs_log_std: None,
            tp_log_std: None,
            confidence: None,
            in_domain: None,
        }
    }

    #[test]
    fn coverage_counts_truths_inside_the_log_intervals() {
        // σ = 0.1 in ln Hs: the 90 % interval is ±16.4 % in the log, the 50 % one ±6.7 %.
        let mut p: Vec<Pair> = [0.0, 0.05, 0.1, 0.2]
            .iter()
            .map(|d: &f64| Pair {
                hs_log_std: Some(0.1),
                tp_log_std: Some(0.1),
                ..pair(1.0, d.exp(), 1, 1)
            })
            .collect();
        p.push(pair(1.0, 1.0, 1, 1)); // no σ: not counted
        let c = calibration(&p).unwrap();
        assert_eq!(c.n, 4);
        assert!((c.hs_coverage_50 - 0.5).abs() < 1e-12); // 0 and 0.05 inside ±0.067
        assert!((c.hs_coverage_90 - 0.75).abs() < 1e-12); // 0.2 outside ±0.164
        assert!((c.tp_coverage_90 - 1.0).abs() < 1e-12); // Tp exact
        assert!(calibration(&[pair(1.0, 1.0, 1, 1)]).is_none());
    }

    #[test]
    fn a_calibrated_sector_head_has_no_calibration_error() {
        // Confidence 0.75, right 3 times in 4: ECE 0; always right at 0.5: ECE 0.5.
        let p: Vec<Pair> = (0..4)
            .map(|k| Pair {
                confidence: Some(0.75),
                ..pair(1.0, 1.0, 1, if k == 0 { 2 } else { 1 })
            })
            .collect();
        let c = sector_calibration(&p).unwrap();
        assert!(c.ece.abs() < 1e-12 && c.bins.len() == 1 && c.bins[0].n == 4);
        let q: Vec<Pair> = (0..4)
            .map(|_| Pair {
                confidence: Some(0.5),
                ..pair(1.0, 1.0, 1, 1)
            })
            .collect();
        assert!((sector_calibration(&q).unwrap().ece - 0.5).abs() < 1e-12);
    }

    #[test]
    fn percentage_errors_as_the_thesis_reports_them() {
        let s = error_stats(&[10.0, -10.0, 20.0, 0.0]).unwrap();
        assert_eq!(s.mean_abs_pct, 10.0);
        assert_eq!(s.bias_pct, 5.0);
        // Sample std of |e| = {10, 10, 20, 0}: sqrt(200/3).
        assert!((s.std_abs_pct - (200.0f64 / 3.0).sqrt()).abs() < 1e-12);
        // Type-7 p90 of {0, 10, 10, 20}: 10 + 0.7·10.
        assert!((s.p90_abs_pct - 17.0).abs() < 1e-12);
        assert!(error_stats(&[]).is_none());
    }

    #[test]
    fn sectors_wrap_around() {
        assert_eq!(sector_distance(1, 12), 1);
        assert_eq!(sector_distance(12, 1), 1);
        assert_eq!(sector_distance(3, 9), 6);
        let s = sector_stats(&[pair(1.0, 1.0, 1, 1), pair(1.0, 1.0, 1, 12), pair(1.0, 1.0, 4, 7)]).unwrap();
        assert!((s.accuracy - 1.0 / 3.0).abs() < 1e-12);
        assert!((s.within_one - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.confusion[0][11], 1);
        assert_eq!(s.confusion[3][6], 1);
    }

    #[test]
    fn the_report_groups_by_sea_state() {
        let mut p = vec![pair(0.1, 0.11, 2, 2), pair(0.1, 0.09, 2, 2)];
        p[1].sea_state = None;
        let r = report("test", &p);
        assert_eq!(r.by_sea_state.len(), 2);
        assert!((r.overall.hs.as_ref().unwrap().mean_abs_pct - 10.0).abs() < 1e-9);
        assert!(summary_line(&r.overall).contains("Hs 10.000 %"));
    }

    #[test]
    fn regression_recovers_a_line() {
        let x = [1.0, 2.0, 3.0, 4.0];
        let y: Vec<f64> = x.iter().map(|v| 0.5 + 2.0 * v).collect();
        let (a, b) = regression(&x, &y).unwrap();
        assert!((a - 0.5).abs() < 1e-12 && (b - 2.0).abs() < 1e-12);
    }
}
