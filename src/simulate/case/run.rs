//! The run of one case: its checks, the set-up of the physics (hull, seas, DP, sensors), the
//! time loop and the messages it emits.

use super::*;

/// The checks of a case's own fields, before any physics.
fn check_case(case: &CaseConfig) -> Result<(), CaseError> {
    let bad = |field: &str, problem: &str| field_error(&case.id, field, problem);
    if !(case.duration_s.is_finite() && case.duration_s > 0.0) {
        return Err(bad("duration_s", "must be a positive number of seconds"));
    }
    if !(case.dt_s.is_finite() && case.dt_s > 0.0 && case.dt_s <= 0.1) {
        return Err(bad("dt_s", "must be in (0, 0.1] s"));
    }
    if !case.sea.direction_deg().is_finite() {
        return Err(bad("sea.direction_deg", "must be a finite number"));
    }
    if !(case.imu_rate_hz.is_finite() && case.imu_rate_hz > 0.0) {
        return Err(bad("imu_rate_hz", "must be positive"));
    }
    if case.dp.setpoint.iter().any(|v| !v.is_finite()) {
        return Err(bad("dp.setpoint", "must be finite"));
    }
    if case
        .dp
        .measurement_noise
        .iter()
        .any(|v| !(v.is_finite() && *v >= 0.0))
    {
        return Err(bad(
            "dp.measurement_noise",
            "standard deviations must be finite and not negative",
        ));
    }
    Ok(())
}

/// The vessel the case sails: `None` for the prepared model as it is, else the model perturbed
/// by `vessel_perturbation` (none when absent) with its force RAOs read by `interpolation`.
fn case_vessel(model: &VesselModel, case: &CaseConfig) -> Result<Option<VesselModel>, CaseError> {
    let id = case.id.as_str();
    match (&case.vessel_perturbation, case.interpolation) {
        (None, RaoInterpolation::ComplexLinear) => Ok(None),
        (p, scheme) => {
            let p = p.clone().unwrap_or_default();
            p.validate()
                .map_err(|e| field_error(id, &format!("vessel_perturbation.{}", e.field), e.problem))?;
            model
                .perturbed(&p, scheme)
                .map(Some)
                .map_err(|e| CaseError::Hull(e, id.into()))
        }
    }
}

