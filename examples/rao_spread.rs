//! The spread of CSAD's heave, roll and pitch RAOs under the `robust` preset's vessel draws, and
//! the effect of each perturbation alone at the ends of its range (docs/simulate.md):
//!
//!     cargo run --release --example rao_spread -- docs/img/rao-spread.png > effects.md
//!
//! The RAOs come from the frequency-domain equation of motion of each drawn hull
//! (`VesselModel::response`), roll damping linearised at a 0.01 m wave amplitude.

use seastate::dataset::plot::{tick_label, ticks, Canvas, Rgb, BLACK, GREY, PALETTE, WHITE};
use seastate::simulate::campaign::preset_case;
use seastate::simulate::case::VesselModel;
use seastate::simulate::uncertainty::{RaoInterpolation, VesselPerturbation};
use seastate::simulate::vessel::Vessel;

const DRAWS: usize = 200;
const AMPLITUDE: f64 = 0.01;
const DOFS: [(usize, &str, &str); 3] = [(2, "heave", "m/m"), (3, "roll", "rad/m"), (4, "pitch", "rad/m")];
const HEADINGS: [f64; 2] = [150.0, 45.0];

/// Frequencies [rad/s] of the curves: the wave band of Table 3's seas within the data.
fn omegas(v: &Vessel) -> Vec<f64> {
    let (_, hi) = v.frequency_range();
    (0..160).map(|k| 3.0 + (hi - 3.0) * k as f64 / 159.0).collect()
}

fn curve(m: &VesselModel, omega: &[f64], beta_deg: f64, dof: usize) -> Vec<f64> {
    omega
        .iter()
        .map(|&w| {
            m.response(w, beta_deg.to_radians(), AMPLITUDE)
                .map_or(f64::NAN, |x| x[dof].norm())
        })
        .collect()
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (i.floor() as usize, i.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (i - lo as f64)
}

struct Panel<'a> {
    title: String,
    unit: &'a str,
    period: Vec<f64>,
    band: (Vec<f64>, Vec<f64>),
    median: Vec<f64>,
    nominal: Vec<f64>,
    data: Vec<(f64, f64)>,
}

const PW: i64 = 520;
const PH: i64 = 260;
const ML: i64 = 90;
const MT: i64 = 50;
const MB: i64 = 50;

fn draw(c: &mut Canvas, ox: i64, oy: i64, p: &Panel) {
    let (x0, x1) = (p.period[p.period.len() - 1], p.period[0]);
    let y1 = p
        .band
        .1
        .iter()
        .chain(&p.nominal)
        .chain(p.data.iter().map(|d| &d.1))
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        * 1.05;
    let px = |x: f64| ox + ML + ((x - x0) / (x1 - x0) * PW as f64).round() as i64;
    let py = |y: f64| oy + MT + PH - (y / y1 * PH as f64).round() as i64;
    let xt = ticks(x0, x1, 7);
    let xs = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
    for t in xt {
        c.vline(px(t), oy + MT, oy + MT + PH, GREY);
        c.text_centred(px(t), oy + MT + PH + 8, &tick_label(t, xs), BLACK);
    }
    let yt = ticks(0.0, y1, 5);
    let ys = if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 };
    for t in yt {
        c.hline(ox + ML, ox + ML + PW, py(t), GREY);
        let label = tick_label(t, ys);
        c.text(
            ox + ML - 10 - seastate::dataset::plot::text_width(&label) as i64,
            py(t) - 6,
            &label,
            BLACK,
        );
    }
    // The 5–95 % band as vertical strokes between consecutive curve points.
    let band_colour: Rgb = [198, 219, 239];
    for k in 0..p.period.len() - 1 {
        let (xa, xb) = (px(p.period[k]), px(p.period[k + 1]));
        for x in xa.min(xb)..=xa.max(xb) {
            let s = if xb == xa {
                0.0
            } else {
                (x - xa) as f64 / (xb - xa) as f64
            };
            let lo = p.band.0[k] + s * (p.band.0[k + 1] - p.band.0[k]);
            let hi = p.band.1[k] + s * (p.band.1[k + 1] - p.band.1[k]);
            if lo.is_finite() && hi.is_finite() {
                c.vline(x, py(hi), py(lo), band_colour);
            }
        }
    }
    let line = |c: &mut Canvas, ys: &[f64], col: Rgb| {
        for k in 0..p.period.len() - 1 {
            let (xa, xb) = (px(p.period[k]), px(p.period[k + 1]));
            let (ya, yb) = (py(ys[k]), py(ys[k + 1]));
            let n = (xb - xa).abs().max((yb - ya).abs()).max(1);
            for s in 0..=n {
                let x = xa + (xb - xa) * s / n;
                let y = ya + (yb - ya) * s / n;
                c.fill(x - 1, y - 1, x + 1, y + 1, col);
            }
        }
    };
    line(c, &p.median, PALETTE[0]);
    line(c, &p.nominal, PALETTE[1]);
    for &(x, y) in &p.data {
        if x >= x0 && x <= x1 {
            c.fill(px(x) - 3, py(y) - 3, px(x) + 3, py(y) + 3, BLACK);
        }
    }
    c.hline(ox + ML, ox + ML + PW, oy + MT + PH, BLACK);
    c.vline(ox + ML, oy + MT, oy + MT + PH, BLACK);
    c.text_centred(ox + ML + PW / 2, oy + 14, &p.title, BLACK);
    c.text_centred(ox + ML + PW / 2, oy + MT + PH + 28, "wave period T [s]", BLACK);
    c.text_up(ox + 12, oy + MT + PH / 2, p.unit, BLACK);
}

