//! The vessel model from a data file: rigid-body mass, restoring, viscous damping, frequency-
//! dependent added mass and damping, force and motion RAOs, drift coefficients, thrusters.
//!
//! CSAD (`vessels/csad.json`, see `vessels/README.md` for provenance and conventions) is
//! embedded; another vessel is another file in the same layout.

use nalgebra::{Complex, Matrix6, Vector6};
use serde::Deserialize;

use super::uncertainty::RaoInterpolation;
use super::waves::G;

/// The embedded default vessel.
pub const CSAD_JSON: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/vessels/csad.json"));

/// A vessel file that cannot be used, with the field that is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VesselError {
    /// The text is not JSON, or not in the vessel file's layout (serde's message).
    #[error("vessel file is not valid JSON for the vessel layout: {0}")]
    Parse(String),
    /// A field has the wrong shape or a value out of its range.
    #[error("vessel field {field}: {problem}")]
    Field {
        /// The field's key path, e.g. `added_mass[3]` or `drift.surge`.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}

fn field(field: impl Into<String>, problem: impl Into<String>) -> VesselError {
    VesselError::Field {
        field: field.into(),
        problem: problem.into(),
    }
}

#[derive(Debug, Deserialize)]
struct RaoFile {
    amplitude: Vec<Vec<Vec<f64>>>,
    phase_rad: Vec<Vec<Vec<f64>>>,
}

#[derive(Debug, Deserialize)]
struct DriftFile {
    surge: Vec<Vec<f64>>,
    sway: Vec<Vec<f64>>,
    yaw: Vec<Vec<f64>>,
}

/// Thruster data as the vessel file gives it.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
pub struct ThrusterData {
    /// (x, y) of each thruster in {b} \[m\].
    pub positions_m: Vec<[f64; 2]>,
    /// Fixed azimuth of each thruster \[rad\].
    pub azimuth_rad: Vec<f64>,
    /// Thrust coefficient of each thruster.
    pub k: Vec<f64>,
    /// Largest thrust of one thruster \[N\].
    pub thrust_max_n: f64,
    /// Saturation of the commanded generalised force (surge, sway, yaw), thesis eq. 102.
    pub tau_max: [f64; 3],
    /// Rate limit of the commanded generalised force, thesis eq. 102.
    pub tau_dot_max: [f64; 3],
}

#[derive(Debug, Deserialize)]
struct MainFile {
    lpp_m: f64,
    breadth_m: f64,
    draught_m: f64,
    mass_kg: f64,
}

#[derive(Debug, Deserialize)]
struct VesselFile {
    name: String,
    #[serde(default)]
    scale: Option<f64>,
    rho: f64,
    g: f64,
    main_particulars: MainFile,
    mrb: Vec<Vec<f64>>,
    c: Vec<Vec<f64>>,
    bv: Vec<Vec<f64>>,
    frequencies_rad_s: Vec<f64>,
    headings_deg: Vec<f64>,
    added_mass: Vec<Vec<Vec<f64>>>,
    damping: Vec<Vec<Vec<f64>>>,
    force_rao: RaoFile,
    motion_rao: RaoFile,
    #[serde(default)]
    drift: Option<DriftFile>,
    thrusters: ThrusterData,
}

/// A transfer function tabulated over frequency × heading for each of the 6 DOF, stored as
/// complex values amp·e^{i·phase} so that interpolation never meets a phase wrap.
#[derive(Debug, Clone, PartialEq)]
pub struct Rao {
    /// [dof][freq][heading], flattened.
    values: Vec<Complex<f64>>,
    n_freq: usize,
    n_head: usize,
    /// The amplitude–phase form, when the RAO is read that way between frequencies.
    polar: Option<Box<PolarRao>>,
}

/// A RAO as amplitude and phase for [`RaoInterpolation::AmplitudePhase`]: per DOF and heading
/// the travel length d (the phase's best fit φ ≈ φ₀ − k d over the data's frequencies, the
/// wave's travel between CO and the centre of the force) is taken out, and the remaining phase
/// is unwrapped along frequency by the shorter turn between neighbours.
#[derive(Debug, Clone, PartialEq)]
struct PolarRao {
    /// [dof][freq][heading], flattened like `values`.
    amplitude: Vec<f64>,
    /// Phase + k(ω) d, unwrapped along frequency [rad].
    residual_phase: Vec<f64>,
    /// d [m] per [dof][heading].
    travel: Vec<f64>,
    /// The grid's frequencies [rad/s].
    omega: Vec<f64>,
}

/// Where a frequency lies on the grid: lower index and weight of the upper neighbour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPoint {
    i: usize,
    w: f64,
}

