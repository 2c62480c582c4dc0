//! The evaluation's pictures, drawn with the dataset stage's rasteriser: estimate against truth
//! with the identity (grey) and the least-squares line (orange), the sector confusion matrix, and errors against Tp
//! and direction.

use super::{regression, Pair};
use crate::dataset::plot::{tick_label, ticks, Canvas, BLACK, GREY, PALETTE, WHITE};

const W: usize = 720;
const H: usize = 560;
const L: i64 = 90;
const R: i64 = 30;
const T: i64 = 50;
const B: i64 = 70;

/// A scatter plot of `points` with axes, ticks and labels; `identity` draws y = x; the least
/// squares line is drawn and named in the title.
pub fn scatter(title: &str, x_label: &str, y_label: &str, points: &[(f64, f64)], identity: bool) -> Canvas {
    let mut c = Canvas::new(W, H);
    c.fill(0, 0, W as i64, H as i64, WHITE);
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = finite.iter().fold(
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY),
        |(a, b, c, d), (x, y)| (a.min(*x), b.max(*x), c.min(*y), d.max(*y)),
    );
    if identity {
        (x0, x1) = (x0.min(y0), x1.max(y1));
        (y0, y1) = (x0, x1);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 <= x0 {
        (x0, x1) = (x0 - 1.0, x0 + 1.0);
    }
    if y1 <= y0 {
        (y0, y1) = (y0 - 1.0, y0 + 1.0);
    }
    let pad = |a: f64, b: f64| (a - 0.05 * (b - a), b + 0.05 * (b - a));
    let ((x0, x1), (y0, y1)) = (pad(x0, x1), pad(y0, y1));
    let (pw, ph) = (W as i64 - L - R, H as i64 - T - B);
    let px = |x: f64| L + ((x - x0) / (x1 - x0) * pw as f64).round() as i64;
    let py = |y: f64| T + ph - ((y - y0) / (y1 - y0) * ph as f64).round() as i64;
    for (ts, horizontal) in [(ticks(x0, x1, 6), true), (ticks(y0, y1, 6), false)] {
        let step = if ts.len() > 1 { ts[1] - ts[0] } else { 1.0 };
        for t in ts {
            let label = tick_label(t, step);
            if horizontal {
                c.vline(px(t), T, T + ph, GREY);
                c.text_centred(px(t), T + ph + 8, &label, BLACK);
            } else {
                c.hline(L, L + pw, py(t), GREY);
                c.text(
                    L - 10 - crate::dataset::plot::text_width(&label) as i64,
                    py(t) - 6,
                    &label,
                    BLACK,
                );
            }
        }
    }
    c.hline(L, L + pw, T + ph, BLACK);
    c.vline(L, T, T + ph, BLACK);
    let line = |c: &mut Canvas, a: f64, b: f64, col| {
        for k in 0..=pw {
            let x = x0 + (x1 - x0) * k as f64 / pw as f64;
            let y = py(a + b * x);
            if (T..=T + ph).contains(&y) {
                c.fill(L + k, y - 1, L + k + 1, y + 1, col);
            }
        }
    };
    if identity {
        line(&mut c, 0.0, 1.0, GREY);
    }
    for (x, y) in &finite {
        c.fill(px(*x) - 2, py(*y) - 2, px(*x) + 2, py(*y) + 2, PALETTE[0]);
    }
    let xs: Vec<f64> = finite.iter().map(|p| p.0).collect();
    let ys: Vec<f64> = finite.iter().map(|p| p.1).collect();
    let fit = regression(&xs, &ys);
    if let Some((a, b)) = fit {
        line(&mut c, a, b, PALETTE[1]);
    }
    c.text_centred(W as i64 / 2, 8, title, BLACK);
    let fit_text = match fit {
        Some((a, b)) => format!("least squares y = {a:.3} + {b:.3} x, n = {}", finite.len()),
        None => format!("n = {}", finite.len()),
    };
    c.text_centred(W as i64 / 2, 26, &fit_text, PALETTE[1]);
    c.text_centred(L + pw / 2, H as i64 - 30, x_label, BLACK);
    c.text_up(15, T + ph / 2, y_label, BLACK);
    c
}

/// The 12 × 12 sector confusion matrix, each row shaded by its share, counts written in.
pub fn confusion(matrix: &[[usize; 12]; 12]) -> Canvas {
    let mut c = Canvas::new(W, H);
    c.fill(0, 0, W as i64, H as i64, WHITE);
    let cell = ((H as i64 - T - B).min(W as i64 - L - R)) / 12;
    for (t, row) in matrix.iter().enumerate() {
        let total: usize = row.iter().sum();
        for (e, &n) in row.iter().enumerate() {
            let share = if total > 0 { n as f64 / total as f64 } else { 0.0 };
            let shade = |base: u8| (255.0 - share * (255.0 - f64::from(base))) as u8;
            let col = [shade(PALETTE[0][0]), shade(PALETTE[0][1]), shade(PALETTE[0][2])];
            let (x, y) = (L + e as i64 * cell, T + t as i64 * cell);
            c.fill(x, y, x + cell, y + cell, col);
            if n > 0 {
                c.text_centred(
                    x + cell / 2,
                    y + cell / 2 - 6,
                    &n.to_string(),
                    if share > 0.5 { WHITE } else { BLACK },
                );
            }
        }
        c.text(
            L - 30,
            T + t as i64 * cell + cell / 2 - 6,
            &(t + 1).to_string(),
            BLACK,
        );
        c.text_centred(
            L + t as i64 * cell + cell / 2,
            T + 12 * cell + 8,
            &(t + 1).to_string(),
            BLACK,
        );
    }
    c.text_centred(
        W as i64 / 2,
        15,
        "Sector confusion (rows: true, columns: estimated)",
        BLACK,
    );
    c.text_centred(L + 6 * cell, T + 12 * cell + 35, "estimated sector", BLACK);
    c.text_up(15, T + 6 * cell, "true sector", BLACK);
    c
}

