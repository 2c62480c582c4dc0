//! Campaigns: many cases from a preset or a file, deterministic from one seed, split into
//! shards that hold the same cases whatever the shard count (case i belongs to shard i mod N).

mod run;

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::case::{stream, CaseConfig, CaseSummary, DpCase, Record, SeaConfig, TRUTH_HZ};
use super::imu::{ImuNoise, Rig};
use super::seas::field_sea;
use super::uncertainty::UncertaintySpec;
use super::waves::{Realisation, Spectrum, THESIS_SEA_STATES};
use crate::text::one_line;
pub use run::{manifest_path, run_campaign, CampaignRun, CampaignRunError, RunOptions};

/// The campaigns the project knows by name.
pub const PRESETS: [&str; 7] = [
    "thesis-irregular",
    "thesis-irregular-noisy",
    "thesis-regular",
    "realistic",
    "robust",
    "field",
    "basin-regular",
];

/// Most cases a campaign may hold: far more than any campaign runs, and few enough that every
/// case keeps random streams of its own (`1000 + index` stays below `UNCERTAINTY_STREAM`).
pub const MAX_CASES: usize = 10_000_000;

/// The presets whose cases carry the vessel, rig and sensor uncertainty by default.
const UNCERTAIN_PRESETS: [&str; 3] = ["robust", "field", "basin-regular"];

/// A campaign as a file describes it: a preset (with optional changes) or explicit cases.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignSpec {
    /// Name of the preset whose cases come first (one of [`PRESETS`]); absent (the default):
    /// only the explicit `cases`.
    #[serde(default)]
    pub preset: Option<String>,
    /// Number of cases of a preset (its own default when absent).
    #[serde(default)]
    pub count: Option<usize>,
    /// Seed of every random choice of the campaign.
    #[serde(default)]
    pub seed: u64,
    /// Duration \[s\] that replaces every case's own, explicit cases included; absent (the
    /// default): each case's (40 s for the thesis presets, 120 s for the others).
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// The distributions the preset cases' vessel, rig, sensors and DP tuning are drawn from;
    /// the `robust` ones for `robust`, `field` and `basin-regular` when absent, none for the others.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<UncertaintySpec>,
    /// Explicit cases (used as they are, after any preset cases).
    #[serde(default)]
    pub cases: Vec<CaseConfig>,
    /// Froude scale λ of the preset cases' seas and rig for a vessel of another size than
    /// CSAD: heights and lever arms × λ, periods × √λ (`simulate --vessel` sets it from the
    /// vessel's length, [`super::waves::froude_scale`]). Absent: Table 3 as it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sea_scale: Option<f64>,
    /// The preset cases' sea-state classes instead of Table 3's: each case draws a class
    /// uniformly, then Hs and Tp uniformly in its ranges (as section 7.1 draws Table 3), and
    /// keeps its preset's direction, spectrum shape and realisation; its label's sea state is
    /// the class's number (1 for the first). Given at the vessel's scale: `sea_scale` then
    /// scales only the rig.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sea_states: Option<Vec<SeaStateRanges>>,
}

/// Why a campaign cannot be expanded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CampaignError {
    /// The preset named is not one of [`PRESETS`].
    #[error("unknown preset {0:?}; the presets are {list}", list = PRESETS.join(", "))]
    UnknownPreset(String),
    /// A shard argument is not `K/N` with whole numbers 1 ≤ K ≤ N.
    #[error("shard {0}: must be K/N with 1 ≤ K ≤ N")]
    Shard(String),
    /// The campaign fails [`CampaignSpec::validate`]: a bad `sea_states` or `sea_scale`, a bad
    /// or repeated case id, no cases, or more than [`MAX_CASES`] (a bad `uncertainty` is
    /// [`CampaignError::Field`]).
    #[error("campaign: {0}")]
    Invalid(String),
    /// A field of the campaign's `uncertainty` is wrong.
    #[error("campaign: {0}")]
    Field(#[from] crate::text::FieldError),
}

/// Which part of a campaign (or of any batch of inputs: a dataset build) this run does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based.
    pub k: usize,
    /// Number of shards the batch is split into.
    pub n: usize,
}

impl Shard {
    /// The whole batch as one shard (1/1), the default when no shard is given.
    pub const ALL: Self = Self { k: 1, n: 1 };

