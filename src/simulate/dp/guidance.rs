//! Guidance (eq. 55–63) of the DP system (the module documentation of `dp` gives the sources).

use serde::{Deserialize, Serialize};

use super::{wrap_angle, GuidanceConfig};

/// What the guidance should do.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Target {
    /// Hold the pose η_d = `eta` at once (a set-point jump).
    Hold {
        /// The pose [N, E, ψ] [m, m, rad].
        eta: [f64; 3],
    },
    /// Straight line from (p₀, ψ₀) = `from` to (p_t, ψ_t) = `to` (eq. 57–58); η_d jumps to
    /// `from` first. The heading turns the short way.
    Line {
        /// The start [N, E, ψ] [m, m, rad].
        from: [f64; 3],
        /// The end [N, E, ψ] [m, m, rad].
        to: [f64; 3],
    },
    /// Straight line from the present desired pose to `to`; η_d stays continuous.
    MoveTo {
        /// The end [N, E, ψ] [m, m, rad].
        to: [f64; 3],
    },
}

/// One leg of a straight-line path with its own path variable s ∈ [0, 1 + λ]: the position
/// leg (s₁, a vector) or the heading leg (s₂, a scalar in slot 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Leg {
    /// Start of the leg (p₀ or ψ₀ in slot 0).
    pub(super) start: [f64; 2],
    /// η_d^s = (end − start)/(1 + λ) (eq. 59–60).
    pub(super) ds: [f64; 2],
    /// |η_d^s|.
    pub(super) ds_norm: f64,
    /// Path variable s.
    pub(super) s: f64,
    /// End of the path variable, 1 + λ.
    pub(super) s_end: f64,
    /// Speed limit along the leg (u_d or r_d).
    pub(super) speed: f64,
    /// Acceleration limit along the leg.
    pub(super) accel: f64,
    pub(super) epsilon: f64,
}

impl Leg {
    pub(super) fn new(start: [f64; 2], end: [f64; 2], speed: f64, accel: f64, g: &GuidanceConfig) -> Self {
        let s_end = 1.0 + g.lambda;
        let ds = [(end[0] - start[0]) / s_end, (end[1] - start[1]) / s_end];
        Leg {
            start,
            ds,
            ds_norm: ds[0].hypot(ds[1]),
            s: 0.0,
            s_end,
            speed,
            accel,
            epsilon: g.epsilon,
        }
    }

    /// Point of the leg at s (eq. 57–58): ((1 + λ − s) p₀ + s p_t)/(1 + λ) = p₀ + s η_d^s.
    pub(super) fn point(&self) -> [f64; 2] {
        [
            self.start[0] + self.s * self.ds[0],
            self.start[1] + self.s * self.ds[1],
        ]
    }

    /// Path speed u_s and its time derivative along the leg at `elapsed` seconds since the
    /// leg began and path variable `s`: u_s = min(u_d, a·t, √(2a·ℓ_left)), which ramps up in
    /// time and brakes in distance so the leg ends at rest. σ (eq. 61) is 0 at the end.
    pub(super) fn path_speed(&self, elapsed: f64, s: f64) -> (f64, f64) {
        let left = (self.s_end - s).max(0.0) * self.ds_norm;
        if left <= 0.0 {
            return (0.0, 0.0);
        }
        let ramp = self.accel * elapsed.max(0.0);
        let brake = (2.0 * self.accel * left).sqrt();
        if self.speed <= ramp.min(brake) {
            (self.speed, 0.0)
        } else if ramp <= brake {
            (ramp, self.accel)
        } else {
            (brake, -self.accel)
        }
    }

    /// ṡ = v_s = σ u_s/(|η_d^s| + ε) (eq. 61–62).
    fn s_dot(&self, elapsed: f64, s: f64) -> f64 {
        self.path_speed(elapsed, s).0 / (self.ds_norm + self.epsilon)
    }

    /// (η_d^s ṡ, η_d^s s̈): with a straight line η_d^{s²} = 0, and s̈ = v_s^t + v_s^s ṡ, the
    /// terms of eq. 82–83 that carry the reference.
    fn rates(&self, elapsed: f64) -> ([f64; 2], [f64; 2]) {
        let (u, u_dot) = self.path_speed(elapsed, self.s);
        let k = 1.0 / (self.ds_norm + self.epsilon);
        let (sd, sdd) = (u * k, u_dot * k);
        (
            [self.ds[0] * sd, self.ds[1] * sd],
            [self.ds[0] * sdd, self.ds[1] * sdd],
        )
    }

    /// Advances s over h by Heun's method, clamped to the end of the leg.
    pub(super) fn advance(&mut self, elapsed: f64, h: f64) {
        if self.s >= self.s_end || self.ds_norm == 0.0 {
            self.s = self.s_end;
            return;
        }
        let k1 = self.s_dot(elapsed, self.s);
        let k2 = self.s_dot(elapsed + h, (self.s + h * k1).min(self.s_end));
        self.s = (self.s + 0.5 * h * (k1 + k2)).min(self.s_end);
        // A leg that brakes as √(2a·ℓ) ends in finite time; close the last micrometre.
        if (self.s_end - self.s) * self.ds_norm < 1e-9 {
            self.s = self.s_end;
        }
    }
}

/// Guidance state: a held pose or a straight line with separate position and heading legs.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Guidance {
    pub(super) position: Leg,
    pub(super) heading: Leg,
    /// Time the present target began, set by the first step after `set_target`.
    pub(super) t_start: Option<f64>,
}

impl Guidance {
    pub(super) fn hold(eta: [f64; 3], g: &GuidanceConfig) -> Self {
        Self::line(eta, eta, g)
    }

    pub(super) fn line(from: [f64; 3], to: [f64; 3], g: &GuidanceConfig) -> Self {
        // Turn the short way: ψ_t is taken as ψ₀ + wrap(ψ_t − ψ₀); ψ_d itself is not wrapped
        // inside the leg, only on output.
        let psi0 = from[2];
        let psit = psi0 + wrap_angle(to[2] - psi0);
        Guidance {
            position: Leg::new([from[0], from[1]], [to[0], to[1]], g.path_speed, g.path_accel, g),
            heading: Leg::new([psi0, 0.0], [psit, 0.0], g.heading_rate, g.heading_accel, g),
            t_start: None,
        }
    }

    /// η_d, η̇_d, η̈_d in {n} at time t.
    pub(super) fn reference(&mut self, t: f64) -> [[f64; 3]; 3] {
        let t0 = *self.t_start.get_or_insert(t);
        let el = t - t0;
        let p = self.position.point();
        let psi = self.heading.point()[0];
        let (pv, pa) = self.position.rates(el);
        let (hv, ha) = self.heading.rates(el);
        [
            [p[0], p[1], wrap_angle(psi)],
            [pv[0], pv[1], hv[0]],
            [pa[0], pa[1], ha[0]],
        ]
    }

    pub(super) fn advance(&mut self, t: f64, dt: f64, n: usize) {
        let t0 = *self.t_start.get_or_insert(t);
        let h = dt / n as f64;
        for i in 0..n {
            let el = t - t0 + i as f64 * h;
            self.position.advance(el, h);
            self.heading.advance(el, h);
        }
    }

    /// The present desired pose, heading wrapped.
    pub(super) fn pose(&self) -> [f64; 3] {
        let p = self.position.point();
        [p[0], p[1], wrap_angle(self.heading.point()[0])]
    }
}
