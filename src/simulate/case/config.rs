//! The case file: what one simulated case is (its sea, DP, record and sensors), with the
//! defaults of every field.

use super::*;

/// Default length of a record \[s\] (`duration_s`, `--duration`).
pub const DEFAULT_DURATION_S: f64 = 40.0;
/// Default integration step \[s\] (`dt_s`, `--dt`; thesis eq. 10 by classical RK4).
pub const DEFAULT_DT_S: f64 = 0.01;
/// Default IMU sample rate \[Hz\] (`imu_rate_hz`, `--imu-rate`).
pub const DEFAULT_IMU_RATE_HZ: f64 = 100.0;
/// Default standard deviations of the position measurement the DP reads, as case files give
/// them (`dp.measurement_noise`): north and east \[m\], heading \[deg\]. Qualisys-like, the same
/// numbers as [`PositionSensor::qualisys`].
pub const DEFAULT_MEASUREMENT_NOISE: [f64; 2] =
    [dp::QUALISYS_SIGMA_POSITION_M, dp::QUALISYS_SIGMA_HEADING_DEG];

fn default_duration() -> f64 {
    DEFAULT_DURATION_S
}
fn default_dt() -> f64 {
    DEFAULT_DT_S
}
fn default_imu_rate() -> f64 {
    DEFAULT_IMU_RATE_HZ
}

/// The sea of a case. Directions are relative to the DP set-point heading \[deg\] (the
/// vessel's heading at t = 0 unless `initial_offset` turns it), waves going to (0 following,
/// 90 towards starboard, 180 head sea).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SeaConfig {
    /// No waves: free decay from `initial_offset`, or DP alone. Writes no sea-state label.
    Calm {},
    /// One regular (Airy) wave (thesis eq. 52 with one component).
    Regular {
        /// Wave height H, crest to trough \[m\] (the amplitude is H/2).
        height_m: f64,
        /// Wave period T \[s\]; it must lie within the vessel data's frequencies.
        period_s: f64,
        /// Relative direction \[deg\], waves going to.
        direction_deg: f64,
        /// Phase of the wave at the origin at t = 0 \[rad\]; default 0.
        #[serde(default)]
        phase_rad: f64,
    },
    /// A long-crested irregular sea of a spectrum (thesis eq. 52–54).
    Irregular {
        /// The spectrum (ITTC or JONSWAP, in Hs \[m\] and Tp \[s\]).
        spectrum: Spectrum,
        /// How the spectrum is cut into components; default [`Realisation::REALISTIC`] (200
        /// binned components).
        #[serde(default = "realistic")]
        realisation: Realisation,
        /// Relative direction \[deg\], waves going to.
        direction_deg: f64,
    },
    /// The `irregular` sea spread in direction by cos-2s with exponent `spreading` (s ≥ 1)
    /// about `direction_deg`: the same components as the irregular sea of the same seed, each
    /// given its own direction from a separate random stream.
    ShortCrested {
        /// The spectrum (ITTC or JONSWAP, in Hs \[m\] and Tp \[s\]).
        spectrum: Spectrum,
        /// How the spectrum is cut into components; default [`Realisation::REALISTIC`].
        #[serde(default = "realistic")]
        realisation: Realisation,
        /// Mean relative direction θ₀ \[deg\], waves going to.
        direction_deg: f64,
        /// cos-2s spreading exponent s ≥ 1 (DNV-RP-C205 §3.5.8); no default.
        spreading: f64,
    },
    /// A wind sea and a swell, each realised by `realisation` about its own peak, with its own
    /// direction and spreading. Labelled by the total Hs and the dominant system's Tp and
    /// direction (`seas.rs`).
    TwoPeaked {
        /// The wind sea: its spectrum, direction \[deg\] and spreading.
        wind_sea: WaveSystem,
        /// The swell: its spectrum, direction \[deg\] and spreading.
        swell: WaveSystem,
        /// How each system's spectrum is cut into components; default
        /// [`Realisation::REALISTIC`].
        #[serde(default = "realistic")]
        realisation: Realisation,
    },
}

fn realistic() -> Realisation {
    Realisation::REALISTIC
}

impl SeaConfig {
    /// The (Hs, Tp) its label carries: a regular wave's height and period; a spectrum's Hs
    /// and Tp; a two-peaked sea's total Hs and its dominant system's Tp; calm water (0, 0).
    pub fn labelled(&self) -> (f64, f64) {
        match self {
            Self::Calm {} => (0.0, 0.0),
            Self::Regular {
                height_m, period_s, ..
            } => (*height_m, *period_s),
            Self::Irregular { spectrum, .. } | Self::ShortCrested { spectrum, .. } => {
                (spectrum.hs(), spectrum.tp())
            }
            Self::TwoPeaked { wind_sea, swell, .. } => (
                seas::total_hs(wind_sea, swell),
                seas::dominant(wind_sea, swell).spectrum.tp(),
            ),
        }
    }