    /// Reads `K/N` (spaces around either number allowed).
    pub fn parse(s: &str) -> Result<Self, CampaignError> {
        let (k, n) = s.split_once('/').ok_or_else(|| CampaignError::Shard(s.into()))?;
        let (k, n): (usize, usize) = (
            k.trim().parse().map_err(|_| CampaignError::Shard(s.into()))?,
            n.trim().parse().map_err(|_| CampaignError::Shard(s.into()))?,
        );
        if n == 0 || k == 0 || k > n {
            return Err(CampaignError::Shard(s.into()));
        }
        Ok(Self { k, n })
    }

    /// True when item `index` (0-based) belongs to this shard: index mod n = k − 1.
    pub fn holds(&self, index: usize) -> bool {
        index % self.n == self.k - 1
    }
}

/// What a dataset campaign keeps: the IMUs, the true CO acceleration (to check fusion against)
/// and, where asked, the true elevation (the floor no motion-based estimator beats).
fn record_for_dataset(rate: f64, elevation: bool) -> Record {
    Record {
        imu: true,
        motion_hz: 0.0,
        co_acceleration_hz: rate,
        wave_elevation_hz: if elevation { rate } else { 0.0 },
        pose_hz: 0.0,
        measurement_hz: 0.0,
        dp_hz: 0.0,
        truth_hz: TRUTH_HZ,
    }
}

/// Draws sea state uniformly among Table 3's four, then Hs and Tp uniformly in its ranges
/// (section 7.1).
fn table_3_draw<R: Rng>(rng: &mut R) -> (f64, f64) {
    let s = &THESIS_SEA_STATES[rng.random_range(0..THESIS_SEA_STATES.len())];
    (rng.random_range(s.hs.0..s.hs.1), rng.random_range(s.tp.0..s.tp.1))
}

/// Random stream of case `index`'s uncertainty draws, apart from its sea and sensors' streams.
const UNCERTAINTY_STREAM: u64 = 1 << 40;
/// Random stream of a `field` case's sea beyond its Table 3 draw (spreading, swell).
const FIELD_SEA_STREAM: u64 = 1 << 41;
/// Random stream of a case's draw from the campaign's own sea-state ranges.
const SEA_RANGES_STREAM: u64 = 1 << 42;

/// A sea-state class of a campaign's own (instead of Table 3's): Hs and Tp ranges at the
/// vessel's scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeaStateRanges {
    /// Significant wave height (regular waves: height) range \[m\].
    pub hs_m: (f64, f64),
    /// Peak period (regular waves: period) range \[s\].
    pub tp_s: (f64, f64),
}

/// Case `index` of a preset campaign with seed `seed`, with the preset's own uncertainty
/// (the `robust` distributions for `robust`, `field` and `basin-regular`); depends on nothing else.
pub fn preset_case(preset: &str, seed: u64, index: usize) -> Result<CaseConfig, CampaignError> {
    let mut case = nominal_preset_case(preset, seed, index)?;
    if UNCERTAIN_PRESETS.contains(&preset) {
        apply_uncertainty(&mut case, &UncertaintySpec::robust(), seed, index);
    }
    Ok(case)
}

/// Draws case `index`'s vessel, rig, sensors and DP tuning from `u` (a stream of its own, so
/// the sea and the noise draws stay those of the nominal case).
pub fn apply_uncertainty(case: &mut CaseConfig, u: &UncertaintySpec, seed: u64, index: usize) {
    let mut rng = stream(seed, UNCERTAINTY_STREAM + index as u64);
    let (p, scheme) = u.vessel.draw(&mut rng);
    case.vessel_perturbation = (!p.is_zero()).then_some(p);
    case.interpolation = scheme;
    let s = &u.sensors;
    if !s.rates_hz.is_empty() {
        let rate = s.rates_hz[rng.random_range(0..s.rates_hz.len())];
        case.imu_rate_hz = rate;
        let r = &mut case.record;
        r.co_acceleration_hz = rate;
        if r.wave_elevation_hz > 0.0 {
            r.wave_elevation_hz = rate;
        }
    }
    let rig = case.rig.get_or_insert_with(Rig::thesis_table_10);
    for imu in &mut rig.imus {
        if s.noise_scale.is_some() || s.accel_bias_std_m_s2 > 0.0 || s.gyro_bias_std_deg_s > 0.0 {
            imu.noise = s.draw_noise(&mut rng);
        }
        imu.errors = s.draw_errors(&mut rng);
    }
    case.dp.gains = u.draw_dp(&mut rng);
}