fn main() {
    let out = std::env::args().nth(1).unwrap_or_else(|| "rao-spread.png".into());
    let model = VesselModel::prepare(Vessel::csad()).expect("CSAD prepares");
    let v = model.vessel.clone();
    let omega = omegas(&v);
    let period: Vec<f64> = omega.iter().map(|w| std::f64::consts::TAU / w).collect();
    let drawn: Vec<VesselModel> = (0..DRAWS)
        .map(|i| {
            let c = preset_case("robust", 1, i).expect("preset");
            model
                .perturbed(&c.vessel_perturbation.unwrap_or_default(), c.interpolation)
                .expect("a drawn hull")
        })
        .collect();
    let mut panels = Vec::new();
    for (dof, name, unit) in DOFS {
        for beta in HEADINGS {
            let curves: Vec<Vec<f64>> = drawn.iter().map(|m| curve(m, &omega, beta, dof)).collect();
            let at = |k: usize| {
                let mut col: Vec<f64> = curves.iter().map(|c| c[k]).filter(|x| x.is_finite()).collect();
                col.sort_by(f64::total_cmp);
                col
            };
            let cols: Vec<Vec<f64>> = (0..omega.len()).map(at).collect();
            let hp = v.heading_point(beta.to_radians());
            let data = (0..v.omega.len())
                .filter(|&k| v.omega[k] >= omega[0])
                .map(|k| {
                    let fp = v.frequency_point(v.omega[k]).expect("on the grid");
                    (
                        std::f64::consts::TAU / v.omega[k],
                        v.motion_rao.interpolate(dof, fp, hp).norm(),
                    )
                })
                .collect();
            panels.push(Panel {
                title: format!("{name}, beta {beta:.0} deg"),
                unit,
                period: period.clone(),
                band: (
                    cols.iter().map(|c| quantile(c, 0.05)).collect(),
                    cols.iter().map(|c| quantile(c, 0.95)).collect(),
                ),
                median: cols.iter().map(|c| quantile(c, 0.5)).collect(),
                nominal: curve(&model, &omega, beta, dof),
                data,
            });
        }
    }
    let (cw, ch) = (ML + PW + 30, MT + PH + MB + 20);
    let mut canvas = Canvas::new(2 * cw as usize, (3 * ch + 40) as usize);
    canvas.fill(0, 0, 2 * cw, 3 * ch + 40, WHITE);
    for (k, p) in panels.iter().enumerate() {
        draw(&mut canvas, (k % 2) as i64 * cw, (k / 2) as i64 * ch, p);
    }
    let legend_y = 3 * ch + 10;
    canvas.fill(20, legend_y, 50, legend_y + 12, [198, 219, 239]);
    canvas.text(56, legend_y, &format!("5-95 % of {DRAWS} robust draws"), BLACK);
    canvas.fill(420, legend_y + 5, 450, legend_y + 8, PALETTE[0]);
    canvas.text(456, legend_y, "median", BLACK);
    canvas.fill(560, legend_y + 5, 590, legend_y + 8, PALETTE[1]);
    canvas.text(596, legend_y, "nominal model", BLACK);
    canvas.fill(780, legend_y + 2, 786, legend_y + 8, BLACK);
    canvas.text(794, legend_y, "vessel data's RAO", BLACK);
    std::fs::write(&out, canvas.png()).expect("writing the PNG");
    eprintln!("wrote {out}");
    print_effects(&model, &omega);
    print_regular_floor(&model, &drawn);
}

