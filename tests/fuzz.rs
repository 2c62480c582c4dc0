//! Fuzzing every reader with mutations of real and generated inputs (docs/fuzzing.md).
//!
//! Each reader gets seeds (the lab's files in `fixtures/lab/`, the rig and run sheet in
//! `fixtures/fuzz/`, the campaigns in `campaigns/`, the test vessel's Capytaine and WAMIT files
//! in `fixtures/vessels/`, and files the library's own writers make)
//! and a mutator for its kind of input (text, TDMS, JSON, MCAP). Every mutated input goes
//! through the reader in-process, as the command line would use it, inside
//! `seastate::batch::isolated` on a thread of its own, and must
//!
//! * read, or fail with an error of one line naming the file (JSON readers: one line);
//! * not panic, not take longer than the time limit, and not allocate more than
//!   [`ALLOCATION_BOUND`] at once or in all at any moment.
//!
//! A plain `cargo test` runs a few hundred inputs from a fixed seed; the environment sets more:
//!
//! * `SEASTATE_FUZZ_INPUTS`: inputs over all in-process readers (default 400);
//! * `SEASTATE_FUZZ_CLI_INPUTS`: runs of `seastate convert` (default: inputs / 250, at least 6);
//! * `SEASTATE_FUZZ_SEED`: the seed (decimal or 0x-hex);
//! * `SEASTATE_FUZZ_ONLY=reader:k`: only iteration k of that reader (others are skipped);
//! * `SEASTATE_FUZZ_SAVE=dir`: writes failing inputs (and the `ONLY` one) into `dir`;
//! * `SEASTATE_FUZZ_TIMEOUT_S`: the time limit per input (5 s, 30 s in the debug profile).

use crate::common;
use crate::common::alloc::measured_as;
use crate::tdms_writer;

use std::path::{Path, PathBuf};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use common::mutate::{interesting_integer, mutate_binary, mutate_json, mutate_text, Rng};
use common::Example;
use seastate::convert::export::{csv_text, qtm_text, raw_imu_columns, tdms_bytes, veristand_text, BasinPose};
use seastate::convert::lab::{
    imu_streams, median_rate, poses_from_columns, qualisys_messages, tdms_table, ImuStream,
};
use seastate::convert::output::detect_format;
use seastate::convert::qtm::{parse_qtm_6d, rotation_from_angles_deg, Qtm6d};
use seastate::convert::rig::{csad_rig, CsvLayout, PoseColumns, RigFile, ScaledColumn, TdmsLayout};
use seastate::convert::runsheet::parse_run_sheet;
use seastate::convert::table::{decode_text, parse_table, Table, TableOptions};
use seastate::convert::tdms::parse_tdms;
use seastate::convert::veristand::parse_veristand;
use seastate::simulate::campaign::{preset_case, CampaignSpec, PRESETS};
use seastate::simulate::case::CaseConfig;
use tdms_writer::{self as w, Endian, Index, Object, Segment, Value};

// ---------------------------------------------------------------------------------------------
// Allocation accounting (the test binary's allocator, tests/common/alloc.rs)

/// Most a reader may allocate for one input, at once or in all at any moment.
const ALLOCATION_BOUND: usize = 64 << 20;

// ---------------------------------------------------------------------------------------------
// Running one input

/// What a reader made of an input that it read.
#[derive(Debug, Default)]
struct Parsed {
    /// Rows, values, messages or cases read.
    items: u64,
    /// Errors of parts of the input (a run sheet's rows): each must name the file as well.
    errors: Vec<String>,
    /// Warnings: each must be one line.
    warnings: Vec<String>,
    /// Messages the recording could not hold (a pose that is not finite, an IMU sample beyond
    /// single precision): each is a failure.
    unfit: Vec<String>,
    /// Contract failures the reader's own check found (an error naming none of several
    /// files): each is a failure.
    broken: Vec<String>,
}

/// Notes in `p` every pose that is not finite.
fn check_poses(poses: &[seastate::messages::PoseInFrame], p: &mut Parsed) {
    for m in poses {
        let (a, q) = (&m.pose.position, &m.pose.orientation);
        if ![a.x, a.y, a.z, q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite()) {
            p.unfit.push(format!(
                "pose at {} ns is not finite: {:?}",
                m.timestamp.nanos(),
                m.pose
            ));
        }
    }
}

type Read = Arc<dyn Fn(&[u8]) -> Result<Parsed, String> + Send + Sync>;
type Mutate = fn(&[u8], &mut Rng) -> (Vec<u8>, String);

/// An input to mutate, with the reader that reads it.
struct Seed {
    name: String,
    bytes: Vec<u8>,
    /// What every error must start with (the file); `None` for the JSON readers, whose
    /// errors the command line prefixes with the file.
    path: Option<PathBuf>,
    read: Read,
    mutate: Mutate,
}

/// What one input cost.
struct Usage {
    largest: usize,
    peak: isize,
    elapsed: Duration,
}

/// How a guarded run ended.
enum Run {
    Done(Result<Parsed, String>, Usage),
    Panicked(String),
    Hung,
}

/// Runs `read(input)` on a thread of its own inside `isolated`, waiting at most `limit`.
fn guarded(read: Read, input: Vec<u8>, context: String, limit: Duration) -> Run {
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::Builder::new()
        .name("fuzz-input".into())
        .spawn(move || {
            let start = Instant::now();
            let (r, alloc) = measured_as(context, || seastate::batch::isolated(|| read(&input)));
            let usage = Usage {
                largest: alloc.largest,
                peak: alloc.peak,
                elapsed: start.elapsed(),
            };
            let _ = tx.send((r, usage));
        })
        .expect("a thread starts");
    match rx.recv_timeout(limit) {
        Ok((r, usage)) => {
            let _ = handle.join();
            match r {
                Ok(r) => Run::Done(r, usage),
                Err(panic) => Run::Panicked(panic),
            }
        }
        // The thread is left running: nothing can stop it.
        Err(mpsc::RecvTimeoutError::Timeout) => Run::Hung,
        Err(mpsc::RecvTimeoutError::Disconnected) => Run::Panicked("the thread died".into()),
    }
}

/// Settings from the environment.
struct Config {
    inputs: usize,
    cli_inputs: usize,
    seed: u64,
    only: Option<(String, Option<u64>)>,
    save: Option<PathBuf>,
    limit: Duration,
    verbose: bool,
}

fn env_number(name: &str) -> Option<u64> {
    let v = std::env::var(name).ok()?;
    let v = v.trim().replace('_', "");
    let n = match v.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => v.parse(),
    };
    Some(n.unwrap_or_else(|_| panic!("{name}={v:?} is not a number")))
}

impl Config {
    fn get() -> Config {
        let inputs = env_number("SEASTATE_FUZZ_INPUTS").unwrap_or(400) as usize;
        let only = std::env::var("SEASTATE_FUZZ_ONLY")
            .ok()
            .map(|s| match s.split_once(':') {
                Some((r, k)) => (
                    r.to_string(),
                    Some(k.parse().expect("SEASTATE_FUZZ_ONLY=reader:iteration")),
                ),
                None => (s, None),
            });
        let default_limit = if cfg!(debug_assertions) { 30 } else { 5 };
        Config {
            inputs,
            cli_inputs: env_number("SEASTATE_FUZZ_CLI_INPUTS").map_or((inputs / 250).max(6), |n| n as usize),
            seed: env_number("SEASTATE_FUZZ_SEED").unwrap_or(0x5EA5_7A7E_F022_0001),
            only,
            save: std::env::var_os("SEASTATE_FUZZ_SAVE").map(PathBuf::from),
            limit: Duration::from_secs(env_number("SEASTATE_FUZZ_TIMEOUT_S").unwrap_or(default_limit)),
            verbose: std::env::var_os("SEASTATE_FUZZ_VERBOSE").is_some(),
        }
    }

    /// The iterations of `reader` to run: its share of the inputs, or the `ONLY` one; none when
    /// `ONLY` names another reader.
    fn iterations(&self, reader: &str, share: usize) -> Vec<u64> {
        match &self.only {
            Some((r, _)) if r != reader => Vec::new(),
            Some((_, Some(k))) => vec![*k],
            _ => (0..share as u64).collect(),
        }
    }
}