/// The reliability diagram (Guo et al. 2017, fig. 1): per confidence bin a bar up to the share
/// of right sectors, the bin's mean stated probability as a tick, its count written in; the
/// diagonal is a calibrated model.
pub fn reliability(c: &super::SectorCalibration) -> Canvas {
    let mut cv = Canvas::new(W, H);
    cv.fill(0, 0, W as i64, H as i64, WHITE);
    let (pw, ph) = (W as i64 - L - R, H as i64 - T - B);
    let px = |x: f64| L + (x * pw as f64).round() as i64;
    let py = |y: f64| T + ph - (y * ph as f64).round() as i64;
    for k in 0..=5 {
        let t = k as f64 / 5.0;
        let label = format!("{t:.1}");
        cv.vline(px(t), T, T + ph, GREY);
        cv.text_centred(px(t), T + ph + 8, &label, BLACK);
        cv.hline(L, L + pw, py(t), GREY);
        cv.text(
            L - 10 - crate::dataset::plot::text_width(&label) as i64,
            py(t) - 6,
            &label,
            BLACK,
        );
    }
    for b in &c.bins {
        let (x0, x1) = (px(b.lo) + 2, px(b.hi) - 2);
        cv.fill(x0, py(b.accuracy), x1, py(0.0), [158, 202, 225]);
        cv.fill(x0, py(b.confidence) - 1, x1, py(b.confidence) + 1, PALETTE[1]);
        cv.text_centred(
            (x0 + x1) / 2,
            py(b.accuracy.max(b.confidence)) - 16,
            &b.n.to_string(),
            BLACK,
        );
    }
    for k in 0..=pw {
        let y = py(k as f64 / pw as f64);
        cv.fill(L + k, y, L + k + 1, y + 1, GREY);
    }
    cv.hline(L, L + pw, T + ph, BLACK);
    cv.vline(L, T, T + ph, BLACK);
    cv.text_centred(
        W as i64 / 2,
        8,
        &format!("Sector reliability: ECE {:.3}, {} windows", c.ece, c.n),
        BLACK,
    );
    cv.text_centred(
        W as i64 / 2,
        26,
        "bars: share right; orange: stated; numbers: windows",
        PALETTE[1],
    );
    cv.text_centred(
        L + pw / 2,
        H as i64 - 30,
        "stated probability of the chosen sector",
        BLACK,
    );
    cv.text_up(15, T + ph / 2, "share of sectors right", BLACK);
    cv
}

/// Every picture of an evaluation, as (file name, PNG bytes).
pub fn all(pairs: &[Pair], matrix: &[[usize; 12]; 12]) -> Vec<(&'static str, Vec<u8>)> {
    let pct = |e: f64, t: f64| 100.0 * (e - t) / t;
    let hs: Vec<(f64, f64)> = pairs.iter().map(|p| (p.hs_true, p.hs)).collect();
    let tp: Vec<(f64, f64)> = pairs.iter().map(|p| (p.tp_true, p.tp)).collect();
    let hs_vs_tp: Vec<(f64, f64)> = pairs.iter().map(|p| (p.tp_true, pct(p.hs, p.hs_true))).collect();
    let hs_vs_dir: Vec<(f64, f64)> = pairs
        .iter()
        .map(|p| (p.direction_true, pct(p.hs, p.hs_true)))
        .collect();
    let tp_vs_dir: Vec<(f64, f64)> = pairs
        .iter()
        .map(|p| (p.direction_true, pct(p.tp, p.tp_true)))
        .collect();
    let mut out = vec![
        (
            "hs.png",
            scatter(
                "Hs: estimate against truth",
                "true Hs [m]",
                "estimated Hs [m]",
                &hs,
                true,
            )
            .png(),
        ),
        (
            "tp.png",
            scatter(
                "Tp: estimate against truth",
                "true Tp [s]",
                "estimated Tp [s]",
                &tp,
                true,
            )
            .png(),
        ),
        ("confusion.png", confusion(matrix).png()),
        (
            "hs-error-vs-tp.png",
            scatter(
                "Hs error against Tp",
                "true Tp [s]",
                "Hs error [%]",
                &hs_vs_tp,
                false,
            )
            .png(),
        ),
        (
            "hs-error-vs-direction.png",
            scatter(
                "Hs error against direction",
                "true direction [deg]",
                "Hs error [%]",
                &hs_vs_dir,
                false,
            )
            .png(),
        ),
        (
            "tp-error-vs-direction.png",
            scatter(
                "Tp error against direction",
                "true direction [deg]",
                "Tp error [%]",
                &tp_vs_dir,
                false,
            )
            .png(),
        ),
    ];
    if let Some(c) = super::sector_calibration(pairs) {
        out.push(("reliability.png", reliability(&c).png()));
    }
    out
}