/// Case `index` of a preset as the data's own vessel with the preset's sensors.
fn nominal_preset_case(preset: &str, seed: u64, index: usize) -> Result<CaseConfig, CampaignError> {
    let mut rng = stream(seed, 1000 + index as u64);
    let case_seed: u64 = rng.random();
    let id = format!("{preset}-{index:06}");
    let elevation = matches!(preset, "realistic" | "robust" | "field" | "basin-regular");
    let base = |sea: SeaConfig, duration: f64, rate: f64, rig: Rig| CaseConfig {
        record: record_for_dataset(rate, elevation),
        id: id.clone(),
        duration_s: duration,
        dt_s: super::case::DEFAULT_DT_S,
        seed: case_seed,
        epoch_ns: 0,
        sea,
        drift: false,
        dp: DpCase::default(),
        imu_rate_hz: rate,
        rig: Some(rig),
        initial_offset: [0.0; 6],
        earth_rate_latitude_deg: None,
        vessel_perturbation: None,
        interpolation: Default::default(),
        sea_state: None,
    };
    // Section 7.1: 2000 cases for each of 12 directions, the sector centres.
    let sector_direction = (index % 12) as f64 * 30.0;
    Ok(match preset {
        "thesis-irregular" | "thesis-irregular-noisy" => {
            let (hs, tp) = table_3_draw(&mut rng);
            let rig = if preset.ends_with("noisy") {
                Rig::thesis_table_10().with_noise(ImuNoise::thesis())
            } else {
                Rig::thesis_table_10()
            };
            let sea = SeaConfig::Irregular {
                spectrum: Spectrum::Ittc { hs, tp },
                realisation: Realisation::THESIS,
                direction_deg: sector_direction,
            };
            base(sea, 40.0, 100.0, rig)
        }
        "thesis-regular" => {
            // Section 9.2: regular waves, perfect IMUs, sampled at 20 Hz like the lab.
            let (h, t) = table_3_draw(&mut rng);
            let phase = rng.random_range(0.0..std::f64::consts::TAU);
            let sea = SeaConfig::Regular {
                height_m: h,
                period_s: t,
                direction_deg: sector_direction,
                phase_rad: phase,
            };
            base(sea, 40.0, 20.0, Rig::thesis_table_10())
        }
        "basin-regular" => {
            // Regular waves as a basin runs them: Table 3's heights and periods, any heading,
            // 120 s (the DP settles and the memory transients decay), the lab's 20 Hz by default.
            let (h, t) = table_3_draw(&mut rng);
            let phase = rng.random_range(0.0..std::f64::consts::TAU);
            let direction = rng.random_range(0.0..360.0);
            let sea = SeaConfig::Regular {
                height_m: h,
                period_s: t,
                direction_deg: direction,
                phase_rad: phase,
            };
            base(
                sea,
                120.0,
                20.0,
                Rig::thesis_table_10().with_noise(ImuNoise::thesis()),
            )
        }
        "realistic" | "robust" | "field" => {
            let (hs, tp) = table_3_draw(&mut rng);
            let gamma = rng.random_range(1.0..5.0);
            let direction = rng.random_range(0.0..360.0);
            // Thesis noise plus a constant bias per IMU and axis, and a slow bias walk: gyro
            // bias N(0, 0.05°/s), accelerometer bias N(0, 0.01 m/s²).
            let mut rig = Rig::thesis_table_10();
            for imu in &mut rig.imus {
                let mut n = ImuNoise::thesis();
                for k in 0..3 {
                    n.gyro_bias_rad_s[k] =
                        0.05f64.to_radians() * rng.sample::<f64, _>(rand_distr::StandardNormal);
                    n.accel_bias_m_s2[k] = 0.01 * rng.sample::<f64, _>(rand_distr::StandardNormal);
                    n.gyro_bias_walk[k] = 1e-4;
                    n.accel_bias_walk[k] = 1e-4;
                }
                imu.noise = n;
            }
            let spectrum = Spectrum::Jonswap { hs, tp, gamma };
            let sea = if preset == "field" {
                // The same Table 3 draw, as the sea a vessel meets outside a basin: spread, or
                // with a swell (the label stays the draw; `seas::field_sea`).
                let mut rng = stream(seed, FIELD_SEA_STREAM + index as u64);
                field_sea(&mut rng, spectrum, direction, Realisation::REALISTIC)
            } else {
                SeaConfig::Irregular {
                    spectrum,
                    realisation: Realisation::REALISTIC,
                    direction_deg: direction,
                }
            };
            base(sea, 120.0, 20.0, rig)
        }
        other => return Err(CampaignError::UnknownPreset(other.into())),
    })
}