/// The height error of regular waves that the vessel's uncertainty alone leaves: an estimator
/// that knows the nominal hull exactly and reads H from the measured motion amplitude,
/// H_est / H = |X_drawn| / |X_nominal|, per DOF and averaged over the DOFs that respond (|X|
/// above a tenth of the DOF's largest nominal response), over Table 3's periods (0.84–1.44 s),
/// twelve headings and the drawn hulls.
fn print_regular_floor(model: &VesselModel, drawn: &[VesselModel]) {
    let periods: Vec<f64> = (0..13).map(|k| 0.84 + 0.05 * k as f64).collect();
    let headings: Vec<f64> = (0..12).map(|k| 30.0 * k as f64).collect();
    let mut nominal = Vec::new();
    for &t in &periods {
        for &b in &headings {
            let x = model
                .response(std::f64::consts::TAU / t, b.to_radians(), AMPLITUDE)
                .expect("nominal response");
            nominal.push(DOFS.map(|(d, _, _)| x[d].norm()));
        }
    }
    let largest: Vec<f64> = (0..3)
        .map(|i| nominal.iter().map(|n| n[i]).fold(0.0, f64::max))
        .collect();
    let mut per_dof = [Vec::new(), Vec::new(), Vec::new()];
    let mut combined = Vec::new();
    for m in drawn {
        let mut k = 0;
        for &t in &periods {
            for &b in &headings {
                let x = m
                    .response(std::f64::consts::TAU / t, b.to_radians(), AMPLITUDE)
                    .expect("drawn response");
                let mut ratios = Vec::new();
                for (i, (d, _, _)) in DOFS.iter().enumerate() {
                    if nominal[k][i] > 0.1 * largest[i] {
                        let r = x[*d].norm() / nominal[k][i];
                        per_dof[i].push((r - 1.0).abs());
                        ratios.push(r);
                    }
                }
                if !ratios.is_empty() {
                    let r = ratios.iter().sum::<f64>() / ratios.len() as f64;
                    combined.push((r - 1.0).abs());
                }
                k += 1;
            }
        }
    }
    let mean = |v: &[f64]| 100.0 * v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!();
    println!("| regular-wave height from | mean absolute error under the robust hulls |");
    println!("|---|---|");
    for (i, (_, name, _)) in DOFS.iter().enumerate() {
        println!("| {name} alone | {:.1} % |", mean(&per_dof[i]));
    }
    println!("| the mean of the responding DOFs | {:.1} % |", mean(&combined));
}