impl GridPoint {
    /// Exactly on grid point `i`.
    pub fn at(i: usize) -> Self {
        Self { i, w: 0.0 }
    }
    /// The lower grid index.
    pub fn index(&self) -> usize {
        self.i
    }
    /// Weight of the upper neighbour, in [0, 1).
    pub fn weight(&self) -> f64 {
        self.w
    }
}

impl Rao {
    fn index(&self, dof: usize, f: usize, h: usize) -> usize {
        (dof * self.n_freq + f) * self.n_head + h
    }

    fn at_index(&self, dof: usize, f: usize, h: usize) -> Complex<f64> {
        self.values[self.index(dof, f, h)]
    }

    /// The scheme this RAO is read with between frequencies.
    pub fn interpolation(&self) -> RaoInterpolation {
        if self.polar.is_some() {
            RaoInterpolation::AmplitudePhase
        } else {
            RaoInterpolation::ComplexLinear
        }
    }

    /// Interpolation in ω by the RAO's scheme and, between headings, of the complex value
    /// (periodic). On the grid's frequencies both schemes give the data.
    pub fn interpolate(&self, dof: usize, omega: GridPoint, heading: GridPoint) -> Complex<f64> {
        let h1 = (heading.i + 1) % self.n_head;
        if let Some(p) = &self.polar {
            let column = |h: usize| self.amplitude_phase(p, dof, omega, h);
            return column(heading.i) * (1.0 - heading.w) + column(h1) * heading.w;
        }
        // Complex-linear: bilinear in ω and heading.
        let f1 = (omega.i + 1).min(self.n_freq - 1);
        let lo = self.at_index(dof, omega.i, heading.i) * (1.0 - heading.w)
            + self.at_index(dof, omega.i, h1) * heading.w;
        let hi =
            self.at_index(dof, f1, heading.i) * (1.0 - heading.w) + self.at_index(dof, f1, h1) * heading.w;
        lo * (1.0 - omega.w) + hi * omega.w
    }

    fn amplitude_phase(&self, p: &PolarRao, dof: usize, omega: GridPoint, h: usize) -> Complex<f64> {
        if omega.w == 0.0 {
            return self.at_index(dof, omega.i, h);
        }
        let f1 = (omega.i + 1).min(self.n_freq - 1);
        let (a, b) = (self.index(dof, omega.i, h), self.index(dof, f1, h));
        let lerp = |x: f64, y: f64| x * (1.0 - omega.w) + y * omega.w;
        let w = lerp(p.omega[omega.i], p.omega[f1]);
        let amp = lerp(p.amplitude[a], p.amplitude[b]);
        let phase =
            lerp(p.residual_phase[a], p.residual_phase[b]) - w * w / G * p.travel[dof * self.n_head + h];
        Complex::from_polar(amp, phase)
    }

    /// The same RAO with DOF j's values multiplied by `factors[j]` (read with the same scheme).
    pub fn scaled(&self, factors: &[Complex<f64>; 6]) -> Self {
        let per_dof = self.n_freq * self.n_head;
        let values = self
            .values
            .iter()
            .enumerate()
            .map(|(k, v)| v * factors[k / per_dof])
            .collect();
        let r = Self {
            values,
            n_freq: self.n_freq,
            n_head: self.n_head,
            polar: None,
        };
        match &self.polar {
            Some(p) => r.with_interpolation(RaoInterpolation::AmplitudePhase, &p.omega),
            None => r,
        }
    }

    /// The same RAO read by `scheme` between the frequencies `omega` of its grid.
    pub fn with_interpolation(mut self, scheme: RaoInterpolation, omega: &[f64]) -> Self {
        self.polar = match scheme {
            RaoInterpolation::ComplexLinear => None,
            RaoInterpolation::AmplitudePhase => Some(Box::new(self.polar_form(omega))),
        };
        self
    }