/// The default size of a preset campaign.
pub fn preset_count(preset: &str) -> usize {
    match preset {
        "thesis-irregular" | "thesis-irregular-noisy" => 24_000,
        "thesis-regular" | "basin-regular" => 2_400,
        _ => 6_000,
    }
}

impl CampaignSpec {
    /// Reads a campaign file's JSON (not yet checked: see [`CampaignSpec::validate`]). The error
    /// is serde_json's on one line: a key or name it quotes from the file has its control
    /// characters escaped. It does not name the file.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| one_line(&e.to_string()))
    }

    /// Preset `name` with seed `seed`, at its own count, duration, uncertainty and scale.
    pub fn preset(name: &str, seed: u64) -> Self {
        Self {
            preset: Some(name.into()),
            count: None,
            seed,
            duration_s: None,
            uncertainty: None,
            cases: Vec::new(),
            sea_scale: None,
            sea_states: None,
        }
    }

    /// The indices of the cases that `shard` holds, in order.
    pub fn cases_of(&self, shard: Shard) -> Vec<usize> {
        (0..self.len()).filter(|&i| shard.holds(i)).collect()
    }

    /// Number of cases in the whole campaign (saturating: [`CampaignSpec::validate`] refuses more
    /// than [`MAX_CASES`]).
    pub fn len(&self) -> usize {
        self.preset
            .as_deref()
            .map_or(0, |p| self.count.unwrap_or_else(|| preset_count(p)))
            .saturating_add(self.cases.len())
    }

    /// True when the campaign holds no case.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Case `index` of the campaign.
    pub fn case(&self, index: usize) -> Result<CaseConfig, CampaignError> {
        let from_preset = self.len() - self.cases.len();
        let mut c = if index < from_preset {
            let preset = self.preset.as_deref().expect("preset cases need a preset");
            match &self.uncertainty {
                None => preset_case(preset, self.seed, index)?,
                Some(u) => {
                    let mut c = nominal_preset_case(preset, self.seed, index)?;
                    apply_uncertainty(&mut c, u, self.seed, index);
                    c
                }
            }
        } else {
            let mut c = self.cases[index - from_preset].clone();
            if c.id.is_empty() {
                c.id = format!("case-{index:06}");
            }
            c
        };
        if let (Some(ranges), true) = (&self.sea_states, index < from_preset) {
            // The preset's own draw (its label), replaced by one from the campaign's ranges.
            let (hs0, tp0) = c.sea.labelled();
            let mut rng = stream(self.seed, SEA_RANGES_STREAM + index as u64);
            let k = rng.random_range(0..ranges.len());
            let r = ranges[k];
            let (hs, tp) = (
                rng.random_range(r.hs_m.0..r.hs_m.1),
                rng.random_range(r.tp_s.0..r.tp_s.1),
            );
            if hs0 > 0.0 && tp0 > 0.0 {
                c.sea = c.sea.rescaled(hs / hs0, tp / tp0);
                c.sea_state = Some(k as u8 + 1);
            }
        }
        if let (Some(lambda), true) = (self.sea_scale, index < from_preset) {
            if self.sea_states.is_none() {
                c.sea = c.sea.froude_scaled(lambda);
            }
            if let Some(rig) = &mut c.rig {
                for imu in &mut rig.imus {
                    imu.position_m = imu.position_m.map(|x| x * lambda);
                }
            }
        }
        if let Some(d) = self.duration_s {
            c.duration_s = d;
        }
        Ok(c)
    }

    /// Froude-scales a preset's seas and rig to a vessel of length `lpp` \[m\] when no scale
    /// is set: λ = Lpp / Lpp(CSAD), since the presets are CSAD's basin seas. Returns the λ
    /// applied, or `None` when the campaign is not a preset, has a scale, or λ is 1.
    pub fn scale_to_vessel(&mut self, lpp: f64) -> Option<f64> {
        if self.sea_scale.is_some() || self.preset.is_none() {
            return None;
        }
        let l = super::waves::froude_scale(lpp);
        (l != 1.0).then(|| {
            self.sea_scale = Some(l);
            l
        })
    }

    /// Checks the preset name and that explicit case ids are unique file names.
    pub fn validate(&self) -> Result<(), CampaignError> {
        if let Some(p) = &self.preset {
            if !PRESETS.contains(&p.as_str()) {
                return Err(CampaignError::UnknownPreset(p.clone()));
            }
        }
        if let Some(u) = &self.uncertainty {
            u.validate()?;
        }
        if let Some(r) = &self.sea_states {
            if r.is_empty() || r.len() > 255 {
                return Err(CampaignError::Invalid("sea_states: give 1 to 255 classes".into()));
            }
            for (k, c) in r.iter().enumerate() {
                for (name, (lo, hi)) in [("hs_m", c.hs_m), ("tp_s", c.tp_s)] {
                    if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo < hi) {
                        return Err(CampaignError::Invalid(format!(
                            "sea_states[{k}].{name} [{lo}, {hi}]: give 0 < MIN < MAX"
                        )));
                    }
                }
            }
        }
        if let Some(l) = self.sea_scale {
            if !(l.is_finite() && l > 0.0) {
                return Err(CampaignError::Invalid(format!(
                    "sea_scale {l}: must be a positive number"
                )));
            }
        }
        let mut ids = std::collections::BTreeSet::new();
        for (k, c) in self.cases.iter().enumerate() {
            if !c.id.is_empty()
                && !c
                    .id
                    .chars()
                    .all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch))
            {
                return Err(CampaignError::Invalid(format!(
                    "cases[{k}].id {:?}: letters, digits, '-', '_' or '.' only",
                    c.id
                )));
            }
            if !c.id.is_empty() && !ids.insert(c.id.clone()) {
                return Err(CampaignError::Invalid(format!(
                    "cases[{k}].id {:?} is used twice",
                    c.id
                )));
            }
        }
        if self.is_empty() {
            return Err(CampaignError::Invalid(
                "no cases: give a preset or a list of cases".into(),
            ));
        }
        if self.len() > MAX_CASES {
            return Err(CampaignError::Invalid(format!(
                "{} cases: a campaign holds at most {MAX_CASES}",
                self.len()
            )));
        }
        Ok(())
    }
}

