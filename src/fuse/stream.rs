//! The streaming clock of the causal fusion: which IMU samples are fused together, and when.
//!
//! The first IMU's samples are the clock. An instant is due once a later message (of any
//! topic) shows that every IMU's sample at that time has been read; it is fused with every
//! other IMU's latest sample (sample-and-hold; the largest hold is the reported skew) and with
//! roll and pitch extrapolated from the two latest poses. Pure: the MCAP adapter
//! (`fuse::output`) feeds it messages in log-time order and writes what it gives.

use nalgebra::Vector3;

/// An IMU's latest sample: time [ns], angular velocity [rad/s], specific force [m/s²].
type Held = (i64, Vector3<f64>, Vector3<f64>);

/// What one clock instant is fused from.
#[derive(Debug, Clone, PartialEq)]
pub struct Instant {
    /// The clock instant, a sample time of the first IMU \[ns\].
    pub t_ns: i64,
    /// Angular velocity of every IMU, in rig order [rad/s].
    pub gyro: Vec<Vector3<f64>>,
    /// Specific force of every IMU, in rig order [m/s²].
    pub accel: Vec<Vector3<f64>>,
    /// Roll and pitch at `t_ns` from the pose \[rad\], when poses were taken.
    pub roll_pitch: Option<(f64, f64)>,
}

/// The streaming state: the IMUs' latest samples, the pending clock instant, the two latest
/// poses, and the counts the fusion report gives.
#[derive(Debug, Clone, PartialEq)]
pub struct Stream {
    latest: Vec<Option<Held>>,
    pending: Option<i64>,
    last_clock: Option<i64>,
    /// The latest pose first: (time [ns], (roll, pitch) [rad]).
    pose: [Option<(i64, (f64, f64))>; 2],
    /// The largest hold of a sample fused at a later clock instant \[ns\].
    pub max_skew_ns: i64,
    /// IMU samples older than the clock (or than their IMU's latest), left out.
    pub dropped_out_of_order: usize,
    /// IMU samples with NaN or infinite values; the IMU's previous values were held.
    pub non_finite: usize,
}

impl Stream {
    /// The state for `imus` IMUs, IMU 0 the clock.
    pub fn new(imus: usize) -> Self {
        Self {
            latest: vec![None; imus],
            pending: None,
            last_clock: None,
            pose: [None, None],
            max_skew_ns: 0,
            dropped_out_of_order: 0,
            non_finite: 0,
        }
    }

    /// Takes a sample of IMU `i` at `t_ns`.
    pub fn take_imu(&mut self, i: usize, t_ns: i64, gyro: Vector3<f64>, accel: Vector3<f64>) {
        let behind_clock = i == 0 && self.last_clock.is_some_and(|c| t_ns <= c);
        let behind_itself = self.latest[i].is_some_and(|(lt, ..)| t_ns < lt);
        if behind_clock || behind_itself {
            self.dropped_out_of_order += 1;
            return;
        }
        if gyro.iter().chain(accel.iter()).all(|v| v.is_finite()) {
            self.latest[i] = Some((t_ns, gyro, accel));
        } else {
            self.non_finite += 1;
            if let Some((_, g, a)) = self.latest[i] {
                self.latest[i] = Some((t_ns, g, a));
            }
        }
        if i == 0 {
            self.pending = Some(t_ns);
        }
    }

    /// Takes a pose's roll and pitch \[rad\] at `t_ns`.
    pub fn take_pose(&mut self, t_ns: i64, roll_pitch: (f64, f64)) {
        self.pose = [Some((t_ns, roll_pitch)), self.pose[0]];
    }

    /// The pending clock instant, once a message at `now_ns` (`i64::MAX`: the end of the file)
    /// shows it complete: what to fuse, or None when some IMU has no sample yet (the instant
    /// is then passed over). Each instant is given once; it has roll and pitch when poses
    /// were taken (only where the pose is the attitude source).
    pub fn due(&mut self, now_ns: i64) -> Option<Instant> {
        let t = self.pending.filter(|t| *t < now_ns)?;
        self.pending = None;
        let mut gyro = Vec::with_capacity(self.latest.len());
        let mut accel = Vec::with_capacity(self.latest.len());
        for l in &self.latest {
            let (ti, g, a) = (*l)?;
            self.max_skew_ns = self.max_skew_ns.max((t - ti).abs());
            gyro.push(g);
            accel.push(a);
        }
        self.last_clock = Some(t);
        Some(Instant {
            t_ns: t,
            gyro,
            accel,
            roll_pitch: extrapolate_pose(&self.pose, t),
        })
    }
}