    fn polar_form(&self, omega: &[f64]) -> PolarRao {
        let k: Vec<f64> = omega.iter().map(|w| w * w / G).collect();
        let mut amplitude = vec![0.0; self.values.len()];
        let mut residual_phase = vec![0.0; self.values.len()];
        let mut travel = vec![0.0; 6 * self.n_head];
        for dof in 0..6 {
            for h in 0..self.n_head {
                let column: Vec<Complex<f64>> = (0..self.n_freq).map(|f| self.at_index(dof, f, h)).collect();
                let phase = unwrap_shorter(&column.iter().map(|c| c.arg()).collect::<Vec<_>>());
                let d = travel_length(&column, &phase, &k);
                travel[dof * self.n_head + h] = d;
                let residual: Vec<f64> = phase.iter().zip(&k).map(|(p, k)| p + k * d).collect();
                let residual = unwrap_shorter(&residual);
                for f in 0..self.n_freq {
                    let i = self.index(dof, f, h);
                    amplitude[i] = column[f].norm();
                    residual_phase[i] = residual[f];
                }
            }
        }
        PolarRao {
            amplitude,
            residual_phase,
            travel,
            omega: omega.to_vec(),
        }
    }
}

/// A phase sequence made continuous by taking each step between neighbours the shorter way
/// round (|Δφ| ≤ π).
fn unwrap_shorter(phase: &[f64]) -> Vec<f64> {
    use std::f64::consts::{PI, TAU};
    let mut out = Vec::with_capacity(phase.len());
    for (i, &p) in phase.iter().enumerate() {
        if i == 0 {
            out.push(p);
            continue;
        }
        let prev: f64 = out[i - 1];
        let step = (p - prev + PI).rem_euclid(TAU) - PI;
        out.push(prev + step);
    }
    out
}

/// The travel length d of a force's phase, φ(ω) ≈ φ₀ − k(ω) d: weighted least squares of the
/// unwrapped phase on k, each frequency weighted by its amplitude (where the force is small
/// its phase says little). Zero when the force is nowhere appreciable.
fn travel_length(column: &[Complex<f64>], phase: &[f64], k: &[f64]) -> f64 {
    let w: Vec<f64> = column.iter().map(|c| c.norm()).collect();
    let sw: f64 = w.iter().sum();
    if sw <= 0.0 {
        return 0.0;
    }
    let mk = w.iter().zip(k).map(|(w, k)| w * k).sum::<f64>() / sw;
    let mp = w.iter().zip(phase).map(|(w, p)| w * p).sum::<f64>() / sw;
    let skk: f64 = w.iter().zip(k).map(|(w, k)| w * (k - mk).powi(2)).sum();
    let skp: f64 = w
        .iter()
        .zip(k.iter().zip(phase))
        .map(|(w, (k, p))| w * (k - mk) * (p - mp))
        .sum();
    if skk <= 0.0 {
        0.0
    } else {
        -skp / skk
    }
}

/// Mean drift coefficients (surge, sway, yaw) per wave amplitude squared [N/m², N·m/m²].
#[derive(Debug, Clone, PartialEq)]
pub struct DriftTable {
    /// [component][freq][heading], flattened.
    values: Vec<f64>,
    n_freq: usize,
    n_head: usize,
}

impl DriftTable {
    /// Drift coefficient `component` (0 surge, 1 sway, 2 yaw) at a frequency and heading point,
    /// bilinear in both [N/m², N·m/m²].
    pub fn interpolate(&self, component: usize, omega: GridPoint, heading: GridPoint) -> f64 {
        let v = |f: usize, h: usize| self.values[(component * self.n_freq + f) * self.n_head + h];
        let f1 = (omega.i + 1).min(self.n_freq - 1);
        let h1 = (heading.i + 1) % self.n_head;
        let lo = v(omega.i, heading.i) * (1.0 - heading.w) + v(omega.i, h1) * heading.w;
        let hi = v(f1, heading.i) * (1.0 - heading.w) + v(f1, h1) * heading.w;
        lo * (1.0 - omega.w) + hi * omega.w
    }
}