/// One manifest row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ManifestRow {
    /// Index of the case in the campaign (0-based).
    pub index: usize,
    /// File the case was written to (empty when the case could not be built).
    pub file: String,
    /// The case's id.
    pub case_id: String,
    /// The case's own seed (0 when the case could not be built).
    pub seed: u64,
    /// `ok` or `failed`.
    pub status: String,
    /// `regular` or `irregular` (empty for a failed case).
    pub kind: String,
    /// `ittc`, `jonswap`, `two-peaked`, `regular` or `calm` (empty for a failed case).
    pub spectrum: String,
    /// The label's Hs \[m\] (a regular wave's height).
    pub hs: Option<f64>,
    /// The label's Tp \[s\] (a regular wave's period).
    pub tp: Option<f64>,
    /// The label's relative wave direction β \[deg\], in [0, 360).
    pub direction_deg: Option<f64>,
    /// The label's direction sector, 1 to 12.
    pub sector: Option<u8>,
    /// Why the case failed (empty when it did not).
    pub error: String,
    /// The force RAOs' interpolation scheme of the case (`complex-linear`, `amplitude-phase`;
    /// empty for a failed case).
    pub interpolation: String,
    /// Uncoupled natural periods of heave, roll and pitch \[s\] of a perturbed vessel.
    pub natural_periods_s: Option<[f64; 3]>,
    /// IMU samples lost to dropouts and gaps, when any sensor had timing errors.
    pub samples_lost: Option<u64>,
}

impl ManifestRow {
    /// The CSV header line of `manifest.csv`, in the column order of [`ManifestRow::to_csv`].
    pub const HEADER: &'static str = "index,file,case_id,seed,status,kind,spectrum,hs_m,tp_s,direction_deg,sector,error,\
                                      interpolation,heave_period_s,roll_period_s,pitch_period_s,imu_samples_lost";