/// A regular wave outside the vessel data's frequencies has no loads to read: refused.
fn check_regular_period(model: &VesselModel, case: &CaseConfig) -> Result<(), CaseError> {
    let SeaConfig::Regular { period_s, .. } = case.sea else {
        return Ok(());
    };
    let (lo, hi) = model.vessel.frequency_range();
    let w = std::f64::consts::TAU / period_s;
    if w < lo || w > hi {
        return Err(field_error(
            &case.id,
            "sea.period_s",
            format!(
                "{period_s} s ({w:.3} rad/s) is outside the vessel data's {:.3}–{:.3} s",
                std::f64::consts::TAU / hi,
                std::f64::consts::TAU / lo
            ),
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Set-up: vessel state, seas, DP, sensors, channels
// ---------------------------------------------------------------------------------------------

/// Steps between the events of a run, each a whole number of integration steps dt.
#[derive(Debug, Clone)]
struct Schedule {
    /// Steps between the samples of each IMU of the rig.
    imu: Vec<u64>,
    /// Steps between the position measurements the DP reads (its sensor's rate).
    position: u64,
    /// Steps between the messages of each recorded topic; `None` leaves the topic out.
    motion: Option<u64>,
    co_acceleration: Option<u64>,
    wave_elevation: Option<u64>,
    pose: Option<u64>,
    measurement: Option<u64>,
    dp: Option<u64>,
    truth: Option<u64>,
}

impl Schedule {
    /// The decimations of the rig's IMU rates, the recorded topics' rates and the DP's position
    /// reference rate `position_rate_hz` \[Hz\]; each rate that is not a whole number of steps
    /// is refused by the field that sets it, in this order.
    fn new(case: &CaseConfig, rig: &Rig, position_rate_hz: f64) -> Result<Self, CaseError> {
        let (dt, id) = (case.dt_s, case.id.as_str());
        let imu = rig
            .imus
            .iter()
            .map(|imu| {
                let field = format!("rig.imus[{}].rate_hz", imu.id);
                decimation(imu.rate_hz.unwrap_or(case.imu_rate_hz), dt, id, &field)
                    .map(|d| d.unwrap_or(u64::MAX))
            })
            .collect::<Result<_, _>>()?;
        let r = &case.record;
        let every = |rate: f64, field: &str| decimation(rate, dt, id, field);
        let motion = every(r.motion_hz, "record.motion_hz")?;
        let co_acceleration = every(r.co_acceleration_hz, "record.co_acceleration_hz")?;
        let wave_elevation = every(r.wave_elevation_hz, "record.wave_elevation_hz")?;
        let pose = every(r.pose_hz, "record.pose_hz")?;
        let measurement = every(r.measurement_hz, "record.measurement_hz")?;
        let dp = every(r.dp_hz, "record.dp_hz")?;
        let truth = every(r.truth_hz, "record.truth_hz")?;
        // The DP reads the position reference at its sensor's rate, whatever is recorded.
        let field = format!("dt_s (the DP reads positions at {position_rate_hz} Hz)");
        let position = decimation(position_rate_hz, dt, id, &field)?
            .ok_or_else(|| field_error(id, &field, "the position reference's rate must be positive"))?;
        // A measurement exists only when the DP reads one: a rate that is not a divisor of the
        // DP's would be recorded at a slower one than asked.
        if measurement.is_some_and(|m| !m.is_multiple_of(position)) {
            return Err(field_error(
                id,
                "record.measurement_hz",
                format!("must divide the rate the DP reads positions at ({position_rate_hz} Hz)"),
            ));
        }
        Ok(Self {
            imu,
            position,
            motion,
            co_acceleration,
            wave_elevation,
            pose,
            measurement,
            dp,
            truth,
        })
    }
}

/// Whether an event every `every` steps falls on step `k`.
fn due(every: Option<u64>, k: u64) -> bool {
    every.is_some_and(|e| k.is_multiple_of(e))
}

/// What a case warns of, in this order: a rig whose IMUs lie in one plane, and sea energy
/// outside the vessel data's frequencies (above or below them).
fn case_warnings(model: &VesselModel, rig: &Rig, coverage: &Coverage) -> Vec<String> {
    let mut warnings = Vec::new();
    if rig.coplanar(1e-3) {
        warnings.push(format!(
            "the rig's {} IMUs lie in one plane (or fewer than 4): the 12-unknown fusion of the thesis (eq. 43–44) \
             cannot separate the accelerations; gyro-aided fusion still can with 3 or more",
            rig.imus.len()
        ));
    }
    if coverage.energy_share > 0.05 {
        let (lo, hi) = model.vessel.frequency_range();
        warnings.push(format!(
            "{:.0} % of the sea's energy lies outside the vessel data's {lo:.2}–{hi:.2} rad/s and excites nothing",
            100.0 * coverage.energy_share
        ));
    }
    warnings
}

/// The DP system's configuration for a case: the default CSAD tuning on the vessel's design
/// model (thesis section 5), its wave filter notched at the sea's peak period `tp` \[s\] when
/// there is one (eq. 94a, 99), the case's gains, and the case's position reference.
fn dp_config(model: &VesselModel, case: &CaseConfig, tp: f64) -> DpConfig {
    let (m3, d3) = model.dp_model();
    let mut config = DpConfig::csad(m3, d3, model.thruster_layout());
    if tp > 0.0 {
        config.observer = config.observer.with_peak_period(tp);
    }
    if let Some(g) = case.dp.gains {
        scale_dp_gains(&mut config, g);
    }
    config.sensor = case.dp.position_sensor(config.sensor.rate_hz);
    config
}

/// A DP tuning off the default: controller gains K₁, K₂ (thesis eq. 64–93) and observer gains
/// K₃, K₄ (eq. 94–99) multiplied; the wave filter's frequencies stay with the sea.
fn scale_dp_gains(config: &mut DpConfig, g: DpGains) {
    let c = &mut config.controller;
    c.k1 = c.k1.map(|k| k * g.controller);
    c.k2 = c.k2.map(|k| k * g.controller);
    let o = &mut config.observer;
    o.k3 = o.k3.map(|k| k * g.observer);
    o.k4 = o.k4.map(|k| k * g.observer);
}

/// The hull's state at t = 0, y = [η, ν, fluid-memory states] (thesis eq. 10): at rest at the
/// set-point η_d = `setpoint` [m, m, rad], displaced by the case's `initial_offset`.
fn initial_state(model: &VesselModel, case: &CaseConfig, setpoint: [f64; 3]) -> Result<Vec<f64>, CaseError> {
    let mut y = vec![0.0; model.hull.n_states()];
    for (i, off) in case.initial_offset.iter().enumerate() {
        if !off.is_finite() {
            return Err(field_error(
                &case.id,
                &format!("initial_offset[{i}]"),
                "must be finite",
            ));
        }
        y[ETA + i] = *off;
    }
    y[ETA] += setpoint[0];
    y[ETA + 1] += setpoint[1];
    y[ETA + 5] += setpoint[2];
    Ok(y)
}

/// The rig's IMUs as simulated: their models (thesis eq. 35), the arrival of their samples
/// and their random streams.
struct Imus {
    models: Vec<ImuModel>,
    /// Timestamp jitter, dropouts and gaps of each IMU that has them.
    timing: Vec<Option<SampleTiming>>,
    /// The earth's rotation in {n} [rad/s], when the case gives a latitude.
    earth: Option<nalgebra::Vector3<f64>>,
    noise_rng: ChaCha8Rng,
    timing_rng: ChaCha8Rng,
}

impl Imus {
    fn new(case: &CaseConfig, rig: &Rig, schedule: &Schedule) -> Self {
        Self {
            models: rig.imus.iter().cloned().map(ImuModel::new).collect(),
            timing: rig
                .imus
                .iter()
                .zip(&schedule.imu)
                .map(|(imu, &steps)| {
                    imu.errors
                        .filter(|e| e.affects_timing())
                        .map(|e| SampleTiming::new(e, steps as f64 * case.dt_s))
                })
                .collect(),
            earth: case
                .earth_rate_latitude_deg
                .map(|lat| crate::simulate::imu::earth_rate_ned(lat.to_radians())),
            noise_rng: stream(case.seed, STREAM_IMU),
            timing_rng: stream(case.seed, STREAM_SENSOR_TIMING),
        }
    }

    /// IMU samples lost to dropouts and gaps, when any IMU has timing errors.
    fn samples_lost(&self) -> Option<u64> {
        let timing = &self.timing;
        timing
            .iter()
            .any(Option::is_some)
            .then(|| timing.iter().flatten().map(|t| t.lost).sum())
    }
}

/// The position reference the DP reads (Qualisys-like): the pose with white noise of the
/// [`PositionSensor`]'s standard deviations, drawn from the case's measurement stream.
struct PositionReference {
    position: Normal<f64>,
    heading: Normal<f64>,
    rng: ChaCha8Rng,
}

impl PositionReference {
    /// A negative (or NaN) standard deviation is read as none.
    fn new(sensor: &PositionSensor, seed: u64) -> Self {
        Self {
            position: Normal::new(0.0, sensor.sigma_position.max(0.0)).expect("finite std"),
            heading: Normal::new(0.0, sensor.sigma_heading.max(0.0)).expect("finite std"),
            rng: stream(seed, STREAM_MEASUREMENT),
        }
    }

    /// y = [N, E, ψ] [m, m, rad] of the pose `eta`. The heading is the hull's, not wrapped
    /// (unlike [`PositionSensor::sample`]): `/dp/measurement` records it as the pose does, and
    /// the DP wraps what it reads.
    fn measure(&mut self, eta: &[f64; 6]) -> [f64; 3] {
        [
            eta[0] + self.position.sample(&mut self.rng),
            eta[1] + self.position.sample(&mut self.rng),
            eta[5] + self.heading.sample(&mut self.rng),
        ]
    }
}

/// Why a run stopped before its end: the case failed, or `emit` refused a message.
enum Halt<E> {
    Case(CaseError),
    Emit(E),
}

/// Where a run's messages go.
type Sink<'a, E> = dyn FnMut(u64, Emitted) -> Result<(), E> + 'a;

/// Hands one message to the sink.
fn send<E>(emit: &mut Sink<'_, E>, t_ns: u64, m: Emitted) -> Result<(), Halt<E>> {
    emit(t_ns, m).map_err(Halt::Emit)
}

/// The state of one run: the hull and its loads, the DP, the sensors, and what the summary
/// reports.
struct CaseRun<'a> {
    model: &'a VesselModel,
    case: &'a CaseConfig,
    sea: Sea,
    kind: SeaKind,
    /// The `/sea_state/truth` label; none is written in calm water.
    label: SeaState,
    calm: bool,
    coverage: Coverage,
    warnings: Vec<String>,
    steps: u64,
    /// Log time of the last step \[ns\].
    end_ns: u64,
    schedule: Schedule,
    /// η_d [m, m, rad].
    setpoint: [f64; 3],
    /// The hull's state [η, ν, fluid-memory states], its integrator and its wave loads.
    y: Vec<f64>,
    rk4: Rk4,
    loads: WaveLoads,
    /// The thrust applied over the present step, 6 DOF [N, N, N, N·m, N·m, N·m].
    tau: [f64; 6],
    dp: Option<DpSystem>,
    last_dp: Option<DpOutput>,
    position: PositionReference,
    imus: Imus,
    /// Largest horizontal distance from the set-point \[m\] and heading error \[deg\] so far.
    max_position_error: f64,
    max_heading_error: f64,
}

impl<'a> CaseRun<'a> {
    /// Everything a case needs before its first step, on the vessel `model` it sails: the rig,
    /// the sea and its loads, the schedule of events, the sensors, the DP and the hull's
    /// initial state. Errors name the case's field at fault.
    fn set_up(model: &'a VesselModel, case: &'a CaseConfig) -> Result<Self, CaseError> {
        let id = case.id.as_str();
        let rig = case.rig.clone().unwrap_or_else(Rig::thesis_table_10);
        rig.validate().map_err(|e| field_error(id, &e.field, e.problem))?;
        model
            .hull
            .check_step(case.dt_s)
            .map_err(|e| CaseError::Hull(e, id.into()))?;
        let (sea, hs, tp, spectrum_label, kind) = build_sea(case)?;
        check_regular_period(model, case)?;
        let loads = WaveLoads::new(model.vessel.clone(), &sea, case.drift);
        let coverage = loads.coverage();
        let warnings = case_warnings(model, &rig, &coverage);
        let steps = (case.duration_s / case.dt_s).round() as u64;
        let end_ns = case.epoch_ns + messages::seconds_to_nanos(steps as f64 * case.dt_s);
        let config = dp_config(model, case, tp);
        let schedule = Schedule::new(case, &rig, config.sensor.rate_hz)?;
        let imus = Imus::new(case, &rig, &schedule);
        let position = PositionReference::new(&config.sensor, case.seed);
        let setpoint = case.dp.setpoint_rad();
        let dp = if case.dp.enabled {
            let dp = DpSystem::new(config, setpoint).map_err(|e| field_error(id, "dp", e.to_string()))?;
            Some(dp)
        } else {
            None
        };
        let y = initial_state(model, case, setpoint)?;
        Ok(Self {
            model,
            case,
            label: sea_state_label(model, case, (hs, tp, kind), spectrum_label, end_ns),
            calm: matches!(case.sea, SeaConfig::Calm {}),
            sea,
            kind,
            coverage,
            warnings,
            steps,
            end_ns,
            schedule,
            setpoint,
            rk4: Rk4::new(y.len()),
            y,
            loads,
            tau: [0.0; 6],
            dp,
            last_dp: None,
            position,
            imus,
            max_position_error: 0.0,
            max_heading_error: 0.0,
        })
    }

    /// Log time of t \[s\] into the record \[ns\].
    fn ns(&self, t: f64) -> u64 {
        self.case.epoch_ns + messages::seconds_to_nanos(t)
    }

    // -----------------------------------------------------------------------------------------
    // The time loop
    // -----------------------------------------------------------------------------------------

    /// The label at t = 0, then every step from t = 0 to the duration.
    fn run<E>(&mut self, emit: &mut Sink<'_, E>) -> Result<(), Halt<E>> {
        if !self.calm {
            send(emit, self.case.epoch_ns, Emitted::Label(self.label.clone()))?;
        }
        for k in 0..=self.steps {
            self.step(k, emit)?;
        }
        Ok(())
    }

    /// Step k, at t = k·dt: the label's repetition, the position measurement, the DP, the
    /// hull's acceleration under the thrust now applied, the IMUs, the truth and DP channels;
    /// then the hull is integrated to t + dt with the thrust held over the step.
    fn step<E>(&mut self, k: u64, emit: &mut Sink<'_, E>) -> Result<(), Halt<E>> {
        let dt = self.case.dt_s;
        let t = k as f64 * dt;
        let t_ns = self.ns(t);
        if k > 0 && !self.calm && due(self.schedule.truth, k) {
            let label = SeaState {
                timestamp: Time::from_nanos(t_ns),
                ..self.label.clone()
            };
            send(emit, t_ns, Emitted::Label(label))?;
        }
        let eta: [f64; 6] = self.y[ETA..ETA + 6].try_into().expect("6");
        let nu: [f64; 6] = self.y[NU..NU + 6].try_into().expect("6");
        // DP: the measurement at its sensor's rate, the controller every step.
        let fresh = self.measure_position(k, t_ns, &eta, emit)?;
        self.step_dp(t, fresh);
        // ν̇ at this instant, from the equations of motion with the thrust now applied.
        let nu_dot = self
            .rk4
            .first_stage(&self.model.hull, &mut self.loads, &self.tau, t, &self.y);
        self.track_errors(&eta);
        if !eta.iter().chain(&nu).all(|v| v.is_finite()) {
            return Err(Halt::Case(field_error(
                &self.case.id,
                "dt_s",
                format!("the motion became non-finite at t = {t:.2} s"),
            )));
        }
        self.sample_imus(k, t, t_ns, [&eta, &nu, &nu_dot], emit)?;
        self.record_truth(k, t, t_ns, [&eta, &nu, &nu_dot], emit)?;
        self.record_dp(k, t_ns, emit)?;
        if k < self.steps {
            self.rk4
                .complete(&self.model.hull, &mut self.loads, &self.tau, t, dt, &mut self.y);
        }
        Ok(())
    }

    /// The position measurement of the pose `eta` when one is due at step k (`/dp/measurement`
    /// when recorded then).
    fn measure_position<E>(
        &mut self,
        k: u64,
        t_ns: u64,
        eta: &[f64; 6],
        emit: &mut Sink<'_, E>,
    ) -> Result<Option<[f64; 3]>, Halt<E>> {
        if !k.is_multiple_of(self.schedule.position) {
            return Ok(None);
        }
        let y = self.position.measure(eta);
        if due(self.schedule.measurement, k) {
            let pose = [y[0], y[1], eta[2], 0.0, 0.0, y[2]];
            send(emit, t_ns, Emitted::Measurement(pose_message(t_ns, "ned", &pose)))?;
        }
        Ok(Some(y))
    }

    /// One step of the DP system at t with the measurement, if fresh: the thrust it produces
    /// over [t, t + dt] becomes the hull's τ (surge, sway, yaw). Without DP, τ stays 0.
    fn step_dp(&mut self, t: f64, fresh: Option<[f64; 3]>) {
        if let Some(dp) = self.dp.as_mut() {
            let o = dp.step(t, self.case.dt_s, fresh);
            self.tau = [o.tau[0], o.tau[1], 0.0, 0.0, 0.0, o.tau[2]];
            self.last_dp = Some(o);
        }
    }

    /// The largest position and heading errors from the set-point so far.
    fn track_errors(&mut self, eta: &[f64; 6]) {
        let sp = self.setpoint;
        let position = ((eta[0] - sp[0]).powi(2) + (eta[1] - sp[1]).powi(2)).sqrt();
        self.max_position_error = self.max_position_error.max(position);
        // |ψ − ψ_d| is the same at −π and π: either convention of the wrap would do.
        let heading = wrap_angle(eta[5] - sp[2]).abs().to_degrees();
        self.max_heading_error = self.max_heading_error.max(heading);
    }

    /// Each IMU due at step k samples the motion (thesis eq. 35); its sample goes out stamped
    /// with its arrival time, unless it is lost to a dropout or a gap.
    fn sample_imus<E>(
        &mut self,
        k: u64,
        t: f64,
        t_ns: u64,
        [eta, nu, nu_dot]: [&[f64; 6]; 3],
        emit: &mut Sink<'_, E>,
    ) -> Result<(), Halt<E>> {
        let steps = &self.schedule.imu;
        if !(self.case.record.imu && steps.iter().any(|&e| k.is_multiple_of(e))) {
            return Ok(());
        }
        let motion = StepMotion::new(eta, nu, nu_dot, self.model.vessel.g);
        let imus = &mut self.imus;
        for (i, imu) in imus.models.iter_mut().enumerate() {
            if !k.is_multiple_of(steps[i]) {
                continue;
            }
            let period = steps[i] as f64 * self.case.dt_s;
            let s = imu.sample_at(&motion, imus.earth.as_ref(), period, &mut imus.noise_rng);
            let stamp_ns = match imus.timing[i].as_mut() {
                None => t_ns,
                Some(tm) => match tm.next(t, &mut imus.timing_rng) {
                    // Within the record: the label's validity covers every stamp.
                    Some(offset) => t_ns
                        .saturating_add_signed((offset * 1e9).round() as i64)
                        .clamp(self.case.epoch_ns, self.end_ns),
                    None => continue,
                },
            };
            send(
                emit,
                t_ns,
                Emitted::Imu(i, imu_message(stamp_ns, &imu.spec.id, &s)),
            )?;
        }
        Ok(())
    }

    /// The truth channels due at step k: motion, co-acceleration, wave elevation at the vessel
    /// and pose.
    fn record_truth<E>(
        &self,
        k: u64,
        t: f64,
        t_ns: u64,
        [eta, nu, nu_dot]: [&[f64; 6]; 3],
        emit: &mut Sink<'_, E>,
    ) -> Result<(), Halt<E>> {
        let ts = Time::from_nanos(t_ns);
        let s = &self.schedule;
        if due(s.motion, k) {
            let m = VesselMotion {
                timestamp: ts,
                eta: *eta,
                nu: *nu,
                nu_dot: *nu_dot,
            };
            send(emit, t_ns, Emitted::Motion(m))?;
        }
        if due(s.co_acceleration, k) {
            send(
                emit,
                t_ns,
                Emitted::CoAcceleration(co_acceleration_message(ts, nu, nu_dot)),
            )?;
        }
        if due(s.wave_elevation, k) {
            let m = WaveElevation {
                timestamp: ts,
                elevation: self.sea.elevation(t, eta[0], eta[1]),
                north: Some(eta[0]),
                east: Some(eta[1]),
            };
            send(emit, t_ns, Emitted::WaveElevation(m))?;
        }
        if due(s.pose, k) {
            send(emit, t_ns, Emitted::Pose(pose_message(t_ns, "ned", eta)))?;
        }
        Ok(())
    }

    /// The DP's channels due at step k, from its output of this step.
    fn record_dp<E>(&self, k: u64, t_ns: u64, emit: &mut Sink<'_, E>) -> Result<(), Halt<E>> {
        if let Some(o) = self.last_dp.as_ref().filter(|_| due(self.schedule.dp, k)) {
            for m in dp_messages(Time::from_nanos(t_ns), o) {
                send(emit, t_ns, m)?;
            }
        }
        Ok(())
    }

    /// What the run reports; `perturbed`: the vessel sailed, when it is not the data's.
    fn summary(self, perturbed: Option<&VesselModel>) -> CaseSummary {
        let case = self.case;
        CaseSummary {
            id: case.id.clone(),
            seed: case.seed,
            hs: self.label.hs,
            tp: self.label.tp,
            direction_deg: self.label.direction_deg,
            sector: self.label.sector,
            kind: self.kind,
            steps: self.steps,
            coverage: self.coverage,
            max_position_error_m: self.max_position_error,
            max_heading_error_deg: self.max_heading_error,
            samples_lost: self.imus.samples_lost(),
            warnings: self.warnings,
            vessel: perturbed.map(|m| VesselSummary {
                interpolation: case.interpolation,
                natural_periods_s: m.natural_periods(),
                roll_damping_linear: m.roll.linear,
                roll_damping_quadratic: m.roll.quadratic,
            }),
        }
    }
}

/// Runs one case on a prepared vessel and hands each message to `emit` in time order.
///
/// `Err` when the case cannot be run (the field at fault named); `Ok(Err)` with `emit`'s own
/// error when it refused a message, which ends the run.
pub fn run_case<E>(
    model: &VesselModel,
    case: &CaseConfig,
    mut emit: impl FnMut(u64, Emitted) -> Result<(), E>,
) -> Result<Result<CaseSummary, E>, CaseError> {
    check_case(case)?;
    let perturbed = case_vessel(model, case)?;
    let mut run = CaseRun::set_up(perturbed.as_ref().unwrap_or(model), case)?;
    match run.run(&mut emit) {
        Ok(()) => Ok(Ok(run.summary(perturbed.as_ref()))),
        Err(Halt::Emit(e)) => Ok(Err(e)),
        Err(Halt::Case(e)) => Err(e),
    }
}

// ---------------------------------------------------------------------------------------------
// The messages emitted
// ---------------------------------------------------------------------------------------------

/// The `/sea_state/truth` label of the case's sea (its Hs \[m\], Tp \[s\] and kind), valid over
/// the whole record, up to `end_ns`.
fn sea_state_label(
    model: &VesselModel,
    case: &CaseConfig,
    (hs, tp, kind): (f64, f64, SeaKind),
    spectrum: SpectrumLabel,
    end_ns: u64,
) -> SeaState {
    SeaState {
        timestamp: Time::from_nanos(case.epoch_ns),
        hs,
        tp,
        direction_deg: case.sea.direction_deg().rem_euclid(360.0),
        sector: messages::sector_of(case.sea.direction_deg()),
        kind,
        spectrum,
        sea_state: match kind {
            // Table 3's classes, Froude-scaled to this vessel (1 for CSAD).
            SeaKind::Irregular => case
                .sea_state
                .or_else(|| thesis_sea_state(hs / froude_scale(model.vessel.lpp))),
            SeaKind::Regular => None,
        },
        seed: match kind {
            SeaKind::Irregular => Some(case.seed),
            SeaKind::Regular => None,
        },
        source: LabelSource::Simulation,
        valid_from: Time::from_nanos(case.epoch_ns),
        valid_to: Time::from_nanos(end_ns),
    }
}

/// `/imu/<id>`: one sample of the IMU `frame_id`, stamped `stamp_ns`.
fn imu_message(stamp_ns: u64, frame_id: &str, s: &ImuSample) -> Imu {
    let v = |x: &nalgebra::Vector3<f64>| x.as_slice().try_into().map(Vector3::from_arr).expect("3");
    Imu {
        timestamp: Time::from_nanos(stamp_ns),
        frame_id: frame_id.into(),
        angular_velocity: v(&s.angular_velocity),
        linear_acceleration: v(&s.specific_force),
    }
}

/// `/truth/co_acceleration`: the acceleration of the body origin in {b}, a = v̇ + ω×v (thesis
/// eq. 32, gravity not in it), and the angular acceleration and velocity.
fn co_acceleration_message(ts: Time, nu: &[f64; 6], nu_dot: &[f64; 6]) -> BodyAcceleration {
    let a = co_acceleration(nu, nu_dot);
    BodyAcceleration {
        timestamp: ts,
        frame_id: "body".into(),
        linear: Vector3::new(a.x, a.y, a.z),
        angular: Vector3::new(nu_dot[3], nu_dot[4], nu_dot[5]),
        angular_velocity: Some(Vector3::new(nu[3], nu[4], nu[5])),
        method: "truth".into(),
    }
}

/// `/dp/guidance`, `/dp/observer` and `/dp/thrust` of one DP output.
fn dp_messages(ts: Time, o: &DpOutput) -> [Emitted; 3] {
    [
        Emitted::Guidance(DpGuidance {
            timestamp: ts,
            eta_d: o.eta_d,
            eta_d_dot: o.eta_d_dot,
            eta_d_ddot: o.eta_d_ddot,
        }),
        Emitted::Observer(DpObserver {
            timestamp: ts,
            eta_hat: o.eta_hat,
            nu_hat: o.nu_hat,
            bias_hat: o.bias_hat,
        }),
        Emitted::Thrust(DpThrust {
            timestamp: ts,
            tau_commanded: o.tau_commanded,
            tau_actual: o.tau,
            thrust_commanded: o.thrust_commanded.clone(),
            thrust_actual: o.thrust_actual.clone(),
        }),
    ]
}

/// A pose η = [N, E, D, φ, θ, ψ] [m, rad] in `frame` as a position and a zyx quaternion.
fn pose_message(t_ns: u64, frame: &str, eta: &[f64; 6]) -> PoseInFrame {
    PoseInFrame {
        timestamp: Time::from_nanos(t_ns),
        frame_id: frame.into(),
        pose: Pose {
            position: Vector3::new(eta[0], eta[1], eta[2]),
            orientation: Quaternion::from_euler_zyx(eta[3], eta[4], eta[5]),
        },
    }
}

/// The arrival of one IMU's samples: timestamp jitter, dropped samples and short gaps (a
/// Poisson process of gaps; each gap, the time between the samples either side of it, uniform
/// between two sample periods and the longest).
#[derive(Debug, Clone)]
struct SampleTiming {
    errors: crate::simulate::imu::SensorErrors,
    period: f64,
    /// The current gap ends at this time \[s\].
    gap_until: f64,
    lost: u64,
    /// Whether the first sample has been taken.
    started: bool,
}

impl SampleTiming {
    fn new(errors: crate::simulate::imu::SensorErrors, period: f64) -> Self {
        Self {
            errors,
            period,
            gap_until: f64::NEG_INFINITY,
            lost: 0,
            started: false,
        }
    }

    /// The timestamp error \[s\] of the sample taken at `t`, or None when it is lost. Draws the
    /// same numbers for every sample, lost or not, so one error's setting never moves another's.
    /// The first sample arrives on time: it starts the record, which the label's validity and
    /// every later stage's windows start from.
    fn next<R: rand::Rng>(&mut self, t: f64, rng: &mut R) -> Option<f64> {
        let e = &self.errors;
        let jitter: f64 = rng.sample(rand_distr::StandardNormal);
        let (drop, gap_start, gap_len): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
        if !self.started {
            self.started = true;
            return Some(0.0);
        }
        let limit = 0.4 * self.period;
        let offset = (e.timestamp_jitter_s * jitter).clamp(-limit, limit);
        if t >= self.gap_until && gap_start < e.gaps_per_minute / 60.0 * self.period {
            // Samples lost over (gap − one period), at least one.
            let longest = e.max_gap_s.max(2.0 * self.period);
            let gap = 2.0 * self.period + gap_len * (longest - 2.0 * self.period);
            // The sample before this one arrived; the next to arrive is one gap after it (half a
            // period of margin for rounding).
            self.gap_until = t - self.period + gap - 0.5 * self.period;
        }
        if t < self.gap_until || drop < e.dropout {
            self.lost += 1;
            return None;
        }
        Some(offset)
    }
}