/// Weight of each in-process reader in the inputs (the text and binary lab formats get more).
const READERS: [(&str, usize); 13] = [
    ("qtm", 2),
    ("veristand", 2),
    ("csv", 2),
    ("tdms", 2),
    ("rig", 1),
    ("runsheet", 1),
    ("case", 1),
    ("campaign", 1),
    ("mcap", 1),
    ("capytaine", 2),
    ("wamit", 1),
    ("particulars", 1),
    ("windows", 1),
];

fn share(reader: &str, inputs: usize) -> usize {
    let total: usize = READERS.iter().map(|r| r.1).sum();
    let weight = READERS.iter().find(|r| r.0 == reader).expect("a known reader").1;
    (inputs * weight).div_ceil(total).max(1)
}

fn mib(bytes: usize) -> String {
    format!("{:.1} MiB", bytes as f64 / f64::from(1 << 20))
}

/// Checks what a reader said about an input; the problem, if any.
fn contract(seed: &Seed, r: &Result<Parsed, String>) -> Option<String> {
    let named = |line: &str| match &seed.path {
        Some(p) if !line.starts_with(&p.display().to_string()) => {
            Some(format!("the error does not start with {}: {line}", p.display()))
        }
        _ => None,
    };
    let one_line = |line: &str| {
        line.contains('\n')
            .then(|| format!("a message of several lines: {line:?}"))
    };
    match r {
        Err(e) => one_line(e).or_else(|| named(e)),
        Ok(p) => p
            .errors
            .iter()
            .find_map(|e| one_line(e).or_else(|| named(e)))
            .or_else(|| p.warnings.iter().find_map(|w| one_line(w)))
            .or_else(|| {
                p.unfit
                    .first()
                    .map(|u| format!("a message the recording cannot hold: {u}"))
            })
            .or_else(|| p.broken.first().cloned()),
    }
}

fn shorten(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        format!("{}…", s.chars().take(n).collect::<String>())
    }
}