    /// The sea Froude-scaled by λ: heights × λ, periods × √λ, directions and phases kept.
    pub fn froude_scaled(&self, lambda: f64) -> Self {
        self.rescaled(lambda, lambda.sqrt())
    }

    /// The sea with every height × `h` and every period × `t` (a two-peaked sea's systems
    /// alike, so their ratios stay), directions, shapes and phases kept.
    pub fn rescaled(&self, h: f64, t: f64) -> Self {
        let spectrum = |s: &Spectrum| match *s {
            Spectrum::Ittc { hs, tp } => Spectrum::Ittc {
                hs: hs * h,
                tp: tp * t,
            },
            Spectrum::Jonswap { hs, tp, gamma } => Spectrum::Jonswap {
                hs: hs * h,
                tp: tp * t,
                gamma,
            },
        };
        let mut s = self.clone();
        match &mut s {
            Self::Calm {} => {}
            Self::Regular {
                height_m, period_s, ..
            } => {
                *height_m *= h;
                *period_s *= t;
            }
            Self::Irregular { spectrum: sp, .. } | Self::ShortCrested { spectrum: sp, .. } => {
                *sp = spectrum(sp);
            }
            Self::TwoPeaked { wind_sea, swell, .. } => {
                wind_sea.spectrum = spectrum(&wind_sea.spectrum);
                swell.spectrum = spectrum(&swell.spectrum);
            }
        }
        s
    }

    /// The sea's relative direction \[deg\], waves going to: a two-peaked sea's dominant
    /// system's; 0 in calm water.
    pub fn direction_deg(&self) -> f64 {
        match self {
            Self::Regular { direction_deg, .. }
            | Self::Irregular { direction_deg, .. }
            | Self::ShortCrested { direction_deg, .. } => *direction_deg,
            Self::TwoPeaked { wind_sea, swell, .. } => seas::dominant(wind_sea, swell).direction_deg,
            Self::Calm {} => 0.0,
        }
    }
}

/// DP settings of a case, in the units of a case file (angles in \[deg\]). Every field is
/// optional; an absent one takes its value from [`DpCase::default`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DpCase {
    /// Whether the DP system holds the vessel; without it the vessel drifts freely (the
    /// position is still measured and can be recorded). Default true.
    pub enabled: bool,
    /// Set-point north, east \[m\] and heading \[deg\]; the vessel starts there. Default
    /// [0, 0, 0].
    pub setpoint: [f64; 3],
    /// Standard deviations of the white noise of the position measurement the DP reads
    /// (Qualisys-like, at the DP's position sensor rate, 50 Hz): north and east \[m\], heading
    /// \[deg\]. Default [`DEFAULT_MEASUREMENT_NOISE`], [0.001, 0.1]. A negative or non-finite
    /// value is refused. In degrees, as every angle a case file gives;
    /// [`DpCase::position_sensor`] converts it to the DP's [m, rad].
    pub measurement_noise: [f64; 2],
    /// The controller and observer gains relative to the default tuning; as tuned when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gains: Option<DpGains>,
}

impl Default for DpCase {
    fn default() -> Self {
        Self {
            enabled: true,
            setpoint: [0.0; 3],
            measurement_noise: DEFAULT_MEASUREMENT_NOISE,
            gains: None,
        }
    }
}

impl DpCase {
    /// The set-point η_d = [N, E, ψ] in the DP's units [m, m, rad].
    pub fn setpoint_rad(&self) -> [f64; 3] {
        [self.setpoint[0], self.setpoint[1], self.setpoint[2].to_radians()]
    }

    /// The position reference of this case in the DP's units: `measurement_noise` [m, deg],
    /// as case files give it, converted here, the one place it is, to [`PositionSensor`]'s
    /// σ \[m\] and σ_ψ \[rad\]; at `rate_hz` \[Hz\] (the DP's sensor rate: case files do not set it).
    pub fn position_sensor(&self, rate_hz: f64) -> PositionSensor {
        PositionSensor {
            rate_hz,
            sigma_position: self.measurement_noise[0],
            sigma_heading: self.measurement_noise[1].to_radians(),
        }
    }
}