    /// The row of a case that ran, from its configuration and summary.
    pub fn ok(index: usize, file: &str, case: &CaseConfig, s: &CaseSummary) -> Self {
        let spectrum = match &case.sea {
            SeaConfig::Irregular { spectrum, .. } | SeaConfig::ShortCrested { spectrum, .. } => {
                spectrum.label_name().to_string()
            }
            SeaConfig::TwoPeaked { .. } => "two-peaked".into(),
            SeaConfig::Regular { .. } => "regular".into(),
            SeaConfig::Calm {} => "calm".into(),
        };
        Self {
            index,
            file: file.into(),
            case_id: case.id.clone(),
            seed: case.seed,
            status: "ok".into(),
            kind: format!("{:?}", s.kind).to_lowercase(),
            spectrum,
            hs: Some(s.hs),
            tp: Some(s.tp),
            direction_deg: Some(s.direction_deg),
            sector: Some(s.sector),
            error: String::new(),
            interpolation: case.interpolation.name().into(),
            natural_periods_s: s.vessel.as_ref().map(|v| v.natural_periods_s),
            samples_lost: s.samples_lost,
        }
    }

    /// The row of a case that failed with `error`.
    pub fn failed(index: usize, file: &str, case_id: &str, seed: u64, error: &str) -> Self {
        Self {
            index,
            file: file.into(),
            case_id: case_id.into(),
            seed,
            status: "failed".into(),
            kind: String::new(),
            spectrum: String::new(),
            hs: None,
            tp: None,
            direction_deg: None,
            sector: None,
            error: error.into(),
            interpolation: String::new(),
            natural_periods_s: None,
            samples_lost: None,
        }
    }

