#[allow(dead_code, clippy::all, unused_imports)]
mod old {
    use crate::fuse::*;
    use crate::fuse::align::{self, AlignReport, Aligned, ImuSeries};
    use crate::fuse::filter::{bias_estimate, derivative_central, detrend, BiasRemoval, Butterworth};
    use crate::fuse::fusion::{gravity_body, GyroAided, Method};
    use crate::fuse::attitude;
    use nalgebra::{Vector3, Matrix3};
fn rms_of(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

/// Zero-phase fusion of a whole record.
pub fn old_fuse_offline(
    series: Vec<ImuSeries>,
    mounting: &[Mounting],
    pose: Option<&PoseTrack>,
    cfg: &FuseConfig,
) -> Result<FusedSeries, FuseError> {
    let aligned = align::align(&series, cfg.max_gap_s)?;
    // The samples as read are on the clock now: their memory goes before fusion's.
    drop(series);
    let rate = aligned.report.rate_hz;
    let out_rate = cfg.output_rate_hz.unwrap_or(rate);
    let cfg = &cfg.resolved(out_rate);
    let filter = Butterworth::low_pass(cfg.order, cfg.cutoff(), rate)?;
    if out_rate > rate * (1.0 + 1e-9) || out_rate.is_nan() || out_rate <= 0.0 {
        return Err(FuseError::Config(format!(
            "output rate {out_rate} Hz must be positive and at most the IMU rate {rate:.3} Hz"
        )));
    }
    if cfg.cutoff() >= out_rate / 2.0 {
        return Err(FuseError::Config(format!(
            "the low-pass cut-off {} Hz must be below half the output rate ({} Hz), or the output aliases",
            cfg.cutoff(),
            out_rate / 2.0
        )));
    }
    let solver = Solver::new(cfg.method, mounting, cfg, rate)?;
    let source = attitude_source(cfg.attitude, pose.is_some_and(|p| !p.t_ns.is_empty()))?;
    let h = 1.0 / rate;
    let n_imu = mounting.len();
    let mut out = FusedSeries {
        t_ns: Vec::new(),
        a: Vec::new(),
        alpha: Vec::new(),
        omega: Vec::new(),
        residual: Vec::new(),
        filled: Vec::new(),
        report: FuseReport {
            method: cfg.method.name(),
            cond: solver.cond(),
            causal: false,
            cutoff_hz: cfg.cutoff(),
            order: cfg.order,
            filter_lag_s: 0.0,
            bias: bias_name(cfg.bias),
            attitude: source,
            output_rate_hz: out_rate,
            alignment: aligned.report.clone(),
            imus: Vec::new(),
            warnings: aligned.report.warnings(),
        },
    };
    let mut loo_sq = vec![(0.0, 0usize); n_imu];
    for seg in aligned.segments.clone() {
        let min_len = 8.max((rate / cfg.cutoff()).ceil() as usize);
        if seg.len() < min_len {
            out.report.warnings.push(format!(
                "a segment of {} samples (shorter than {min_len}) left out",
                seg.len()
            ));
            continue;
        }
        let s = fuse_segment(&aligned, seg, mounting, pose, source, &filter, &solver, cfg, h)?;
        leave_one_out(&s, mounting, cfg, rate, &mut loo_sq);
        decimate_into(&mut out, s, rate, out_rate);
    }
    if out.t_ns.is_empty() {
        return Err(FuseError::Config("no segment long enough to fuse".into()));
    }
    out.report.imus = quality(&out, mounting, cfg, rate, &loo_sq);
    for q in out.report.imus.iter().filter(|q| q.flagged) {
        out.report.warnings.push(format!(
            "/imu/{}: residual {:.2e} m/s² is far above its noise ({:.1e}) and the other IMUs': failed or mis-mounted?",
            q.id,
            q.residual_rms,
            q.expected_rms
        ));
    }
    Ok(out)
}

/// A fused segment at the IMU rate, before decimation.
struct Segment {
    t_ns: Vec<i64>,
    a: Vec<Vector3<f64>>,
    alpha: Vec<Vector3<f64>>,
    omega: Vec<Vector3<f64>>,
    residual: Vec<Vec<Vector3<f64>>>,
    filled: Vec<bool>,
    /// Inputs of the fit, kept for the leave-one-out check: y_i per IMU and α_gyro.
    y: Vec<Vec<Vector3<f64>>>,
    alpha_gyro: Vec<Vector3<f64>>,
}

#[allow(clippy::too_many_arguments)]
fn fuse_segment(
    al: &Aligned,
    seg: std::ops::Range<usize>,
    mounting: &[Mounting],
    pose: Option<&PoseTrack>,
    source: &str,
    filter: &Butterworth,
    solver: &Solver,
    cfg: &FuseConfig,
    h: f64,
) -> Result<Segment, FuseError> {
    let n = seg.len();
    let t_ns = al.t_ns[seg.clone()].to_vec();
    // 1. Into {b}, then 3. the low-pass, per channel.
    let mut gyro_b = Vec::with_capacity(mounting.len());
    let mut f_b = Vec::with_capacity(mounting.len());
    for (i, m) in mounting.iter().enumerate() {
        let g: Vec<Vector3<f64>> = al.gyro[i][seg.clone()]
            .iter()
            .map(|v| m.sensor_to_body * v)
            .collect();
        let f: Vec<Vector3<f64>> = al.accel[i][seg.clone()]
            .iter()
            .map(|v| m.sensor_to_body * v)
            .collect();
        gyro_b.push(filter_vectors(&g, |x| filter.zero_phase(x)));
        f_b.push(filter_vectors(&f, |x| filter.zero_phase(x)));
    }
    // 4. Gyro bias, then ω as the noise-weighted mean of the gyros, and its derivative.
    for g in &mut gyro_b {
        remove_bias(g, cfg.bias, h);
    }
    let weights: Vec<Vector3<f64>> = mounting
        .iter()
        .map(|m| {
            let s = m.sensor_to_body.abs() * Vector3::from(m.noise.gyro_std_rad_s);
            s.map(|v| 1.0 / (v * v))
        })
        .collect();
    let wsum: Vector3<f64> = weights.iter().sum();
    let omega: Vec<Vector3<f64>> = (0..n)
        .map(|k| {
            let mut w = Vector3::zeros();
            for (i, g) in gyro_b.iter().enumerate() {
                w += g[k].component_mul(&weights[i]);
            }
            w.component_div(&wsum)
        })
        .collect();
    drop(gyro_b); // only ω needed it
    let alpha_gyro = filter_vectors(&omega, |x| derivative_central(x, h));
    // 5. Attitude and gravity.
    let angles = match (source, pose) {
        ("pose", Some(p)) => attitude::from_pose(&p.t_ns, &p.angles, &t_ns),
        _ => attitude::from_gyros(&omega, h),
    };
    let g_b: Vec<Vector3<f64>> = angles.iter().map(|&(p, t)| gravity_body(p, t, cfg.g)).collect();
    // Accelerometer bias: the mean of y_i = f_i + ḡ − ω×(ω×l_i), which is a + α×l_i.
    let mut y: Vec<Vec<Vector3<f64>>> = mounting
        .iter()
        .zip(&f_b)
        .map(|(m, f)| {
            (0..n)
                .map(|k| f[k] + g_b[k] - omega[k].cross(&omega[k].cross(&m.lever)))
                .collect()
        })
        .collect();
    for (i, yi) in y.iter_mut().enumerate() {
        let before = yi.clone();
        remove_bias(yi, cfg.bias, h);
        for k in 0..n {
            f_b[i][k] -= before[k] - yi[k];
        }
    }
    // 6. Fusion.
    let mut a = Vec::with_capacity(n);
    let mut alpha = Vec::with_capacity(n);
    let mut residual = Vec::with_capacity(n);
    let mut f_k = vec![Vector3::zeros(); mounting.len()];
    for k in 0..n {
        for (i, f) in f_b.iter().enumerate() {
            f_k[i] = f[k];
        }
        let mut r = vec![Vector3::zeros(); mounting.len()];
        let x = solver.solve(&f_k, &g_b[k], &omega[k], &alpha_gyro[k], &mut r);
        a.push(x.a);
        alpha.push(x.alpha);
        residual.push(r);
    }
    if cfg.bias != BiasRemoval::None {
        restore_mean_acceleration(&mut a, &omega, cfg.bias, h);
    }
    Ok(Segment {
        filled: al.filled[seg].to_vec(),
        t_ns,
        a,
        alpha,
        omega,
        residual,
        y,
        alpha_gyro,
    })
}

/// Bias removal leaves a with zero mean, but a = v̇ + ω×v (eq. 32) does not have zero mean:
/// v̇ does (the velocity of a vessel in DP stays bounded), ω×v has a second-order mean where
/// roll rate and sway velocity, or pitch rate and surge velocity, move together (0.7 % of the
/// heave acceleration's RMS in a 120-s head sea). It is restored from v̂, the integral of a with
/// its mean and trend removed: a += mean(ω × v̂) over the same window as the bias.
fn restore_mean_acceleration(a: &mut [Vector3<f64>], omega: &[Vector3<f64>], bias: BiasRemoval, h: f64) {
    let mut v = vec![Vector3::zeros(); a.len()];
    for k in 1..a.len() {
        v[k] = v[k - 1] + (a[k - 1] + a[k]) * (0.5 * h);
    }
    for c in 0..3 {
        let mut x: Vec<f64> = v.iter().map(|s| s[c]).collect();
        detrend(&mut x);
        for (s, x) in v.iter_mut().zip(x) {
            s[c] = x;
        }
    }
    let mut coriolis: Vec<Vector3<f64>> = omega.iter().zip(&v).map(|(w, v)| w.cross(v)).collect();
    let raw = coriolis.clone();
    remove_bias(&mut coriolis, bias, h);
    for k in 0..a.len() {
        a[k] += raw[k] - coriolis[k];
    }
}

/// Applies a scalar operation to each component of a vector series.
fn filter_vectors(v: &[Vector3<f64>], op: impl Fn(&[f64]) -> Vec<f64>) -> Vec<Vector3<f64>> {
    let comps: Vec<Vec<f64>> = (0..3)
        .map(|c| op(&v.iter().map(|x| x[c]).collect::<Vec<_>>()))
        .collect();
    (0..v.len())
        .map(|k| Vector3::new(comps[0][k], comps[1][k], comps[2][k]))
        .collect()
}

fn remove_bias(v: &mut [Vector3<f64>], removal: BiasRemoval, h: f64) {
    for c in 0..3 {
        let x: Vec<f64> = v.iter().map(|s| s[c]).collect();
        let b = bias_estimate(&x, removal, h);
        for (s, b) in v.iter_mut().zip(b) {
            s[c] -= b;
        }
    }
}

/// Accumulates, per IMU i, the squared residuals of the other IMUs in the fit without i
/// (gyro-aided with three or more IMUs).
fn leave_one_out(s: &Segment, mounting: &[Mounting], cfg: &FuseConfig, rate: f64, acc: &mut [(f64, usize)]) {
    let n_imu = mounting.len();
    if cfg.method != Method::GyroAided || n_imu < 3 {
        return;
    }
    for (skip, acc) in acc.iter_mut().enumerate().take(n_imu) {
        let keep: Vec<usize> = (0..n_imu).filter(|i| *i != skip).collect();
        let others: Vec<Mounting> = keep.iter().map(|&i| mounting[i].clone()).collect();
        let ids: Vec<String> = others.iter().map(|m| m.id.clone()).collect();
        let levers: Vec<Vector3<f64>> = others.iter().map(|m| m.lever).collect();
        let Ok(fit) = GyroAided::new(&ids, &levers, &row_noise(&others, cfg, rate)) else {
            continue;
        };
        let mut r = vec![Vector3::zeros(); others.len()];
        for k in 0..s.t_ns.len() {
            // y_j already has gravity and the centripetal term in it: ḡ = 0 and ω = 0 here.
            let yk: Vec<Vector3<f64>> = keep.iter().map(|&i| s.y[i][k]).collect();
            fit.solve(
                &yk,
                &Vector3::zeros(),
                &Vector3::zeros(),
                &s.alpha_gyro[k],
                &mut r,
            );
            acc.0 += r.iter().map(|e| e.norm_squared()).sum::<f64>();
            acc.1 += r.len();
        }
    }
}

/// Per-IMU residual statistics, and the flag: when the fit of all IMUs misfits by far more
/// than their noise, the IMU whose removal alone brings the others back near their noise is
/// the failed or mis-mounted one.
fn quality(
    out: &FusedSeries,
    mounting: &[Mounting],
    cfg: &FuseConfig,
    rate: f64,
    without: &[(f64, usize)],
) -> Vec<ImuQuality> {
    let band = (2.0 * cfg.cutoff().min(rate / 2.0) / rate).sqrt();
    let mut q: Vec<ImuQuality> = mounting
        .iter()
        .enumerate()
        .map(|(i, m)| ImuQuality {
            id: m.id.clone(),
            residual_rms: rms_of(out.residual.iter().map(|r| r[i].norm())),
            others_without_rms: (without[i].1 > 0).then(|| (without[i].0 / without[i].1 as f64).sqrt()),
            expected_rms: Vector3::from(m.noise.accel_std_m_s2).norm() * band,
            flagged: false,
        })
        .collect();
    let expected = q.iter().map(|x| x.expected_rms).fold(0.0, f64::max);
    let all = rms_of(out.residual.iter().flat_map(|r| r.iter().map(|e| e.norm())));
    let mut order: Vec<(usize, f64)> = q
        .iter()
        .enumerate()
        .filter_map(|(i, x)| x.others_without_rms.map(|v| (i, v)))
        .collect();
    order.sort_by(|a, b| a.1.total_cmp(&b.1));
    if let [(best, best_rms), (_, next_rms), ..] = order[..] {
        // Misfit ten times the noise; without `best` the rest fit three times better than
        // without any other IMU, and within a quarter of the full fit's misfit.
        if all > 10.0 * expected && next_rms > 3.0 * best_rms && best_rms < 0.25 * all {
            q[best].flagged = true;
        }
    }
    q
}

/// Appends a segment to the output at `out_rate` (linear interpolation of the low-passed
/// signals; the cut-off is below the output's Nyquist frequency).
fn decimate_into(out: &mut FusedSeries, s: Segment, rate: f64, out_rate: f64) {
    if (out_rate - rate).abs() <= rate * 1e-9 {
        // The first segment's arrays become the output's, rather than being copied into it.
        fn append<T>(to: &mut Vec<T>, from: Vec<T>) {
            if to.is_empty() {
                *to = from;
            } else {
                to.extend(from);
            }
        }
        append(&mut out.t_ns, s.t_ns);
        append(&mut out.a, s.a);
        append(&mut out.alpha, s.alpha);
        append(&mut out.omega, s.omega);
        append(&mut out.residual, s.residual);
        append(&mut out.filled, s.filled);
        return;
    }
    let t0 = s.t_ns[0];
    let t_end = *s.t_ns.last().expect("non-empty");
    let step = 1e9 / out_rate;
    let mut j = 0usize;
    let mut k = 0u64;
    loop {
        let t = t0 + (k as f64 * step).round() as i64;
        if t > t_end {
            break;
        }
        while j + 2 < s.t_ns.len() && s.t_ns[j + 1] <= t {
            j += 1;
        }
        let (ta, tb) = (s.t_ns[j], s.t_ns[(j + 1).min(s.t_ns.len() - 1)]);
        let w = if tb > ta {
            (t - ta) as f64 / (tb - ta) as f64
        } else {
            0.0
        };
        let jb = (j + 1).min(s.t_ns.len() - 1);
        let lerp = |v: &[Vector3<f64>]| v[j] * (1.0 - w) + v[jb] * w;
        out.t_ns.push(t);
        out.a.push(lerp(&s.a));
        out.alpha.push(lerp(&s.alpha));
        out.omega.push(lerp(&s.omega));
        out.residual.push(
            (0..s.residual[j].len())
                .map(|i| s.residual[j][i] * (1.0 - w) + s.residual[jb][i] * w)
                .collect(),
        );
        out.filled.push(s.filled[j] || s.filled[jb]);
        k += 1;
    }
}


}

#[cfg(test)]
mod compare {
    use crate::fuse::*;
    use crate::fuse::filter::BiasRemoval;
    use crate::fuse::fusion::Method;
    use crate::simulate::imu::ImuNoise;
    use nalgebra::{Matrix3, Vector3};
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_new_offline_fusion_is_the_old_to_the_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let levers = [Vector3::new(1.0, 0.2, -0.1), Vector3::new(-1.0, 0.3, 0.0), Vector3::new(0.1, -0.4, 0.2), Vector3::new(0.5, 0.5, -0.3)];
        let mut checked = 0;
        for case in 0..60 {
            let n_imu = rng.random_range(2..5);
            let mounting: Vec<Mounting> = (0..n_imu).map(|i| Mounting { id: format!("m{i}"), sensor_to_body: if i == 1 { Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)) } else { Matrix3::identity() }, lever: levers[i], noise: ImuNoise::thesis() }).collect();
            let n = rng.random_range(50..4000);
            let dt = 10_000_000i64;
            let mut t: Vec<i64> = (0..n).map(|k| 1_000_000_000 + k as i64 * dt).collect();
            if rng.random_bool(0.5) && n > 300 { let a = rng.random_range(0..n-200); t.drain(a..a + rng.random_range(1..60)); }
            let series: Vec<ImuSeries> = (0..n_imu).map(|i| {
                let f = |x: i64, c: usize| { let s = x as f64 * 1e-9; 0.02 * (s * (1.3 + c as f64 + i as f64 * 0.1)).sin() + 0.001 * c as f64 };
                ImuSeries { id: format!("m{i}"), gyro: t.iter().map(|&x| [f(x,0), f(x,1), f(x,2)]).collect(), accel: t.iter().map(|&x| [f(x,1) * 3.0, f(x,2), -9.81 + f(x,0)]).collect(), t_ns: t.clone() }
            }).collect();
            let pose = PoseTrack { t_ns: (0..n/2).map(|k| 1_000_000_000 + k as i64 * 2 * dt + 3_000_000).collect(), angles: (0..n/2).map(|k| (0.01 * (k as f64 * 0.1).sin(), 0.02 * (k as f64 * 0.07).cos())).collect() };
            let mut cfg = FuseConfig::default();
            cfg.bias = [BiasRemoval::None, BiasRemoval::Mean, BiasRemoval::Window(3.0)][rng.random_range(0..3)];
            cfg.method = if rng.random_bool(0.3) && n_imu >= 3 { Method::Thesis } else { Method::GyroAided };
            if n_imu < 3 { cfg.method = Method::GyroAided; }
            cfg.attitude = [AttitudeSource::Auto, AttitudeSource::Gyros][rng.random_range(0..2)];
            if rng.random_bool(0.3) { cfg.output_rate_hz = Some(30.0); }
            let with_pose = rng.random_bool(0.5);
            let p = with_pose.then_some(&pose);
            let old = super::old::old_fuse_offline(series.clone(), &mounting, p, &cfg);
            let new = fuse_offline(series, &mounting, p, &cfg);
            match (old, new) {
                (Ok(o), Ok(n)) => {
                    checked += 1;
                    assert_eq!(o.report, n.report, "case {case}");
                    assert_eq!(o.t_ns, n.t_ns, "case {case}");
                    assert_eq!(o.filled, n.filled, "case {case}");
                    for k in 0..o.t_ns.len() {
                        for c in 0..3 {
                            assert_eq!(o.a[k][c].to_bits(), n.a[k][c].to_bits(), "case {case} k {k}");
                            assert_eq!(o.alpha[k][c].to_bits(), n.alpha[k][c].to_bits(), "case {case}");
                            assert_eq!(o.omega[k][c].to_bits(), n.omega[k][c].to_bits(), "case {case}");
                            for i in 0..o.residual[k].len() { assert_eq!(o.residual[k][i][c].to_bits(), n.residual[k][i][c].to_bits(), "case {case}"); }
                        }
                    }
                }
                (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                (a, b) => panic!("case {case}: {:?} vs {:?}", a.map(|_| ()).err(), b.map(|_| ()).err()),
            }
        }
        eprintln!("checked {checked}");
        assert!(checked > 30);
    }
}