/// Which topics are written and how often \[Hz\]; 0 leaves a topic out. Every field is optional;
/// an absent one takes its value from [`Record::default`]. A rate must be a whole number of
/// integration steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Record {
    /// Write `/imu/<id>`, each IMU at its own rate. Default true.
    pub imu: bool,
    /// `/truth/motion` (η, ν, ν̇) \[Hz\]. Default 100.
    pub motion_hz: f64,
    /// `/truth/co_acceleration` \[Hz\]. Default 100.
    pub co_acceleration_hz: f64,
    /// `/truth/wave_elevation`, the elevation at the vessel \[Hz\]. Default 100.
    pub wave_elevation_hz: f64,
    /// `/vessel/pose`, the true pose \[Hz\]. Default 50.
    pub pose_hz: f64,
    /// `/dp/measurement`, the noisy position the DP reads \[Hz\], written at the steps where the
    /// DP reads one (its sensor's rate, 50 Hz) that fall on this rate; a rate that does not
    /// divide the DP's is refused. Default 50.
    pub measurement_hz: f64,
    /// `/dp/guidance`, `/dp/observer` and `/dp/thrust` \[Hz\]; none without DP. Default 10.
    pub dp_hz: f64,
    /// Repetitions of the `/sea_state/truth` label \[Hz\] after the one at t = 0, so that a plot
    /// shows truth over the whole record; 0 writes the label once. Default [`TRUTH_HZ`], 1.
    #[serde(skip_serializing_if = "is_one_hz")]
    pub truth_hz: f64,
}

/// The default label repetition rate \[Hz\].
pub const TRUTH_HZ: f64 = 1.0;

fn is_one_hz(v: &f64) -> bool {
    *v == TRUTH_HZ
}

impl Record {
    /// No topic at all (only the label): the starting point for naming topics one by one.
    pub fn nothing() -> Self {
        Self {
            imu: false,
            motion_hz: 0.0,
            co_acceleration_hz: 0.0,
            wave_elevation_hz: 0.0,
            pose_hz: 0.0,
            measurement_hz: 0.0,
            dp_hz: 0.0,
            truth_hz: TRUTH_HZ,
        }
    }
}

impl Default for Record {
    fn default() -> Self {
        Self {
            imu: true,
            motion_hz: 100.0,
            co_acceleration_hz: 100.0,
            wave_elevation_hz: 100.0,
            pose_hz: 50.0,
            measurement_hz: 50.0,
            dp_hz: 10.0,
            truth_hz: TRUTH_HZ,
        }
    }
}

/// Everything that defines one simulated recording: the layout of a case file
/// (docs/simulate.md, "Case files"). Only `sea` is required; unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseConfig {
    /// Name of the case (the file stem of a campaign's recording). Default empty.
    #[serde(default)]
    pub id: String,
    /// Length of the record \[s\], rounded to whole steps. Default [`DEFAULT_DURATION_S`], 40.
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Integration step \[s\], in (0, 0.1]; every rate must be a whole number of steps. Default
    /// [`DEFAULT_DT_S`], 0.01.
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Seed of every random choice (sea, IMU noise, position measurements, sensor timing, each
    /// from its own stream). Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Log time of t = 0 \[ns\] since 1970. Default 0.
    #[serde(default)]
    pub epoch_ns: u64,
    /// The sea; required.
    pub sea: SeaConfig,
    /// Add the second-order mean drift forces. Default false.
    #[serde(default)]
    pub drift: bool,
    /// The DP system; default [`DpCase::default`] (on, at the origin).
    #[serde(default)]
    pub dp: DpCase,
    /// Default IMU sample rate \[Hz\] for IMUs that do not set their own. Default
    /// [`DEFAULT_IMU_RATE_HZ`], 100.
    #[serde(default = "default_imu_rate")]
    pub imu_rate_hz: f64,
    /// The IMU rig; Table 10 of the reference thesis when absent.
    #[serde(default)]
    pub rig: Option<Rig>,
    /// The topics written and their rates; default [`Record::default`] (every topic).
    #[serde(default)]
    pub record: Record,
    /// Displacement from the set-point at t = 0: north, east, down \[m\], roll, pitch, yaw \[rad\].
    /// Default 0.
    #[serde(default)]
    pub initial_offset: [f64; 6],
    /// Latitude \[deg\] for the earth-rate terms of the IMU model (thesis eq. 35); none when absent.
    #[serde(default)]
    pub earth_rate_latitude_deg: Option<f64>,
    /// How this case's vessel differs from the data; the data as it is when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vessel_perturbation: Option<VesselPerturbation>,
    /// How the force RAOs are read between the data's frequencies. Default complex-linear.
    #[serde(default, skip_serializing_if = "RaoInterpolation::is_default")]
    pub interpolation: RaoInterpolation,
    /// The label's sea-state class when the campaign's own sea-state ranges drew this sea
    /// (1 for its first range, …); absent: Table 3's class at the vessel's Froude scale. Only an
    /// irregular sea's label carries a class: a regular wave's (and calm water's) has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sea_state: Option<u8>,
}

impl CaseConfig {
    /// Reads a case file's JSON. The error is serde_json's on one line: a key or name it quotes
    /// from the file has its control characters escaped. It does not name the file.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| crate::text::one_line(&e.to_string()))
    }
}