    /// The row as CSV (RFC 4180 quoting of the free-text fields).
    pub fn to_csv(&self) -> String {
        let q = |s: &str| {
            if s.contains([',', '"', '\n']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_string()
            }
        };
        let o = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
        let period = |k: usize| o(self.natural_periods_s.map(|p| p[k]));
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.index,
            q(&self.file),
            q(&self.case_id),
            self.seed,
            self.status,
            self.kind,
            self.spectrum,
            o(self.hs),
            o(self.tp),
            o(self.direction_deg),
            self.sector.map(|s| s.to_string()).unwrap_or_default(),
            q(&self.error),
            self.interpolation,
            period(0),
            period(1),
            period(2),
            self.samples_lost.map(|n| n.to_string()).unwrap_or_default(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_froude_scaled_campaign_is_table_3_at_the_vessel_size() {
        // λ = 4: every Hs and IMU lever arm four times the unscaled case's, every Tp twice;
        // directions, seeds and everything else the same.
        let plain = CampaignSpec::preset("robust", 3);
        let scaled = CampaignSpec {
            sea_scale: Some(4.0),
            ..plain.clone()
        };
        for i in 0..20 {
            let (a, b) = (plain.case(i).unwrap(), scaled.case(i).unwrap());
            let (SeaConfig::Irregular { spectrum: sa, .. }, SeaConfig::Irregular { spectrum: sb, .. }) =
                (&a.sea, &b.sea)
            else {
                panic!("robust cases are irregular seas");
            };
            let (
                Spectrum::Jonswap { hs, tp, gamma },
                Spectrum::Jonswap {
                    hs: hs4,
                    tp: tp4,
                    gamma: g4,
                },
            ) = (*sa, *sb)
            else {
                panic!("JONSWAP");
            };
            assert!((hs4 / hs - 4.0).abs() < 1e-12 && (tp4 / tp - 2.0).abs() < 1e-12 && gamma == g4);
            assert_eq!(a.sea.direction_deg(), b.sea.direction_deg());
            for (x, y) in a
                .rig
                .as_ref()
                .unwrap()
                .imus
                .iter()
                .zip(&b.rig.as_ref().unwrap().imus)
            {
                for k in 0..3 {
                    assert!((y.position_m[k] - 4.0 * x.position_m[k]).abs() < 1e-12);
                }
            }
            assert_eq!(
                (a.seed, a.duration_s, a.vessel_perturbation.clone()),
                (b.seed, b.duration_s, b.vessel_perturbation.clone())
            );
        }
    }

    #[test]
    fn a_campaign_of_its_own_sea_states_draws_from_them_and_labels_by_them() {
        // Two classes at a full-scale vessel's size: every case's Hs and Tp in one of them,
        // its label class that one's number, the preset's direction kept.
        let ranges = vec![
            SeaStateRanges {
                hs_m: (1.0, 2.5),
                tp_s: (6.0, 8.0),
            },
            SeaStateRanges {
                hs_m: (2.5, 4.0),
                tp_s: (8.0, 11.0),
            },
        ];
        let plain = CampaignSpec::preset("robust", 4);
        let own = CampaignSpec {
            sea_states: Some(ranges.clone()),
            ..plain.clone()
        };
        own.validate().unwrap();
        let mut seen = [0usize; 2];
        for i in 0..40 {
            let (a, b) = (plain.case(i).unwrap(), own.case(i).unwrap());
            let SeaConfig::Irregular { spectrum, .. } = &b.sea else {
                panic!("robust cases are irregular seas");
            };
            let k = b.sea_state.expect("a class") as usize - 1;
            seen[k] += 1;
            let r = ranges[k];
            assert!(
                (r.hs_m.0..r.hs_m.1).contains(&spectrum.hs())
                    && (r.tp_s.0..r.tp_s.1).contains(&spectrum.tp())
            );
            assert_eq!(a.sea.direction_deg(), b.sea.direction_deg());
        }
        assert!(seen[0] > 5 && seen[1] > 5, "{seen:?}");
        let bad = CampaignSpec {
            sea_states: Some(vec![SeaStateRanges {
                hs_m: (2.0, 1.0),
                tp_s: (6.0, 8.0),
            }]),
            ..plain
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("sea_states[0].hs_m"));
    }

    #[test]
    fn shards_partition_the_campaign_whatever_their_number() {
        let spec = CampaignSpec {
            count: Some(50),
            ..CampaignSpec::preset("thesis-irregular", 9)
        };
        let whole: Vec<CaseConfig> = (0..spec.len()).map(|i| spec.case(i).unwrap()).collect();
        for n in [1usize, 3, 7] {
            let mut seen = vec![0; spec.len()];
            for k in 1..=n {
                let shard = Shard { k, n };
                for (i, c) in whole.iter().enumerate().filter(|(i, _)| shard.holds(*i)) {
                    seen[i] += 1;
                    assert_eq!(&spec.case(i).unwrap(), c, "case {i} is the same in every split");
                }
            }
            assert!(
                seen.iter().all(|&s| s == 1),
                "every case in exactly one of {n} shards"
            );
        }
        assert!(Shard::parse("0/3").is_err() && Shard::parse("4/3").is_err() && Shard::parse("x").is_err());
        assert_eq!(Shard::parse("2/3").unwrap(), Shard { k: 2, n: 3 });
    }

    #[test]
    fn the_thesis_preset_follows_section_7_1() {
        let spec = CampaignSpec::preset("thesis-irregular", 1);
        assert_eq!(spec.len(), 24_000);
        let mut per_direction = [0usize; 12];
        for i in 0..1200 {
            let c = spec.case(i).unwrap();
            let SeaConfig::Irregular {
                spectrum: Spectrum::Ittc { hs, tp },
                realisation,
                direction_deg,
            } = c.sea
            else {
                panic!("ITTC irregular sea")
            };
            assert_eq!(realisation, Realisation::THESIS);
            assert!(THESIS_SEA_STATES
                .iter()
                .any(|s| hs >= s.hs.0 && hs < s.hs.1 && tp >= s.tp.0 && tp < s.tp.1));
            per_direction[(direction_deg / 30.0) as usize] += 1;
            assert_eq!((c.duration_s, c.imu_rate_hz), (40.0, 100.0));
            assert!(c.rig.unwrap().imus.iter().all(|imu| imu.noise.is_silent()));
        }
        assert!(per_direction.iter().all(|&n| n == 100), "{per_direction:?}");
    }

    #[test]
    fn unknown_presets_are_named() {
        let e = CampaignSpec::preset("stormy", 0)
            .validate()
            .unwrap_err()
            .to_string();
        assert!(e.contains("stormy") && e.contains("thesis-irregular"), "{e}");
    }
}