/// The hydrodynamic model of one vessel at zero speed.
#[derive(Debug, Clone)]
pub struct Vessel {
    /// The vessel's name in its file (`CSAD`).
    pub name: String,
    /// SHA-256 (hex) of the vessel file's text: the vessel's identity in recordings and models.
    pub sha256: String,
    /// Model scale as the N of 1:N (90 for CSAD), when the file gives it.
    pub scale: Option<f64>,
    /// Water density ρ [kg/m³].
    pub rho: f64,
    /// Acceleration of gravity g [m/s²].
    pub g: f64,
    /// Length between perpendiculars Lpp \[m\].
    pub lpp: f64,
    /// Breadth \[m\].
    pub breadth: f64,
    /// Draught \[m\].
    pub draught: f64,
    /// Mass m \[kg\], as the main particulars give it.
    pub mass: f64,
    /// Rigid-body mass matrix MRB about CO [kg, kg·m, kg·m²].
    pub mrb: Matrix6<f64>,
    /// Restoring matrix C (thesis' G).
    pub c: Matrix6<f64>,
    /// Linear viscous damping from the file.
    pub bv: Matrix6<f64>,
    /// Frequency grid [rad/s], ascending.
    pub omega: Vec<f64>,
    /// Heading grid \[rad\], ascending over [0, 2π), equally spaced.
    pub headings: Vec<f64>,
    /// Added mass A(ω), one matrix per frequency of `omega` [kg, kg·m, kg·m²].
    pub added_mass: Vec<Matrix6<f64>>,
    /// Potential damping B(ω), one matrix per frequency of `omega` [kg/s … kg·m²/s].
    pub damping: Vec<Matrix6<f64>>,
    /// First-order wave excitation force RAOs per metre of wave amplitude [N/m, N·m/m].
    pub force_rao: Rao,
    /// Motion RAOs per metre of wave amplitude [m/m, rad/m].
    pub motion_rao: Rao,
    /// Mean wave-drift coefficients, when the file has them.
    pub drift: Option<DriftTable>,
    /// Thruster layout and limits.
    pub thrusters: ThrusterData,
}

fn matrix6(name: &str, rows: &[Vec<f64>]) -> Result<Matrix6<f64>, VesselError> {
    if rows.len() != 6 || rows.iter().any(|r| r.len() != 6) {
        return Err(field(name, "must be a 6×6 matrix"));
    }
    let m = Matrix6::from_fn(|i, j| rows[i][j]);
    if m.iter().any(|v| !v.is_finite()) {
        return Err(field(name, "holds a value that is not a finite number"));
    }
    Ok(m)
}

fn table(
    name: &str,
    amp: &[Vec<Vec<f64>>],
    phase: &[Vec<Vec<f64>>],
    n_freq: usize,
    n_head: usize,
) -> Result<Rao, VesselError> {
    let shape_ok = |t: &[Vec<Vec<f64>>]| {
        t.len() == 6
            && t.iter()
                .all(|f| f.len() == n_freq && f.iter().all(|h| h.len() == n_head))
    };
    if !shape_ok(amp) || !shape_ok(phase) {
        return Err(field(
            name,
            format!("amplitude and phase_rad must be [6][{n_freq}][{n_head}]"),
        ));
    }
    let mut values = Vec::with_capacity(6 * n_freq * n_head);
    for dof in 0..6 {
        for f in 0..n_freq {
            for h in 0..n_head {
                let (a, p) = (amp[dof][f][h], phase[dof][f][h]);
                if !a.is_finite() || !p.is_finite() {
                    return Err(field(
                        name,
                        format!("dof {dof}, frequency {f}, heading {h} is not finite"),
                    ));
                }
                values.push(Complex::from_polar(a, p));
            }
        }
    }
    Ok(Rao {
        values,
        n_freq,
        n_head,
        polar: None,
    })
}

impl Vessel {
    /// CSAD, embedded.
    pub fn csad() -> Self {
        Self::from_json(CSAD_JSON).expect("the embedded CSAD data is valid")
    }