/// Roll and pitch at `t` from the two latest poses (linear extrapolation; the latest alone
/// when there is one).
fn extrapolate_pose(p: &[Option<(i64, (f64, f64))>; 2], t: i64) -> Option<(f64, f64)> {
    match p {
        [Some((t1, a1)), Some((t0, a0))] if t1 > t0 => {
            let s = (t - t1) as f64 / (t1 - t0) as f64;
            Some((a1.0 + s * (a1.0 - a0.0), a1.1 + s * (a1.1 - a0.1)))
        }
        [Some((_, a)), _] => Some(*a),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64) -> Vector3<f64> {
        Vector3::new(x, 0.0, 0.0)
    }

    #[test]
    fn an_instant_is_fused_once_a_later_message_shows_it_complete() {
        let mut s = Stream::new(2);
        s.take_imu(0, 100, v(1.0), v(10.0));
        // IMU 1 has no sample yet: the instant passes over.
        assert_eq!(s.due(150), None);
        s.take_imu(1, 100, v(2.0), v(20.0));
        s.take_imu(0, 200, v(3.0), v(30.0));
        // A message at the same time as the clock sample: not yet due.
        assert_eq!(s.due(200), None);
        let i = s.due(201).unwrap();
        assert_eq!(i.t_ns, 200);
        assert_eq!(i.gyro, vec![v(3.0), v(2.0)]);
        assert_eq!(i.accel, vec![v(30.0), v(20.0)]);
        // IMU 1's sample was held from t = 100: a skew of 100 ns.
        assert_eq!(s.max_skew_ns, 100);
        // Given once.
        assert_eq!(s.due(i64::MAX), None);
    }

    #[test]
    fn late_and_non_finite_samples_are_counted_and_never_fused() {
        let mut s = Stream::new(1);
        s.take_imu(0, 100, v(1.0), v(10.0));
        assert!(s.due(101).is_some());
        // Older than the clock.
        s.take_imu(0, 100, v(9.0), v(90.0));
        s.take_imu(0, 50, v(9.0), v(90.0));
        assert_eq!(s.dropped_out_of_order, 2);
        assert_eq!(s.due(i64::MAX), None);
        // NaN: the previous values are held at the new time.
        s.take_imu(0, 200, Vector3::new(f64::NAN, 0.0, 0.0), v(90.0));
        assert_eq!(s.non_finite, 1);
        let i = s.due(i64::MAX).unwrap();
        assert_eq!((i.t_ns, i.gyro[0], i.accel[0]), (200, v(1.0), v(10.0)));
    }

    #[test]
    fn roll_and_pitch_are_extrapolated_linearly_from_the_two_latest_poses() {
        let mut s = Stream::new(1);
        s.take_pose(0, (0.0, 0.0));
        s.take_pose(10, (0.1, -0.2));
        s.take_imu(0, 20, v(0.0), v(0.0));
        let (roll, pitch) = s.due(i64::MAX).unwrap().roll_pitch.unwrap();
        assert!((roll - 0.2).abs() < 1e-12 && (pitch + 0.4).abs() < 1e-12);
        // A stream given no poses (the gyros the attitude source) gives none.
        let mut gyros = Stream::new(1);
        gyros.take_imu(0, 30, v(0.0), v(0.0));
        assert_eq!(gyros.due(i64::MAX).unwrap().roll_pitch, None);
        // One pose alone is held.
        let mut one = Stream::new(1);
        one.take_pose(5, (0.3, 0.1));
        one.take_imu(0, 50, v(0.0), v(0.0));
        assert_eq!(one.due(i64::MAX).unwrap().roll_pitch, Some((0.3, 0.1)));
    }
}