/// One perturbation alone at each end of its `robust` range: the largest change of |X| over the
/// band, relative to the nominal curve's peak, for heave, roll and pitch at β = 150°.
fn print_effects(model: &VesselModel, omega: &[f64]) {
    type Set = fn(&mut VesselPerturbation, f64);
    let rows: [(&str, f64, f64, Set); 11] = [
        ("excitation amplitude (all DOF)", -0.1, 0.1, |p, x| {
            p.excitation_amplitude = [x; 6]
        }),
        (
            "excitation phase [deg], heave force alone",
            -10.0,
            10.0,
            |p, x| p.excitation_phase_deg[2] = x,
        ),
        ("added mass A∞ (all DOF)", -0.1, 0.1, |p, x| {
            p.added_mass = [x; 6]
        }),
        ("potential damping (all DOF)", -0.2, 0.2, |p, x| {
            p.potential_damping = [x; 6]
        }),
        ("viscous damping Bv", -0.5, 0.5, |p, x| p.viscous_damping = [x; 6]),
        ("roll damping, total", -0.3, 0.3, |p, x| p.roll_damping = x),
        ("roll damping, quadratic part", -1.0, 0.5, |p, x| {
            p.roll_quadratic = x
        }),
        ("GM transverse", -0.1, 0.1, |p, x| p.gm_transverse = x),
        ("GM longitudinal", -0.05, 0.05, |p, x| p.gm_longitudinal = x),
        ("mass", -0.02, 0.02, |p, x| p.mass = x),
        ("inertia (all axes)", -0.1, 0.1, |p, x| p.inertia = [x; 3]),
    ];
    let beta = 150.0;
    let nominal: Vec<Vec<f64>> = DOFS.iter().map(|d| curve(model, omega, beta, d.0)).collect();
    let effect = |m: &VesselModel| -> Vec<f64> {
        DOFS.iter()
            .zip(&nominal)
            .map(|(d, n)| {
                let c = curve(m, omega, beta, d.0);
                let peak = n.iter().copied().fold(0.0, f64::max);
                c.iter().zip(n).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max) / peak
            })
            .collect()
    };
    println!("| perturbation (range) | heave | roll | pitch |");
    println!("|---|---|---|---|");
    for (name, lo, hi, set) in rows {
        let mut worst = [0.0f64; 3];
        for x in [lo, hi] {
            let mut p = VesselPerturbation::default();
            set(&mut p, x);
            let m = model
                .perturbed(&p, RaoInterpolation::ComplexLinear)
                .expect("perturbed hull");
            for (w, e) in worst.iter_mut().zip(effect(&m)) {
                *w = w.max(e);
            }
        }
        println!(
            "| {name} ({lo:+}, {hi:+}) | {:.1} % | {:.1} % | {:.1} % |",
            100.0 * worst[0],
            100.0 * worst[1],
            100.0 * worst[2]
        );
    }
    let m = model
        .perturbed(&VesselPerturbation::default(), RaoInterpolation::AmplitudePhase)
        .expect("amplitude-phase hull");
    let e = effect(&m);
    println!(
        "| amplitude-phase interpolation | {:.1} % | {:.1} % | {:.1} % |",
        100.0 * e[0],
        100.0 * e[1],
        100.0 * e[2]
    );
    print_between_grid(model, &m);
}

/// Heave and pitch per metre of wave halfway between the data's wave-band frequencies, in head
/// and following seas, by each scheme, beside the data's motion RAO read complex-linearly.
fn print_between_grid(linear: &VesselModel, polar: &VesselModel) {
    let v = &linear.vessel;
    println!();
    println!("| T [s] | β | DOF | complex-linear | amplitude-phase | motion RAO, complex-linear |");
    println!("|---|---|---|---|---|---|");
    let band: Vec<f64> = v.omega.iter().copied().filter(|w| *w > 4.5).collect();
    for pair in band.windows(2) {
        let w = 0.5 * (pair[0] + pair[1]);
        for beta in [180.0f64, 0.0] {
            for (dof, name) in [(2usize, "heave [m/m]"), (4, "pitch [rad/m]")] {
                let b = beta.to_radians();
                let (a, p) = (
                    linear.response(w, b, AMPLITUDE).expect("in range")[dof].norm(),
                    polar.response(w, b, AMPLITUDE).expect("in range")[dof].norm(),
                );
                let rao = v
                    .motion_rao
                    .interpolate(dof, v.frequency_point(w).expect("in range"), v.heading_point(b))
                    .norm();
                println!(
                    "| {:.3} | {beta:.0}° | {name} | {a:.4} | {p:.4} | {rao:.4} |",
                    std::f64::consts::TAU / w
                );
            }
        }
    }
}