    /// Reads and checks a vessel file's contents.
    pub fn from_json(text: &str) -> Result<Self, VesselError> {
        let f: VesselFile = serde_json::from_str(text).map_err(|e| VesselError::Parse(e.to_string()))?;
        let n_freq = f.frequencies_rad_s.len();
        let n_head = f.headings_deg.len();
        if n_freq < 2 {
            return Err(field("frequencies_rad_s", "needs at least 2 frequencies"));
        }
        if f.frequencies_rad_s
            .windows(2)
            .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
            || f.frequencies_rad_s[0].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            return Err(field(
                "frequencies_rad_s",
                "must be positive and strictly ascending",
            ));
        }
        if n_head < 2 {
            return Err(field("headings_deg", "needs at least 2 headings"));
        }
        let step = 360.0 / n_head as f64;
        if f.headings_deg
            .iter()
            .enumerate()
            .any(|(i, h)| (h - i as f64 * step).abs() > 1e-9)
        {
            return Err(field(
                "headings_deg",
                format!("must be 0, {step}, … equally spaced over 360 deg"),
            ));
        }
        let mats = |name: &str, v: &[Vec<Vec<f64>>]| -> Result<Vec<Matrix6<f64>>, VesselError> {
            if v.len() != n_freq {
                return Err(field(
                    name,
                    format!("must hold one 6×6 matrix per frequency ({n_freq})"),
                ));
            }
            v.iter()
                .enumerate()
                .map(|(k, m)| matrix6(&format!("{name}[{k}]"), m))
                .collect()
        };
        let added_mass = mats("added_mass", &f.added_mass)?;
        let damping = mats("damping", &f.damping)?;
        let force_rao = table(
            "force_rao",
            &f.force_rao.amplitude,
            &f.force_rao.phase_rad,
            n_freq,
            n_head,
        )?;
        let motion_rao = table(
            "motion_rao",
            &f.motion_rao.amplitude,
            &f.motion_rao.phase_rad,
            n_freq,
            n_head,
        )?;
        let drift = match &f.drift {
            None => None,
            Some(d) => {
                let mut values = Vec::with_capacity(3 * n_freq * n_head);
                for (name, t) in [
                    ("drift.surge", &d.surge),
                    ("drift.sway", &d.sway),
                    ("drift.yaw", &d.yaw),
                ] {
                    if t.len() != n_freq || t.iter().any(|r| r.len() != n_head) {
                        return Err(field(name, format!("must be [{n_freq}][{n_head}]")));
                    }
                    values.extend(t.iter().flatten().copied());
                }
                Some(DriftTable {
                    values,
                    n_freq,
                    n_head,
                })
            }
        };
        let t = &f.thrusters;
        let n = t.positions_m.len();
        if n == 0 || t.azimuth_rad.len() != n || t.k.len() != n {
            return Err(field(
                "thrusters",
                "positions_m, azimuth_rad and k must have one entry per thruster",
            ));
        }
        for (name, v) in [
            ("rho", f.rho),
            ("g", f.g),
            ("main_particulars.mass_kg", f.main_particulars.mass_kg),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(field(name, "must be a positive number"));
            }
        }
        let vessel = Self {
            name: f.name,
            sha256: crate::annotate::onnx::sha256_hex(text.as_bytes()),
            scale: f.scale,
            rho: f.rho,
            g: f.g,
            lpp: f.main_particulars.lpp_m,
            breadth: f.main_particulars.breadth_m,
            draught: f.main_particulars.draught_m,
            mass: f.main_particulars.mass_kg,
            mrb: matrix6("mrb", &f.mrb)?,
            c: matrix6("c", &f.c)?,
            bv: matrix6("bv", &f.bv)?,
            omega: f.frequencies_rad_s,
            headings: (0..n_head).map(|i| (i as f64 * step).to_radians()).collect(),
            added_mass,
            damping,
            force_rao,
            motion_rao,
            drift,
            thrusters: f.thrusters,
        };
        if vessel.mrb.symmetric_eigenvalues().min() <= 0.0 {
            return Err(field("mrb", "must be positive definite"));
        }
        Ok(vessel)
    }

    /// Lowest and highest frequency of the data [rad/s].
    pub fn frequency_range(&self) -> (f64, f64) {
        (self.omega[0], self.omega[self.omega.len() - 1])
    }

    /// Grid position of ω, or None outside the data's range.
    pub fn frequency_point(&self, omega: f64) -> Option<GridPoint> {
        let (lo, hi) = self.frequency_range();
        if !(omega >= lo && omega <= hi) {
            return None;
        }
        let i = self
            .omega
            .partition_point(|&w| w <= omega)
            .saturating_sub(1)
            .min(self.omega.len() - 2);
        let w = (omega - self.omega[i]) / (self.omega[i + 1] - self.omega[i]);
        Some(GridPoint { i, w })
    }

    /// Grid position of a relative heading β \[rad\] (any value; wrapped to [0, 2π)).
    pub fn heading_point(&self, beta: f64) -> GridPoint {
        let step = std::f64::consts::TAU / self.headings.len() as f64;
        let x = beta.rem_euclid(std::f64::consts::TAU) / step;
        let i = (x.floor() as usize) % self.headings.len();
        GridPoint { i, w: x - x.floor() }
    }

    /// A(ω) by linear interpolation (clamped at the ends).
    pub fn added_mass_at(&self, omega: f64) -> Matrix6<f64> {
        self.interpolate_matrix(&self.added_mass, omega)
    }

    /// B(ω) by linear interpolation (clamped at the ends).
    pub fn damping_at(&self, omega: f64) -> Matrix6<f64> {
        self.interpolate_matrix(&self.damping, omega)
    }

    fn interpolate_matrix(&self, m: &[Matrix6<f64>], omega: f64) -> Matrix6<f64> {
        let (lo, hi) = self.frequency_range();
        let p = self
            .frequency_point(omega.clamp(lo, hi))
            .expect("clamped into range");
        m[p.i] * (1.0 - p.w) + m[(p.i + 1).min(m.len() - 1)] * p.w
    }

    /// Steady-state response to a unit-amplitude regular wave from the frequency-domain
    /// equation of motion X = [−ω²(MRB + A(ω)) + iω(B(ω) + B_extra) + C]⁻¹ F(ω, β)
    /// (Faltinsen 1990 ch. 3; the check the design notes describe).
    pub fn frequency_response(
        &self,
        omega: f64,
        beta: f64,
        b_extra: &Matrix6<f64>,
    ) -> Option<Vector6<Complex<f64>>> {
        let fp = self.frequency_point(omega)?;
        let hp = self.heading_point(beta);
        let f = Vector6::from_fn(|i, _| self.force_rao.interpolate(i, fp, hp));
        let k = impedance(
            omega,
            &(self.mrb + self.added_mass_at(omega)),
            &(self.damping_at(omega) + b_extra),
            &self.c,
        );
        k.lu().solve(&f)
    }

    /// |roll| per unit wave amplitude from the frequency-domain equation with `b44` added to
    /// the viscous roll damping.
    fn roll_response(&self, omega: f64, beta: f64, b44: f64) -> f64 {
        let mut extra = self.bv;
        extra[(3, 3)] += b44;
        self.frequency_response(omega, beta, &extra)
            .map_or(0.0, |x| x[3].norm())
    }

    /// The extra linear B44 that makes the frequency-domain roll equal |target| (bisection;
    /// roll falls monotonically with damping). None when even zero damping is too little.
    fn roll_damping_needed(&self, omega: f64, beta: f64, target: f64) -> Option<f64> {
        let f = |b: f64| self.roll_response(omega, beta, b) - target;
        if f(0.0) <= 0.0 {
            return None;
        }
        let (mut lo, mut hi) = (0.0, 200.0);
        if f(hi) > 0.0 {
            return None;
        }
        for _ in 0..50 {
            let m = 0.5 * (lo + hi);
            if f(m) > 0.0 {
                lo = m;
            } else {
                hi = m;
            }
        }
        Some(0.5 * (lo + hi))
    }

    /// Roll damping calibrated against the roll motion RAO of the data.
    ///
    /// The data's roll RAO holds viscous roll damping the file does not list (design notes;
    /// vessels/README.md). Solving, per heading and frequency, for the extra linear B44 that
    /// reproduces the RAO shows that it grows with the roll velocity amplitude ω|H| rather
    /// than being one constant (at 4.1 rad/s: 5.9 N·m·s at 45°, 9.6 at 90°, where |H| is 1.5×
    /// larger): the signature of a linearised quadratic (eddy-making) roll damping (Himeno
    /// 1981; Faltinsen 1990 §5). We fit B_needed = b_lin + b_q·ω|H| by least squares over the
    /// headings 30–150° and the frequencies within [0.75, 1.25]·ω_n, then turn b_q into a
    /// quadratic coefficient B₂ (moment B₂|p|p) through the equivalent linearisation of a
    /// harmonic roll at the reference wave amplitude ζ_ref: B_eq = 8/(3π)·B₂·ω φₐ (Faltinsen
    /// 1990 eq. 5.?; Journée & Massie 2001 eq. 6.37), φₐ = ζ_ref|H|, so B₂ = 3π b_q/(8 ζ_ref).
    /// The RAO does not say at which wave amplitude it was linearised; ζ_ref = 0.01 m (model
    /// scale, 0.9 m full scale) is our choice, inside the sea states the project simulates.
    pub fn calibrate_roll_damping(&self) -> RollCalibration {
        let (_, wn) = self.natural_period(3);
        let reference_amplitude = 0.01;
        let mut rows = Vec::new();
        for k in 0..self.omega.len() {
            let omega = self.omega[k];
            if !(0.75 * wn..=1.25 * wn).contains(&omega) {
                continue;
            }
            for beta_deg in (30..=150).step_by(15) {
                let beta = f64::from(beta_deg).to_radians();
                let target = self
                    .motion_rao
                    .interpolate(3, GridPoint::at(k), self.heading_point(beta))
                    .norm();
                if let Some(b) = self.roll_damping_needed(omega, beta, target) {
                    rows.push((omega * target, b));
                }
            }
        }
        // Least squares for b = b_lin + b_q x, x = ω|H|.
        let n = rows.len() as f64;
        let (sx, sy) = rows.iter().fold((0.0, 0.0), |a, r| (a.0 + r.0, a.1 + r.1));
        let (mx, my) = (sx / n, sy / n);
        let sxx: f64 = rows.iter().map(|r| (r.0 - mx).powi(2)).sum();
        let sxy: f64 = rows.iter().map(|r| (r.0 - mx) * (r.1 - my)).sum();
        let b_q = (sxy / sxx).max(0.0);
        let linear = (my - b_q * mx).max(0.0);
        let rms = (rows
            .iter()
            .map(|r| (linear + b_q * r.0 - r.1).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        RollCalibration {
            linear,
            quadratic: 3.0 * std::f64::consts::PI * b_q / (8.0 * reference_amplitude),
            reference_amplitude,
            natural_frequency: wn,
            points: rows.len(),
            rms_residual: rms,
            reference_velocity_factor: mx,
            linear_slope: b_q,
        }
    }

    /// Uncoupled natural period of DOF `dof` \[s\] and frequency [rad/s]:
    /// ωn = √(C_ii / (MRB_ii + A_ii(ωn))), solved by fixed-point iteration on ωn.
    pub fn natural_period(&self, dof: usize) -> (f64, f64) {
        let mut wn = 1.0;
        for _ in 0..200 {
            let m = self.mrb[(dof, dof)] + self.added_mass_at(wn)[(dof, dof)];
            let next = (self.c[(dof, dof)] / m).sqrt();
            if (next - wn).abs() < 1e-12 {
                break;
            }
            wn = next;
        }
        (std::f64::consts::TAU / wn, wn)
    }
}

/// The hull's impedance −ω²M + iωB + C at frequency ω, for mass (rigid body and added) M,
/// damping B and restoring C: the frequency-domain equation of motion is Z(ω)·X = F
/// (Faltinsen 1990, ch. 3).
pub fn impedance(omega: f64, m: &Matrix6<f64>, b: &Matrix6<f64>, c: &Matrix6<f64>) -> Matrix6<Complex<f64>> {
    Matrix6::from_fn(|i, j| Complex::new(c[(i, j)] - omega * omega * m[(i, j)], omega * b[(i, j)]))
}

/// The result of [`Vessel::calibrate_roll_damping`]: roll moment −(linear·p + quadratic·|p|p).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RollCalibration {
    /// Added linear roll damping [N·m·s/rad].
    pub linear: f64,
    /// Quadratic roll damping B₂ [N·m·s²/rad²].
    pub quadratic: f64,
    /// Wave amplitude at which the data's RAO is taken to be linearised \[m\].
    pub reference_amplitude: f64,
    /// Roll natural frequency used to choose the band [rad/s].
    pub natural_frequency: f64,
    /// Heading–frequency points of the fit.
    pub points: usize,
    /// RMS residual of the fitted damping [N·m·s/rad].
    pub rms_residual: f64,
    /// The mean roll velocity per unit wave amplitude ω|H| of the fit's points [rad/(s·m)]:
    /// where the linear and quadratic parts are traded when the damping model changes.
    #[serde(skip_serializing)]
    pub reference_velocity_factor: f64,
    /// The fit's slope b_q of the needed damping against ω|H| [N·m·s²/rad²·m].
    #[serde(skip_serializing)]
    pub linear_slope: f64,
}