/// Reads every seed as it is (each must read), then `share` mutated inputs; prints the tally
/// and fails with every input that broke the contract.
fn fuzz(reader: &str, seeds: Vec<Seed>) {
    let cfg = Config::get();
    let iterations = cfg.iterations(reader, share(reader, cfg.inputs));
    if iterations.is_empty() {
        eprintln!("fuzz {reader}: skipped (SEASTATE_FUZZ_ONLY)");
        return;
    }
    for s in &seeds {
        match (s.read)(&s.bytes) {
            Ok(p) => assert!(contract(s, &Ok(p)).is_none(), "{reader} seed {}", s.name),
            Err(e) => panic!("{reader} seed {} does not read: {e}", s.name),
        }
    }
    let started = Instant::now();
    let (mut parsed, mut errors, mut panics, mut hangs) = (0u64, 0u64, 0u64, 0u64);
    let (mut largest, mut peak, mut slowest) = (0usize, 0isize, (Duration::ZERO, 0u64));
    let mut failures: Vec<String> = Vec::new();
    for &k in &iterations {
        let mut rng = Rng::for_iteration(cfg.seed, reader, k);
        let seed = &seeds[rng.below(seeds.len())];
        let (bytes, what) = (seed.mutate)(&seed.bytes, &mut rng);
        let context = format!(
            "{reader} iteration {k} of seed {:#x} ({}, {} bytes: {})",
            cfg.seed,
            seed.name,
            bytes.len(),
            shorten(&what, 300)
        );
        let save = |why: &str| {
            if let Some(dir) = &cfg.save {
                std::fs::create_dir_all(dir).unwrap();
                let ext = Path::new(&seed.name)
                    .extension()
                    .and_then(|e| e.to_str())
                    .unwrap_or("bin");
                let file = dir.join(format!("{reader}-{:x}-{k}.{ext}", cfg.seed));
                std::fs::write(&file, &bytes).unwrap();
                eprintln!("fuzz {reader}: iteration {k} ({why}) saved as {}", file.display());
            }
        };
        if cfg.only.is_some() {
            save("asked for");
        }
        let mut fail = |problem: String| {
            failures.push(format!("{context}: {problem}"));
            save(&problem);
        };
        match guarded(seed.read.clone(), bytes.clone(), context.clone(), cfg.limit) {
            Run::Done(r, usage) => {
                if cfg.verbose {
                    let said = match &r {
                        Ok(p) => format!(
                            "read {} items, {} warnings, {} errors",
                            p.items,
                            p.warnings.len(),
                            p.errors.len()
                        ),
                        Err(e) => format!("error: {}", shorten(e, 200)),
                    };
                    eprintln!("{context}: {said}");
                }
                largest = largest.max(usage.largest);
                peak = peak.max(usage.peak);
                if usage.elapsed > slowest.0 {
                    slowest = (usage.elapsed, k);
                }
                if let Some(problem) = contract(seed, &r) {
                    fail(problem);
                }
                if usage.largest > ALLOCATION_BOUND || usage.peak > ALLOCATION_BOUND as isize {
                    fail(format!(
                        "allocated {} at once, held {} at most",
                        mib(usage.largest),
                        mib(usage.peak.max(0) as usize)
                    ));
                }
                match r {
                    Ok(_) => parsed += 1,
                    Err(_) => errors += 1,
                }
            }
            Run::Panicked(p) => {
                panics += 1;
                fail(format!("panicked: {p}"));
            }
            Run::Hung => {
                hangs += 1;
                fail(format!("no answer within {:?}", cfg.limit));
                // Its thread still runs: stop here rather than pile up more.
                break;
            }
        }
    }
    eprintln!(
        "fuzz {reader}: {} inputs, {parsed} parsed, {errors} clean errors, {panics} panics, {hangs} hangs; \
         largest allocation {}, most held {}, slowest {} ms (iteration {}); {:.1} s",
        parsed + errors + panics + hangs,
        mib(largest),
        mib(peak.max(0) as usize),
        slowest.0.as_millis(),
        slowest.1,
        started.elapsed().as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{} of {} inputs broke the contract:\n{}",
        failures.len(),
        iterations.len(),
        failures.iter().take(20).cloned().collect::<Vec<_>>().join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Seeds

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn fixture(rel: &str) -> PathBuf {
    repo().join("fixtures").join(rel)
}

fn read_fixture(rel: &str) -> Vec<u8> {
    std::fs::read(fixture(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn rig_fixture(rel: &str) -> RigFile {
    serde_json::from_slice(&read_fixture(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The path the in-memory readers name in their errors.
fn named(name: &str) -> PathBuf {
    PathBuf::from("fuzz").join(name)
}

/// Four IMUs of the CSAD rig, `n` samples at 100 Hz from 2020-09-13.
fn generated_imus(rig: &RigFile, n: usize) -> Vec<ImuStream> {
    rig.imus
        .iter()
        .enumerate()
        .map(|(i, imu)| {
            let t_ns: Vec<i64> = (0..n as i64)
                .map(|k| 1_600_000_000_000_000_000 + k * 10_000_000)
                .collect();
            let f = |k: usize, a: usize| ((k as f64 * 0.07 + (i * 3 + a) as f64).sin()) * 0.3;
            ImuStream {
                id: imu.id.clone(),
                t_ns,
                gyro: (0..n).map(|k| [f(k, 0), f(k, 1), f(k, 2)]).collect(),
                accel: (0..n).map(|k| [f(k, 3), f(k, 4), f(k, 5) - 9.80665]).collect(),
            }
        })
        .collect()
}

fn csv_rig() -> RigFile {
    RigFile {
        csv: Some(CsvLayout {
            delimiter: "comma".into(),
            decimal: "point".into(),
            comment: None,
            header_line: 0,
            time_column: "time_ns".into(),
            time_unit: "ns".into(),
            epoch: "unix".into(),
        }),
        ..csad_rig()
    }
}

/// The CSAD rig with the CSV layout of `fixtures/fuzz/lab-rig.json`.
fn semicolon_rig() -> RigFile {
    RigFile {
        csv: rig_fixture("fuzz/lab-rig.json").csv,
        ..csad_rig()
    }
}

/// The generated IMU columns as the lab's spreadsheet exports them: a preamble line, then `;`
/// between fields, decimal commas, seconds since 1904, comment lines among the rows.
fn semicolon_csv(rig: &RigFile, n: usize) -> Vec<u8> {
    let raw = raw_imu_columns(rig, &generated_imus(rig, n)).unwrap();
    let mut out = format!("exported by the basin PC\nt_s;{}\n", raw.names.join(";"));
    for (k, t) in raw.t_ns.iter().enumerate() {
        let s = t.div_euclid(1_000_000_000) + 2_082_844_800;
        out.push_str(&format!("{s},{:09}", t.rem_euclid(1_000_000_000)));
        for c in &raw.values {
            out.push_str(&format!(";{}", c[k]).replace('.', ","));
        }
        out.push('\n');
        if k % 17 == 5 {
            out.push_str("# operator note\n");
        }
    }
    out.into_bytes()
}

/// The IMUs and pose of `rig` from `table`, as `convert` takes them.
fn lab_stage(table: &Table, rig: &RigFile, path: &Path, p: &mut Parsed) -> Result<(), String> {
    p.items += table.rows() as u64;
    p.warnings.extend(table.warnings.iter().cloned());
    if !rig.imus.is_empty() {
        let (streams, w) = imu_streams(table, rig, path).map_err(|e| e.to_string())?;
        p.warnings.extend(w);
        for s in &streams {
            let _ = median_rate(&s.t_ns);
            p.items += s.t_ns.len() as u64;
            for (k, v) in s.accel.iter().chain(&s.gyro).enumerate() {
                if !v.iter().all(|x| (*x as f32).is_finite()) {
                    p.unfit
                        .push(format!("/imu/{} sample {k} beyond single precision: {v:?}", s.id));
                }
            }
        }
    }
    if let Some(cols) = &rig.pose_columns {
        let (poses, _) = poses_from_columns(table, cols, path).map_err(|e| e.to_string())?;
        p.items += poses.len() as u64;
        check_poses(&poses, p);
    }
    Ok(())
}

fn table_seed(name: &str, bytes: Vec<u8>, rig: RigFile, veristand: bool) -> Seed {
    let path = named(name);
    let options = match &rig.csv {
        Some(c) => c.options().unwrap(),
        None => TableOptions::default(),
    };
    let p = path.clone();
    Seed {
        name: name.into(),
        bytes,
        path: Some(path),
        read: Arc::new(move |b: &[u8]| {
            let _ = detect_format(&p, b);
            let text = decode_text(b);
            let table = if veristand {
                parse_veristand(&text, &p)
            } else {
                parse_table(&text, &p, &options)
            }
            .map_err(|e| e.to_string())?;
            let mut out = Parsed::default();
            lab_stage(&table, &rig, &p, &mut out)?;
            Ok(out)
        }),
        mutate: mutate_text,
    }
}

fn veristand_seeds() -> Vec<Seed> {
    let csad = csad_rig();
    let raw = raw_imu_columns(&csad, &generated_imus(&csad, 60)).unwrap();
    vec![
        table_seed(
            "csad-dp-log-2017-07-20-excerpt.txt",
            read_fixture("lab/veristand/csad-dp-log-2017-07-20-excerpt.txt"),
            rig_fixture("fuzz/dp-log-rig.json"),
            true,
        ),
        table_seed(
            "generated-imu-log.txt",
            veristand_text(&raw).into_bytes(),
            csad,
            true,
        ),
    ]
}

fn csv_seeds() -> Vec<Seed> {
    let rig = csv_rig();
    let raw = raw_imu_columns(&rig, &generated_imus(&rig, 60)).unwrap();
    let semicolon = semicolon_rig();
    let mut tab = rig_fixture("fuzz/dp-log-rig.json");
    tab.csv = Some(CsvLayout {
        delimiter: "tab".into(),
        decimal: "comma".into(),
        comment: None,
        header_line: 0,
        time_column: "Absolute Time".into(),
        time_unit: "s".into(),
        epoch: "labview".into(),
    });
    vec![
        table_seed("generated-imu-log.csv", csv_text(&raw).into_bytes(), rig, false),
        table_seed(
            "generated-semicolon-log.csv",
            semicolon_csv(&semicolon, 60),
            semicolon,
            false,
        ),
        table_seed(
            "csad-dp-log-as-tab-csv.txt",
            read_fixture("lab/veristand/csad-dp-log-2017-07-20-excerpt.txt"),
            tab,
            false,
        ),
    ]
}

/// The QTM export `qtm_text` writes for 40 poses of a slowly turning, heaving vessel.
fn generated_qtm(rig: &RigFile) -> Vec<u8> {
    let setup = rig.qualisys.as_ref().unwrap();
    let poses: Vec<BasinPose> = (0..40)
        .map(|k| {
            let s = k as f64 * 0.1;
            BasinPose {
                t_ns: 1_579_711_637_000_000_000 + k * 20_000_000,
                position_m: nalgebra::Vector3::new(1.0 + 0.01 * s, -0.2, 0.02 * s.sin()),
                r: rotation_from_angles_deg([2.0 * s.sin(), -s.cos(), 10.0 + s]),
            }
        })
        .collect();
    qtm_text(setup, &poses, 50.0).into_bytes()
}

/// The start of the capture as `convert` places it by the TIME_STAMP, or 0.
fn capture_start(q: &Qtm6d, utc_offset_h: f64) -> i64 {
    q.time_stamp
        .as_ref()
        .and_then(|t| t.local.unix_ns((utc_offset_h * 3600.0).round() as i32))
        .unwrap_or(0)
}

fn qtm_seed(name: &str, bytes: Vec<u8>, rig: RigFile) -> Seed {
    let path = named(name);
    let p = path.clone();
    Seed {
        name: name.into(),
        bytes,
        path: Some(path),
        read: Arc::new(move |b: &[u8]| {
            let q = parse_qtm_6d(&decode_text(b), &p).map_err(|e| e.to_string())?;
            let setup = rig.qualisys.as_ref().unwrap();
            let out = qualisys_messages(&q, setup, capture_start(&q, setup.utc_offset_h), &p)
                .map_err(|e| e.to_string())?;
            let mut parsed = Parsed {
                items: (out.raw.len() + out.poses.len()) as u64,
                warnings: q.warnings,
                ..Parsed::default()
            };
            check_poses(&out.poses, &mut parsed);
            Ok(parsed)
        }),
        mutate: mutate_text,
    }
}

fn qtm_seeds() -> Vec<Seed> {
    let lab = rig_fixture("fuzz/lab-rig.json");
    vec![
        qtm_seed(
            "psv-basin-run_6D-excerpt.tsv",
            read_fixture("lab/qtm/psv-basin-run_6D-excerpt.tsv"),
            rig_fixture("fuzz/qtm-rig.json"),
        ),
        qtm_seed("generated_6D.tsv", generated_qtm(&lab), lab),
    ]
}

// TDMS

/// Offsets of the integer fields of a TDMS file as far as they can be followed: each lead-in's
/// ToC mask, version and offsets, and each segment's object count, lengths, raw data indexes,
/// property counts and types. (offset, width in bytes, big-endian, what.)
fn tdms_fields(b: &[u8]) -> Vec<(usize, usize, bool, &'static str)> {
    let get = |at: usize, width: usize, big: bool| -> Option<u64> {
        let s = b.get(at..at.checked_add(width)?)?;
        let mut raw = [0u8; 8];
        raw[..width].copy_from_slice(s);
        if big {
            raw[..width].reverse();
        }
        Some(u64::from_le_bytes(raw))
    };
    let mut out = Vec::new();
    let mut pos = 0usize;
    while b.get(pos..pos + 4) == Some(b"TDSm".as_slice()) && pos + 28 <= b.len() {
        let toc = get(pos + 4, 4, false).unwrap() as u32;
        let big = toc & (1 << 6) != 0;
        let lead_big = big && matches!(get(pos + 8, 4, true), Some(4712 | 4713));
        out.push((pos + 4, 4, false, "ToC mask"));
        out.push((pos + 8, 4, lead_big, "version"));
        out.push((pos + 12, 8, lead_big, "next-segment offset"));
        out.push((pos + 20, 8, lead_big, "raw-data offset"));
        let next = get(pos + 12, 8, lead_big).unwrap();
        let raw = get(pos + 20, 8, lead_big).unwrap();
        if toc & (1 << 1) != 0 {
            let end = (pos + 28).saturating_add(raw as usize).min(b.len());
            tdms_metadata_fields(&get, pos + 28, end, big, &mut out);
        }
        match usize::try_from(next).ok().and_then(|n| (pos + 28).checked_add(n)) {
            Some(p) if next != u64::MAX => pos = p,
            _ => break,
        }
    }
    out
}

fn tdms_metadata_fields(
    get: &dyn Fn(usize, usize, bool) -> Option<u64>,
    start: usize,
    end: usize,
    big: bool,
    out: &mut Vec<(usize, usize, bool, &'static str)>,
) -> Option<()> {
    let mut p = start;
    // A field's value (names: their bytes are not read, 0).
    let mut field = |at: usize, width: usize, what: &'static str| -> Option<u64> {
        if at.checked_add(width)? > end {
            return None;
        }
        out.push((at, width, big, what));
        if what == NAME {
            Some(0)
        } else {
            get(at, width, big)
        }
    };
    let count = field(p, 4, "object count")?;
    p += 4;
    for _ in 0..count.min(1000) {
        let len = field(p, 4, "object path length")? as usize;
        if len > 0 {
            let _ = field(p + 4, len, NAME);
        }
        p = p.checked_add(4 + len)?;
        let index_at = p;
        let index = field(p, 4, "raw data index length")?;
        p += 4;
        if index != 0 && index != 0xFFFF_FFFF {
            let ty = field(p, 4, "raw data type")?;
            field(p + 4, 4, "array dimension")?;
            field(p + 8, 8, "number of values")?;
            if ty == 0x20 {
                field(p + 16, 8, "total size of string data")?;
            }
            p = index_at.checked_add(index as usize)?;
        }
        let props = field(p, 4, "property count")?;
        p += 4;
        for _ in 0..props.min(1000) {
            let len = field(p, 4, "property name length")? as usize;
            if len > 0 {
                let _ = field(p + 4, len, NAME);
            }
            p = p.checked_add(4 + len)?;
            let ty = field(p, 4, "property type")?;
            p += 4;
            match ty {
                0x0A => {
                    field(p, 8, FLOAT_VALUE)?;
                }
                0x44 => {
                    field(p, 8, "timestamp property fractions")?;
                    field(p + 8, 8, "timestamp property seconds")?;
                }
                _ => {}
            }
            let size = match ty {
                0x20 => 4 + field(p, 4, "property string length")? as usize,
                0x01 | 0x05 | 0x21 => 1,
                0x02 | 0x06 => 2,
                0x03 | 0x07 | 0x09 | 0x19 => 4,
                0x04 | 0x08 | 0x0A | 0x1A => 8,
                0x44 => 16,
                _ => return None,
            };
            p = p.checked_add(size)?;
        }
    }
    Some(())
}

/// The name of an f64 property value among the fields.
const FLOAT_VALUE: &str = "f64 property value";

/// An object path or property name among the fields (its width is the name's length).
const NAME: &str = "name";

/// Values worth writing into an f64 field (a waveform increment, say).
const FLOATS: [f64; 14] = [
    1e300,
    1e100,
    -1e30,
    -1e300,
    f64::MAX,
    f64::MIN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
    0.0,
    -0.0,
    1e-300,
    5e-324,
    9.3e9,
];

/// Half the time a structure-aware mutation (huge or odd values in the lead-in, segment and raw
/// data index fields, perhaps cut short), else a generic binary one.
fn mutate_tdms(input: &[u8], rng: &mut Rng) -> (Vec<u8>, String) {
    let fields = tdms_fields(input);
    if fields.is_empty() || rng.one_in(2) {
        return mutate_binary(input, rng);
    }
    let mut out = input.to_vec();
    let mut what = Vec::new();
    for _ in 0..1 + usize::from(rng.one_in(3)) {
        let (at, width, big, name) = *rng.pick(&fields);
        if name == NAME {
            let i = at + rng.below(width);
            let b = *rng.pick(b"\n\r\0'/\"\xFF\xC3");
            out[i] = b;
            what.push(format!("byte {i} of a name = {b:#04x}"));
            continue;
        }
        if name == FLOAT_VALUE {
            let v = *rng.pick(&FLOATS);
            let mut bytes = v.to_le_bytes();
            if big {
                bytes.reverse();
            }
            out[at..at + 8].copy_from_slice(&bytes);
            what.push(format!("{name} at {at} = {v:e}"));
            continue;
        }
        let mut raw = [0u8; 8];
        raw[..width].copy_from_slice(&out[at..at + width]);
        if big {
            raw[..width].reverse();
        }
        let v = interesting_integer(width, u64::from_le_bytes(raw), input.len(), rng);
        let mut bytes = v.to_le_bytes()[..width].to_vec();
        if big {
            bytes.reverse();
        }
        out[at..at + width].copy_from_slice(&bytes);
        what.push(format!("{name} at {at} = {v}"));
    }
    if rng.one_in(4) {
        let cut = rng.below(out.len() + 1);
        out.truncate(cut);
        what.push(format!("cut at {cut}"));
    }
    (out, what.join("; "))
}

fn tdms_seed(name: &str, bytes: Vec<u8>, rig: Option<RigFile>) -> Seed {
    let path = named(name);
    let p = path.clone();
    Seed {
        name: name.into(),
        bytes,
        path: Some(path),
        read: Arc::new(move |b: &[u8]| {
            let file = parse_tdms(b, &p).map_err(|e| e.to_string())?;
            let mut out = Parsed {
                warnings: file.warnings.clone(),
                ..Parsed::default()
            };
            for g in &file.groups {
                for c in &g.channels {
                    out.items += c.data.len() as u64;
                    let _ = c.values_f64();
                    let _ = c.waveform_time_ns();
                }
            }
            let layout = rig.as_ref().and_then(|r| r.tdms.clone()).unwrap_or_default();
            let table = tdms_table(&file, layout.group.as_deref(), layout.time_channel.as_deref(), &p)
                .map_err(|e| e.to_string())?;
            if let Some(rig) = &rig {
                lab_stage(&table, rig, &p, &mut out)?;
            }
            Ok(out)
        }),
        mutate: mutate_tdms,
    }
}

/// Files of the test writer: strings, timestamps and integers over two segments (the second
/// reusing the first's index), and an interleaved big-endian segment left incomplete.
fn written_tdms() -> (Vec<u8>, Vec<u8>) {
    let e = Endian::Little;
    let strings = ["ab", "", "cde"];
    let times = [
        Value::Time(3_600_000_000, 0),
        Value::Time(3_600_000_000, 1 << 63),
        Value::Time(3_600_000_001, 0),
    ];
    let seg1 = Segment::new(w::NEW_OBJ_LIST)
        .objects(vec![
            Object::root().prop("name", Value::Str("fuzz".into())),
            Object::group("g").prop("depth", Value::F32(1.5)),
            Object::channel("g", "t").index(Index::of(w::TIMESTAMP, 3)),
            Object::channel("g", "s").index(Index::strings(&strings)),
            Object::channel("g", "n")
                .index(Index::of(w::I32, 3))
                .prop("unit", Value::Str("count".into()))
                .prop("wf_increment", Value::F64(0.05))
                .prop("wf_start_time", Value::Time(3_600_000_000, 0)),
        ])
        .raw(
            [
                w::values(e, &times),
                w::strings(e, &strings),
                w::i32s(e, &[1, -2, 3]),
            ]
            .concat(),
        );
    let seg2 = Segment::new(0).raw(
        [
            w::values(e, &times),
            w::strings(e, &["x", "yy", "zz"]),
            w::i32s(e, &[4, 5, i32::MIN]),
        ]
        .concat(),
    );
    let first = w::file(&[seg1, seg2]);
    let be = Endian::Big;
    let mut seg = Segment::new(w::INTERLEAVED | w::BIG_ENDIAN | w::NEW_OBJ_LIST)
        .objects(vec![
            Object::channel("Motion", "t").index(Index::of(w::TIMESTAMP, 4)),
            Object::channel("Motion", "heave").index(Index::of(w::F64, 4)),
            Object::channel("Motion", "count").index(Index::of(w::U16, 4)),
        ])
        .raw(w::interleave(
            be,
            &[
                (0..4).map(|k| Value::Time(3_600_000_000 + k, 0)).collect(),
                (0..4).map(|k| Value::F64(0.1 * k as f64)).collect(),
                (0..4).map(|k| Value::U16(k as u16)).collect(),
            ],
        ));
    seg.next_offset = Some(u64::MAX);
    (first, w::file(&[seg]))
}

fn tdms_seeds() -> Vec<Seed> {
    let csad = RigFile {
        tdms: Some(TdmsLayout {
            group: Some("IMU".into()),
            time_channel: None,
        }),
        ..csad_rig()
    };
    let raw = raw_imu_columns(&csad, &generated_imus(&csad, 60)).unwrap();
    let sweep = |c: &str, unit: &str| ScaledColumn {
        column: c.into(),
        unit: unit.into(),
    };
    let big_endian_rig = RigFile {
        pose_columns: Some(PoseColumns {
            x: sweep("Amplitude sweep", "m"),
            y: sweep("Phase sweep", "mm"),
            z: None,
            roll: None,
            pitch: Some(sweep("Amplitude sweep", "rad")),
            yaw: sweep("Phase sweep", "deg"),
        }),
        ..RigFile::default()
    };
    let (strings, interleaved) = written_tdms();
    let timed = RigFile {
        tdms: Some(TdmsLayout {
            group: Some("Motion".into()),
            time_channel: Some("t".into()),
        }),
        pose_columns: None,
        ..big_endian_rig.clone()
    };
    vec![
        tdms_seed(
            "raw_timestamps.tdms",
            read_fixture("lab/tdms/raw_timestamps.tdms"),
            Some(rig_fixture("fuzz/tdms-rig.json")),
        ),
        tdms_seed(
            "big_endian.tdms",
            read_fixture("lab/tdms/big_endian.tdms"),
            Some(big_endian_rig),
        ),
        tdms_seed("generated-imu-log.tdms", tdms_bytes("IMU", &raw), Some(csad)),
        tdms_seed("strings-two-segments.tdms", strings, None),
        tdms_seed("interleaved-incomplete.tdms", interleaved, Some(timed)),
    ]
}

// JSON: rig, case and campaign files

/// Parsed inputs every mutated rig is applied to.
struct RigInputs {
    imu_table: Table,
    dp_table: Table,
    qtm: Qtm6d,
    csv: Vec<u8>,
}

fn rig_inputs() -> RigInputs {
    let csad = csad_rig();
    let raw = raw_imu_columns(&csad, &generated_imus(&csad, 30)).unwrap();
    let p = named("inputs");
    RigInputs {
        imu_table: parse_veristand(&veristand_text(&raw), &p).unwrap(),
        dp_table: parse_veristand(
            &decode_text(&read_fixture("lab/veristand/csad-dp-log-2017-07-20-excerpt.txt")),
            &p,
        )
        .unwrap(),
        qtm: parse_qtm_6d(
            &decode_text(&read_fixture("lab/qtm/psv-basin-run_6D-excerpt.tsv")),
            &p,
        )
        .unwrap(),
        csv: semicolon_csv(&csad, 30),
    }
}

/// A rig file as `convert --rig` reads it, then applied to the inputs: the IMU columns, the pose
/// columns, the Qualisys body and the CSV layout.
fn read_rig(b: &[u8], inputs: &RigInputs) -> Result<Parsed, String> {
    let text = std::str::from_utf8(b).map_err(|e| format!("not UTF-8: {e}"))?;
    let rig = RigFile::from_json(text).map_err(|e| format!("not a rig file: {e}"))?;
    rig.validate_for_logs().map_err(|e| e.to_string())?;
    let _ = serde_json::to_value(&rig).expect("a rig serialises");
    let _ = rig.imu_rig();
    let p = named("log.txt");
    let mut out = Parsed::default();
    // Errors of the later steps are about the inputs, not the rig: they must be clean, and they
    // do not make the rig unread.
    let mut step = |r: Result<(), String>| {
        if let Err(e) = r {
            out.errors.push(e);
        }
    };
    let mut parsed = Parsed::default();
    step(lab_stage(&inputs.imu_table, &rig, &p, &mut parsed));
    step(lab_stage(&inputs.dp_table, &rig, &p, &mut parsed));
    if let Some(q) = &rig.qualisys {
        let _ = q.frame_to_ned();
        step(
            qualisys_messages(&inputs.qtm, q, capture_start(&inputs.qtm, q.utc_offset_h), &p)
                .map(|o| {
                    parsed.items += o.poses.len() as u64;
                    check_poses(&o.poses, &mut parsed);
                })
                .map_err(|e| e.to_string()),
        );
    }
    if let Some(c) = &rig.csv {
        let options = c.options().map_err(|e| e.to_string())?;
        step(
            parse_table(&decode_text(&inputs.csv), &p, &options)
                .map(|t| parsed.items += t.rows() as u64)
                .map_err(|e| e.to_string()),
        );
    }
    out.items = parsed.items;
    out.warnings = parsed.warnings;
    out.unfit = parsed.unfit;
    Ok(out)
}

fn json_seed(name: &str, bytes: Vec<u8>, read: Read) -> Seed {
    Seed {
        name: name.into(),
        bytes,
        path: None,
        read,
        mutate: mutate_json,
    }
}

fn rig_seeds() -> Vec<Seed> {
    let inputs = Arc::new(rig_inputs());
    let read: Read = Arc::new(move |b: &[u8]| read_rig(b, &inputs));
    let mut seeds: Vec<Seed> = ["lab-rig.json", "dp-log-rig.json", "qtm-rig.json", "tdms-rig.json"]
        .iter()
        .map(|f| json_seed(f, read_fixture(&format!("fuzz/{f}")), read.clone()))
        .collect();
    seeds.push(json_seed(
        "csad.json",
        serde_json::to_vec_pretty(&csv_rig()).unwrap(),
        read.clone(),
    ));
    seeds
}

/// A case file as `simulate --case` reads it, up to what it checks before simulating.
fn read_case(b: &[u8]) -> Result<Parsed, String> {
    let text = std::str::from_utf8(b).map_err(|e| format!("not UTF-8: {e}"))?;
    let case = CaseConfig::from_json(text).map_err(|e| format!("not a valid case file: {e}"))?;
    let _ = case.sea.direction_deg();
    let back = serde_json::to_string(&case).expect("a case serialises");
    Ok(Parsed {
        items: back.len() as u64,
        ..Parsed::default()
    })
}

fn case_seeds() -> Vec<Seed> {
    let read: Read = Arc::new(read_case);
    let mut seeds = Vec::new();
    for preset in PRESETS {
        for index in [0, 7] {
            let case = preset_case(preset, 11, index).unwrap();
            seeds.push(json_seed(
                &format!("{preset}-{index}.json"),
                serde_json::to_vec_pretty(&case).unwrap(),
                read.clone(),
            ));
        }
    }
    seeds.push(json_seed(
        "regular-calm-dp.json",
        br#"{"id": "reg", "duration_s": 20, "seed": 3, "sea": {"kind": "regular", "height_m": 0.04,
             "period_s": 1.1, "direction_deg": 180, "phase_rad": 0.5},
             "dp": {"enabled": true, "setpoint": [1, 2, 30]}, "record": {"imu": true, "pose_hz": 50},
             "initial_offset": [0.1, 0, 0, 0, 0, 0.05], "earth_rate_latitude_deg": 63.4}"#
            .to_vec(),
        read.clone(),
    ));
    seeds.push(json_seed(
        "calm.json",
        br#"{"sea": {"kind": "calm"}, "drift": true}"#.to_vec(),
        read,
    ));
    seeds
}

/// A campaign file as `simulate --campaign` reads it: parsed, checked, and its first and last
/// cases (and every explicit one) expanded.
fn read_campaign(b: &[u8]) -> Result<Parsed, String> {
    let text = std::str::from_utf8(b).map_err(|e| format!("not UTF-8: {e}"))?;
    let spec = CampaignSpec::from_json(text).map_err(|e| format!("not a valid campaign file: {e}"))?;
    spec.validate().map_err(|e| e.to_string())?;
    let n = spec.len();
    let explicit = n - spec.cases.len();
    let mut out = Parsed {
        items: n as u64,
        ..Parsed::default()
    };
    for i in [0, n / 2, n - 1].into_iter().chain(explicit..n) {
        match spec.case(i) {
            Ok(c) => {
                let _ = c.sea.direction_deg();
            }
            Err(e) => out.errors.push(e.to_string()),
        }
    }
    Ok(out)
}

fn campaign_seeds() -> Vec<Seed> {
    let read: Read = Arc::new(read_campaign);
    let mut seeds: Vec<Seed> = std::fs::read_dir(repo().join("campaigns"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .map(|p| {
            json_seed(
                p.file_name().unwrap().to_str().unwrap(),
                std::fs::read(&p).unwrap(),
                read.clone(),
            )
        })
        .collect();
    seeds.sort_by(|a, b| a.name.cmp(&b.name));
    assert!(!seeds.is_empty(), "no campaigns/*.json");
    let cases: Vec<CaseConfig> = ["field", "thesis-regular", "robust"]
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut c = preset_case(p, 5, i).unwrap();
            if i == 1 {
                c.id.clear();
            }
            c
        })
        .collect();
    let spec = CampaignSpec {
        preset: Some("basin-regular".into()),
        count: Some(3),
        seed: 5,
        duration_s: Some(30.0),
        uncertainty: None,
        cases,
        sea_scale: Some(0.8),
        sea_states: Some(vec![seastate::simulate::campaign::SeaStateRanges {
            hs_m: (0.01, 0.02),
            tp_s: (0.8, 0.9),
        }]),
    };
    seeds.push(json_seed(
        "explicit-cases.json",
        serde_json::to_vec_pretty(&spec).unwrap(),
        read,
    ));
    seeds
}

fn run_sheet_seeds() -> Vec<Seed> {
    // The sheet's files are relative to its folder: it is read where it lies.
    let path = fixture("fuzz/runs.csv");
    let p = path.clone();
    let read: Read = Arc::new(move |b: &[u8]| {
        let rows = parse_run_sheet(b, &p).map_err(|e| e.to_string())?;
        let mut out = Parsed::default();
        for row in rows {
            match row {
                Ok(run) => {
                    out.items += 1;
                    let _ = seastate::convert::lab::wave_maker_label(&run.waves, 0, 1_000_000_000);
                }
                Err(e) => out.errors.push(e.to_string()),
            }
        }
        Ok(out)
    });
    let bytes = std::fs::read(&path).unwrap();
    let crlf = String::from_utf8(bytes.clone())
        .unwrap()
        .replace('\n', "\r\n")
        .into_bytes();
    vec![
        Seed {
            name: "runs.csv".into(),
            bytes,
            path: Some(path.clone()),
            read: read.clone(),
            mutate: mutate_text,
        },
        Seed {
            name: "runs-crlf.csv".into(),
            bytes: crlf,
            path: Some(path),
            read,
            mutate: mutate_text,
        },
    ]
}

// MCAP

/// The top-level records of an MCAP file: (offset, opcode, body length).
fn mcap_records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if at + 9 + len > bytes.len() {
            break;
        }
        out.push((at, bytes[at], len));
        at += 9 + len;
    }
    out
}

/// Half the time a huge or odd value in a record's length or a chunk's size fields, else a
/// generic binary mutation (`tests/damaged_mcap.rs` has the chunk-aware ones).
fn mutate_mcap(input: &[u8], rng: &mut Rng) -> (Vec<u8>, String) {
    let records = mcap_records(input);
    if records.is_empty() || rng.one_in(2) {
        return mutate_binary(input, rng);
    }
    let (at, op, len) = *rng.pick(&records);
    // The record length, or (chunks) the uncompressed size or the compressed size.
    let mut fields = vec![(at + 1, "record length")];
    if op == 0x06 && len >= 40 {
        fields.push((at + 9 + 16, "chunk uncompressed size"));
        let clen = u32::from_le_bytes(input[at + 9 + 28..at + 9 + 32].try_into().unwrap()) as usize;
        if at + 9 + 32 + clen + 8 <= input.len() {
            fields.push((at + 9 + 32 + clen, "chunk records size"));
        }
    }
    let (field, name) = *rng.pick(&fields);
    let original = u64::from_le_bytes(input[field..field + 8].try_into().unwrap());
    let v = interesting_integer(8, original, input.len(), rng);
    let mut out = input.to_vec();
    out[field..field + 8].copy_from_slice(&v.to_le_bytes());
    (out, format!("{name} of record {op:#04x} at {at} = {v}"))
}

/// `bytes` with every CRC set to 0 (not checked): chunks, attachments, the data section and the
/// summary. Mutations of it reach the decompression and the records behind the CRCs.
fn without_crcs(bytes: &[u8]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    for (at, op, len) in mcap_records(bytes) {
        let body = at + 9;
        let crc = match op {
            0x06 => Some(body + 24),
            0x09 => Some(body + len - 4),
            0x0F => Some(body),
            0x02 => Some(body + 16),
            _ => None,
        };
        if let Some(c) = crc {
            out[c..c + 4].fill(0);
        }
    }
    out
}

fn mcap_seeds(dir: &Path) -> Vec<Seed> {
    let original = dir.join("example.mcap");
    Example {
        duration: 1.0,
        chunk_size: 8 << 10,
        ..Example::default()
    }
    .write(&original)
    .unwrap();
    let folder = dir.to_path_buf();
    let counter = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let read: Read = Arc::new(move |b: &[u8]| {
        let k = counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let path = folder.join(format!("mutant-{k}.mcap"));
        std::fs::write(&path, b).unwrap();
        let r = common::read_everything(&path);
        let _ = std::fs::remove_file(&path);
        r.map(|n| Parsed {
            items: n,
            ..Parsed::default()
        })
        .map_err(|e| e.to_string())
    });
    let bytes = std::fs::read(&original).unwrap();
    let seed = |name: &str, bytes: Vec<u8>| Seed {
        name: name.into(),
        bytes,
        path: Some(dir.to_path_buf()),
        read: read.clone(),
        mutate: mutate_mcap,
    };
    vec![
        seed("example-without-crcs.mcap", without_crcs(&bytes)),
        seed("example.mcap", bytes),
    ]
}

// ---------------------------------------------------------------------------------------------
// Hydrodynamic data (seastate vessel import)

fn vessel_fixture(name: &str) -> Vec<u8> {
    read_fixture(&format!("vessels/{name}"))
}

/// Capytaine's NetCDF-3 and NetCDF-4 (HDF5) datasets, read as `vessel import` reads them.
fn capytaine_seeds() -> Vec<Seed> {
    ["barge.nc", "barge.nc4.nc", "barge-rao.nc"]
        .iter()
        .map(|f| {
            let path = named(f);
            let name = path.display().to_string();
            let read: Read = Arc::new(move |b: &[u8]| {
                seastate::hydro::capytaine::read(&name, b.to_vec())
                    .map(|h| Parsed {
                        items: h.omega.len() as u64,
                        ..Parsed::default()
                    })
                    .map_err(|e| e.to_string())
            });
            Seed {
                name: f.to_string(),
                bytes: vessel_fixture(f),
                path: Some(path),
                read,
                mutate: mutate_binary,
            }
        })
        .collect()
}

/// A WAMIT run: each of its files mutated in turn, the others as written. An error may name
/// any of the run's files (a period of the .1 missing from the .3 is the .3's error).
fn wamit_seeds() -> Vec<Seed> {
    use seastate::hydro::wamit::{read, RunReport, WamitFiles};
    let file = |f: &str| {
        (
            named(f).display().to_string(),
            String::from_utf8(vessel_fixture(f)).unwrap(),
        )
    };
    let base = WamitFiles {
        radiation: file("barge.1"),
        excitation: file("barge.3"),
        hydrostatics: Some(file("barge.hst")),
        ..WamitFiles::default()
    };
    let given = RunReport {
        gravity: 9.81,
        length_scale: 1.0,
        water_depth: None,
    };
    let seed = |f: &'static str, set: fn(&mut WamitFiles, String)| {
        let base = base.clone();
        let read: Read = Arc::new(move |b: &[u8]| {
            let mut files = base.clone();
            set(&mut files, String::from_utf8_lossy(b).into_owned());
            match read(&files, 1025.0, Some(given)) {
                Ok(h) => Ok(Parsed {
                    items: h.omega.len() as u64,
                    ..Parsed::default()
                }),
                Err(e) => {
                    let e = e.to_string();
                    let names = ["barge.1", "barge.3", "barge.hst"].map(|n| named(n).display().to_string());
                    if names.iter().any(|n| e.starts_with(n.as_str())) {
                        Err(e)
                    } else {
                        Ok(Parsed {
                            broken: vec![format!("the error names none of the run's files: {e}")],
                            ..Parsed::default()
                        })
                    }
                }
            }
        });
        Seed {
            name: f.to_string(),
            bytes: vessel_fixture(f),
            path: None,
            read,
            mutate: mutate_text,
        }
    };
    vec![
        seed("barge.1", |w, t| w.radiation.1 = t),
        seed("barge.3", |w, t| w.excitation.1 = t),
        seed("barge.hst", |w, t| w.hydrostatics.as_mut().unwrap().1 = t),
    ]
}

fn particulars_seeds() -> Vec<Seed> {
    let read: Read = Arc::new(|b: &[u8]| {
        seastate::hydro::particulars::Particulars::from_json("p.json", &String::from_utf8_lossy(b))
            .map(|p| Parsed {
                items: p.thrusters.k.len() as u64,
                ..Parsed::default()
            })
            .map_err(|e| e.to_string())
    });
    vec![json_seed(
        "barge.particulars.json",
        vessel_fixture("barge.particulars.json"),
        read,
    )]
}

// ---------------------------------------------------------------------------------------------
// The readers

// ---------------------------------------------------------------------------------------------
// Annotate's clock and windows (what any /co/acceleration's times and values meet)

/// Bytes as annotate's samples: records of a time \[ns\] (i64) and three values (f64), little
/// endian; a cut record at the end is left out.
fn samples_of(b: &[u8]) -> Vec<(i64, [f64; 3])> {
    b.chunks_exact(32)
        .map(|r| {
            let f = |k: usize| f64::from_le_bytes(r[k..k + 8].try_into().unwrap());
            (
                i64::from_le_bytes(r[..8].try_into().unwrap()),
                [f(8), f(16), f(24)],
            )
        })
        .collect()
}

/// The built-in model's resampling and windows (20 Hz, 800 samples, every 200) over the samples.
fn read_windows(b: &[u8]) -> Result<Parsed, String> {
    use seastate::annotate::stream::{SampleClock, WindowStream};
    let samples = samples_of(b);
    let mut clock = SampleClock::default();
    for (t, _) in &samples {
        clock.push(*t).map_err(|e| e.to_string())?;
    }
    let dt = clock.median_ns().ok_or("fewer than two samples")?;
    let mut stream = WindowStream::new(3, dt, 20.0, 800, 200).map_err(|e| e.to_string())?;
    let mut windows = 0u64;
    let mut take = |w: seastate::annotate::stream::Window<'_>| {
        assert!(w.x.iter().all(|c| c.len() == 800), "a window of 800 samples");
        windows += 1;
    };
    for (t, x) in &samples {
        stream.push(*t, x, &mut take);
    }
    stream.finish(&mut take);
    Ok(Parsed {
        items: windows,
        ..Parsed::default()
    })
}

/// 90 s of a wave-band acceleration at 100 Hz, with a 2-s gap, as annotate reads it.
fn window_seeds() -> Vec<Seed> {
    let mut bytes = Vec::new();
    for k in 0..9000i64 {
        if (6000..6200).contains(&k) {
            continue;
        }
        let t = 1_700_000_000_000_000_000 + k * 10_000_000;
        let s = k as f64 * 0.01;
        bytes.extend(t.to_le_bytes());
        for x in [
            0.3 * (5.7 * s).sin(),
            0.02 * (6.1 * s).cos(),
            0.05 * (4.9 * s).sin(),
        ] {
            bytes.extend(x.to_le_bytes());
        }
    }
    vec![Seed {
        name: "co-acceleration-100hz".into(),
        bytes,
        path: None,
        read: Arc::new(read_windows),
        mutate: mutate_binary,
    }]
}

#[test]
fn qtm_6d_tsv_exports() {
    fuzz("qtm", qtm_seeds());
}

#[test]
fn veristand_text_logs() {
    fuzz("veristand", veristand_seeds());
}

#[test]
fn csv_logs() {
    fuzz("csv", csv_seeds());
}

#[test]
fn tdms_files() {
    fuzz("tdms", tdms_seeds());
}

#[test]
fn lab_rig_files() {
    fuzz("rig", rig_seeds());
}

#[test]
fn run_sheets() {
    fuzz("runsheet", run_sheet_seeds());
}

#[test]
fn simulate_case_files() {
    fuzz("case", case_seeds());
}

#[test]
fn campaign_files() {
    fuzz("campaign", campaign_seeds());
}

#[test]
fn capytaine_datasets() {
    fuzz("capytaine", capytaine_seeds());
}

#[test]
fn wamit_runs() {
    fuzz("wamit", wamit_seeds());
}

#[test]
fn vessel_particulars() {
    fuzz("particulars", particulars_seeds());
}

#[test]
fn mcap_recordings() {
    let dir = tempfile::tempdir().unwrap();
    fuzz("mcap", mcap_seeds(dir.path()));
}

// ---------------------------------------------------------------------------------------------
// The command line

/// Runs `seastate` with `args`, killing it after `limit`; `None` if it ran past. Its output is
/// read while it runs: a child writing more than a pipe holds would otherwise wait for a reader
/// that only comes once it has exited.
fn run_with_limit(args: &[&str], limit: Duration) -> Option<std::process::Output> {
    use std::io::Read;
    let mut child = std::process::Command::new(common::seastate_bin())
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let drain = |mut pipe: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            let _ = pipe.read_to_end(&mut bytes);
            bytes
        })
    };
    let stdout = drain(Box::new(child.stdout.take().unwrap()));
    let stderr = drain(Box::new(child.stderr.take().unwrap()));
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return Some(std::process::Output {
                status,
                stdout: stdout.join().unwrap(),
                stderr: stderr.join().unwrap(),
            });
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// What `convert` did with one mutated input, checked: exit 0 or 1, never a panic, an abort or
/// a signal; failures as single lines naming the file; no temporary file left, and no output
/// for an input that failed.
fn check_convert(input: &Path, out: &Path, o: &std::process::Output) -> Result<bool, String> {
    let err = String::from_utf8_lossy(&o.stderr);
    let code = o
        .status
        .code()
        .ok_or_else(|| format!("killed by a signal: {:?}\n{err}", o.status))?;
    if code != 0 && code != 1 {
        return Err(format!("exit {code}\n{err}"));
    }
    for bad in [
        "panicked",
        "internal error",
        "RUST_BACKTRACE",
        "memory allocation",
        "capacity overflow",
    ] {
        if err.contains(bad) {
            return Err(format!("stderr says {bad:?}\n{err}"));
        }
    }
    if let Some(l) = err.lines().find(|l| !l.starts_with("seastate: ")) {
        return Err(format!(
            "a line that is not the tool's (a message of several lines?): {l:?}\n{err}"
        ));
    }
    let file = input.display().to_string();
    if code == 1
        && !err
            .lines()
            .any(|l| l.starts_with("seastate: error: ") && l.contains(&file))
    {
        return Err(format!("no error line naming {file}\n{err}"));
    }
    let left: Vec<String> = std::fs::read_dir(out)
        .map(|d| {
            d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    if let Some(t) = left.iter().find(|n| n.starts_with('.') || n.ends_with(".tmp")) {
        return Err(format!("temporary file {t} left in the output folder: {left:?}"));
    }
    let output = format!("{}.mcap", input.file_stem().unwrap().to_string_lossy());
    match (code, left.contains(&output)) {
        (1, true) => Err(format!("{output} written for an input that failed\n{err}")),
        (0, false) => Err(format!("exit 0 without {output}: {left:?}")),
        _ => Ok(code == 0),
    }
}

#[test]
fn convert_cli_on_mutated_logs() {
    let cfg = Config::get();
    let iterations = cfg.iterations("cli", cfg.cli_inputs);
    if iterations.is_empty() {
        eprintln!("fuzz cli: skipped (SEASTATE_FUZZ_ONLY)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let csv_rig_file = dir.path().join("csv-rig.json");
    std::fs::write(&csv_rig_file, serde_json::to_vec_pretty(&csv_rig()).unwrap()).unwrap();
    let csad = csv_rig();
    let raw = raw_imu_columns(&csad, &generated_imus(&csad, 60)).unwrap();
    // (input name, bytes, rig, flag, mutator)
    let sources: Vec<(&str, Vec<u8>, PathBuf, &str, Mutate)> = vec![
        (
            "dp-log.txt",
            read_fixture("lab/veristand/csad-dp-log-2017-07-20-excerpt.txt"),
            fixture("fuzz/dp-log-rig.json"),
            "--imu",
            mutate_text,
        ),
        (
            "raw.tdms",
            read_fixture("lab/tdms/raw_timestamps.tdms"),
            fixture("fuzz/tdms-rig.json"),
            "--imu",
            mutate_tdms,
        ),
        (
            "imu.csv",
            csv_text(&raw).into_bytes(),
            csv_rig_file,
            "--imu",
            mutate_text,
        ),
        (
            "run_6D.tsv",
            read_fixture("lab/qtm/psv-basin-run_6D-excerpt.tsv"),
            fixture("fuzz/qtm-rig.json"),
            "--qualisys",
            mutate_text,
        ),
    ];
    let limit = cfg.limit * 4;
    let started = Instant::now();
    let (mut converted, mut failed) = (0, 0);
    let mut failures = Vec::new();
    for &k in &iterations {
        let mut rng = Rng::for_iteration(cfg.seed, "cli", k);
        let (name, bytes, rig, flag, mutate) = &sources[rng.below(sources.len())];
        let (mutant, what) = mutate(bytes, &mut rng);
        let case = dir.path().join(format!("input-{k}"));
        std::fs::create_dir_all(&case).unwrap();
        let input = case.join(name);
        std::fs::write(&input, &mutant).unwrap();
        let out = dir.path().join(format!("out-{k}"));
        let args = [
            "convert",
            "--rig",
            rig.to_str().unwrap(),
            *flag,
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ];
        let context = format!(
            "cli iteration {k} of seed {:#x} ({name}: {})",
            cfg.seed,
            shorten(&what, 300)
        );
        match run_with_limit(&args, limit) {
            None => failures.push(format!("{context}: no answer within {limit:?}")),
            Some(o) => match check_convert(&input, &out, &o).inspect(|_| {
                if cfg.verbose {
                    eprintln!(
                        "{context}: exit {:?}: {}",
                        o.status.code(),
                        String::from_utf8_lossy(&o.stderr).trim()
                    );
                }
            }) {
                Ok(true) => converted += 1,
                Ok(false) => failed += 1,
                Err(problem) => failures.push(format!("{context}: {problem}")),
            },
        }
        if !failures.is_empty() {
            if let Some(save) = &cfg.save {
                std::fs::create_dir_all(save).unwrap();
                std::fs::write(save.join(format!("cli-{:x}-{k}-{name}", cfg.seed)), &mutant).unwrap();
            }
        } else {
            let _ = std::fs::remove_dir_all(&case);
            let _ = std::fs::remove_dir_all(&out);
        }
    }
    eprintln!(
        "fuzz cli: {} inputs, {converted} converted, {failed} clean failures (exit 1), {} broke the contract; {:.1} s",
        iterations.len(),
        failures.len(),
        started.elapsed().as_secs_f64()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------------------------
// Regression inputs (fixtures/fuzz-repro/README.md)

fn repro(name: &str) -> Vec<u8> {
    read_fixture(&format!("fuzz-repro/{name}"))
}

/// What `seed`'s reader makes of `bytes`, which must not panic and must keep the contract.
fn outcome(seed: &Seed, bytes: &[u8]) -> Result<Parsed, String> {
    let r = seastate::batch::isolated(|| (seed.read)(bytes))
        .unwrap_or_else(|p| panic!("{}: panicked: {p}", seed.name));
    if let Some(problem) = contract(seed, &r) {
        panic!("{}: {problem}", seed.name);
    }
    r
}

#[test]
fn a_qtm_time_beyond_i64_nanoseconds_is_an_error() {
    let name = "F1-qtm-frame-time-9.3e18-overflow_6D.tsv";
    let seed = qtm_seed(name, repro(name), rig_fixture("fuzz/lab-rig.json"));
    let e = outcome(&seed, &seed.bytes).unwrap_err();
    assert_eq!(
        e,
        format!(
            "{}: frame 2: time 9300000000000000000 s from the capture's start at 1579711637000000000 ns is beyond \
             the range of i64 nanoseconds",
            named(name).display()
        )
    );
}

#[test]
fn qtm_values_that_overflow_the_pose_leave_the_frame_out() {
    let name = "F2-qtm-rot-1e300-and-x-inf_6D.tsv";
    let bytes = repro(name);
    let seed = qtm_seed(name, bytes.clone(), rig_fixture("fuzz/qtm-rig.json"));
    assert_eq!(outcome(&seed, &bytes).unwrap().items, 4 + 2);
    let q = parse_qtm_6d(&decode_text(&bytes), Path::new(name)).unwrap();
    // Frame 3's X is inf: untracked like NaN. Frame 2's Rot[0] is 1e300: tracked by QTM, but its
    // pose overflows and is left out.
    assert_eq!(
        q.samples[0].iter().map(|s| s.tracked).collect::<Vec<_>>(),
        [true, true, false, true]
    );
    let setup = rig_fixture("fuzz/qtm-rig.json").qualisys.unwrap();
    let out = qualisys_messages(&q, &setup, 0, Path::new(name)).unwrap();
    assert_eq!((out.raw.len(), out.poses.len(), out.untracked), (4, 2, 2));
}

#[test]
fn imu_values_beyond_single_precision_are_left_out() {
    let name = "F3-veristand-gyro-1e308-beyond-single-precision.txt";
    let seed = table_seed(name, repro(name), csad_rig(), true);
    let p = outcome(&seed, &seed.bytes).unwrap();
    assert!(
        p.warnings
            .iter()
            .any(|w| w == "/imu/imu2: 1 rows with an empty, non-numeric or out-of-range value left out"),
        "{:?}",
        p.warnings
    );
}

#[test]
fn a_tdms_waveform_time_beyond_i128_is_no_timing() {
    let name = "F4-tdms-wf-start-offset-1e100-overflow.tdms";
    let bytes = repro(name);
    let f = parse_tdms(&bytes, Path::new(name)).unwrap();
    let c = f.channel("Untitled", "Untitled").unwrap();
    assert_eq!(c.properties["wf_start_offset"].as_f64(), Some(1e100));
    assert_eq!(c.waveform_time_ns(), None);
    let seed = tdms_seed(name, bytes, Some(rig_fixture("fuzz/tdms-rig.json")));
    let e = outcome(&seed, &seed.bytes).unwrap_err();
    assert!(e.ends_with(": no time column (VeriStand's \"Absolute Time\", a TDMS waveform timing, or the time column named for CSV)"), "{e}");
}

#[test]
fn a_line_break_in_a_tdms_object_path_stays_on_one_line() {
    let name = "F5-tdms-line-break-in-object-path.tdms";
    let seed = tdms_seed(name, repro(name), Some(rig_fixture("fuzz/tdms-rig.json")));
    let e = outcome(&seed, &seed.bytes).unwrap_err();
    assert_eq!(
        e,
        format!(
            "{}: TDMS, at byte 258: property \"wf_samples\" of /'Unt\\ntled'/'Untitled': void data (type 0x00) is not \
             supported",
            named(name).display()
        )
    );
}

#[test]
fn a_campaign_of_u64_max_cases_is_refused() {
    let e = read_campaign(&repro("F6-campaign-count-u64-max.json")).unwrap_err();
    assert_eq!(
        e,
        "campaign: 18446744073709551615 cases: a campaign holds at most 10000000"
    );
}

#[test]
fn names_with_line_breaks_in_json_files_stay_on_one_line() {
    let inputs = rig_inputs();
    let p = read_rig(&repro("F7-rig-line-break-in-column-name.json"), &inputs).unwrap();
    assert!(
        p.errors
            .iter()
            .any(|e| e.contains(r#"no column "psi_m\0\n\t\""; the file has: "x_m""#)),
        "{:?}",
        p.errors
    );
    assert!(p.errors.iter().all(|e| !e.contains('\n')), "{:?}", p.errors);
    let e = read_case(&repro("F8-case-line-break-in-sea-kind.json")).unwrap_err();
    assert!(
        e.starts_with(r#"not a valid case file: unknown variant `calm\u{0}\n\t"`, expected one of `calm`"#),
        "{e}"
    );
}

#[test]
fn a_header_of_many_columns_reads_in_linear_time() {
    // 10⁵ distinct names: checking each against all before it took seconds (10¹⁰ comparisons).
    let names: Vec<String> = (0..100_000).map(|k| format!("c{k}")).collect();
    let text = format!("{}\tAbsolute Time\n", names.join("\t"));
    let started = Instant::now();
    let t = parse_veristand(&text, Path::new("wide.txt")).unwrap();
    assert!(
        started.elapsed() < Duration::from_secs(3),
        "{:?}",
        started.elapsed()
    );
    assert_eq!(t.columns.len(), 100_001);
    // A missing column lists the first 50 of them, not all.
    let e = t.require("Acc_x", Path::new("wide.txt")).unwrap_err().to_string();
    assert!(
        e.ends_with(r#""c49", … (100001 columns in all)"#),
        "{}",
        &e[e.len() - 80..]
    );
    assert!(e.len() < 1000, "{} bytes", e.len());
}

#[test]
fn the_median_rate_of_times_far_apart_does_not_overflow() {
    assert_eq!(median_rate(&[i64::MIN, i64::MAX]), Some(1e9 / i64::MAX as f64));
}

#[test]
fn annotate_windows() {
    fuzz("windows", window_seeds());
}