impl RollCalibration {
    /// The added roll damping (linear, quadratic B₂) of a hull whose total damping at the
    /// fit's mean roll velocity is `1 + total` times the calibration's, with `1 + quadratic`
    /// times its quadratic part: at −1 purely linear, the linear part taking over the
    /// quadratic one's equivalent b_q·x̄ there (and giving it back, down to zero, above 0).
    pub fn perturbed(&self, total: f64, quadratic: f64) -> (f64, f64) {
        let traded = quadratic * self.linear_slope * self.reference_velocity_factor;
        let linear = (1.0 + total) * (self.linear - traded).max(0.0);
        (linear, (1.0 + total) * (1.0 + quadratic) * self.quadratic)
    }

    /// Equivalent linear damping at roll velocity amplitude `p_amp` [rad/s] of a harmonic roll.
    pub fn equivalent(&self, p_amp: f64) -> f64 {
        self.linear + 8.0 / (3.0 * std::f64::consts::PI) * self.quadratic * p_amp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csad_loads_with_its_grids() {
        let v = Vessel::csad();
        assert_eq!(v.omega.len(), 47);
        assert_eq!(v.headings.len(), 36);
        assert_eq!(v.thrusters.positions_m.len(), 6);
        let (lo, hi) = v.frequency_range();
        assert!((lo - 0.2094395).abs() < 1e-7 && (hi - 9.363913).abs() < 1e-6);
    }

    #[test]
    fn interpolation_reproduces_grid_points_and_wraps_heading() {
        let v = Vessel::csad();
        let fp = v.frequency_point(v.omega[30]).unwrap();
        let hp = v.heading_point(std::f64::consts::PI); // 180°: grid index 18
        let direct = v.force_rao.at_index(2, 30, 18);
        assert!((v.force_rao.interpolate(2, fp, hp) - direct).norm() < 1e-9 * direct.norm());
        // 355° lies between 350° and 0° (index 35 and 0).
        let hp = v.heading_point(355f64.to_radians());
        assert_eq!(hp.i, 35);
        assert!((hp.w - 0.5).abs() < 1e-12);
        assert!(v.frequency_point(0.1).is_none() && v.frequency_point(10.0).is_none());
    }

    #[test]
    fn force_raos_reproduce_motion_raos_in_heave_and_pitch() {
        // Design notes: with this phase convention X = [−ω²(M+A) + iωB + C]⁻¹ F gives the motion
        // RAO in heave and pitch. Checked where the response is not tiny (|X| > 1 % of the
        // long-wave value) at head, beam and quartering seas. Bv is included: it has no heave or
        // pitch terms, so it changes nothing there.
        let v = Vessel::csad();
        for beta in [0.0f64, 45.0, 90.0, 135.0, 180.0].map(f64::to_radians) {
            let hp = v.heading_point(beta);
            for k in 0..v.omega.len() {
                let x = v.frequency_response(v.omega[k], beta, &v.bv).unwrap();
                let fp = GridPoint { i: k, w: 0.0 };
                for dof in [2usize, 4] {
                    let target = v.motion_rao.interpolate(dof, fp, hp);
                    let scale = if dof == 2 { 1.0 } else { 0.05 };
                    if target.norm() > 0.01 * scale {
                        let err = (x[dof] - target).norm() / target.norm();
                        assert!(
                            err < 0.02,
                            "dof {dof} beta {beta:.2} omega {:.3}: {err:.4}",
                            v.omega[k]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn natural_periods_are_those_of_the_hull() {
        // Fixed-point values (vessels/README.md): heave 1.064 s, roll 1.481 s, pitch 1.034 s.
        let v = Vessel::csad();
        for (dof, t) in [(2, 1.064), (3, 1.481), (4, 1.034)] {
            let (tn, _) = v.natural_period(dof);
            assert!((tn - t).abs() < 0.002, "dof {dof}: {tn}");
        }
    }

    #[test]
    fn roll_damping_is_calibrated_against_the_roll_rao() {
        // With the calibrated damping linearised at the reference amplitude (a fixed point in
        // the roll amplitude), the frequency-domain roll is within 10 % of the data's RAO near
        // resonance at quartering and beam seas.
        let v = Vessel::csad();
        let cal = v.calibrate_roll_damping();
        assert!(cal.linear >= 0.0 && cal.quadratic > 0.0, "{cal:?}");
        for beta_deg in [45.0f64, 90.0, 135.0] {
            let beta = beta_deg.to_radians();
            for omega in [3.7f64, 4.1, 4.6, 5.3] {
                let target = v
                    .motion_rao
                    .interpolate(3, v.frequency_point(omega).unwrap(), v.heading_point(beta))
                    .norm();
                let mut amp = target;
                for _ in 0..50 {
                    let b = cal.equivalent(omega * cal.reference_amplitude * amp);
                    amp = v.roll_response(omega, beta, b);
                }
                let err = (amp / target - 1.0).abs();
                assert!(
                    err < 0.10,
                    "β {beta_deg} ω {omega}: {amp:.3} vs {target:.3} ({cal:?})"
                );
            }
        }
    }

    #[test]
    fn a_broken_vessel_file_names_the_field() {
        let mut v: serde_json::Value = serde_json::from_str(CSAD_JSON).unwrap();
        v["mrb"] = serde_json::json!([[1.0, 0.0], [0.0, 1.0]]);
        let e = Vessel::from_json(&v.to_string()).unwrap_err().to_string();
        assert!(e.contains("mrb") && e.contains("6×6"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(CSAD_JSON).unwrap();
        v["frequencies_rad_s"][3] = serde_json::json!(0.0);
        let e = Vessel::from_json(&v.to_string()).unwrap_err().to_string();
        assert!(e.contains("frequencies_rad_s"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(CSAD_JSON).unwrap();
        v.as_object_mut().unwrap().remove("thrusters");
        let e = Vessel::from_json(&v.to_string()).unwrap_err().to_string();
        assert!(e.contains("thrusters"), "{e}");
    }
}
