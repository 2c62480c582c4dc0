//! The dataset stage end to end: simulated and fused cases into a table whose rows carry the
//! right labels, traces and samples; bad inputs reported while the rest go on; curation of
//! annotated recordings; `stats`.

use crate::common;
use crate::dataset_support;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use dataset_support::{args, case, copy_without, fuse, simulate, simulated_and_fused};
use polars::prelude::*;
use seastate::dataset::build::{build_dataset, curate, BuildOptions, CurateOptions, FileOutcome};
use seastate::dataset::curate::Criteria;
use seastate::dataset::shard::merge_shards;
use seastate::dataset::table::{read_table, read_windows};
use seastate::dataset::window::{WindowOptions, WindowSpec};
use seastate::messages::{sector_of, BodyAcceleration, ModelId, SeaStateEstimate, Time};
use seastate::recording::{copy_recording, Recording, RecordingWriter, WriterOptions};
use seastate::simulate::campaign::Shard;

/// (id, Hs, Tp, direction, seed): six 50-s cases over four sea states and six sectors.
const CASES: [(&str, f64, f64, f64, u64); 6] = [
    ("ss2-head", 0.03, 1.0, 180.0, 1),
    ("ss3-beam", 0.05, 1.2, 90.0, 2),
    ("ss4-following", 0.07, 1.3, 0.0, 3),
    ("ss3-quartering", 0.045, 1.15, 150.0, 4),
    ("ss1-port", 0.02, 0.9, 270.0, 5),
    ("ss2-bow", 0.035, 1.05, 210.0, 6),
];

/// The fused cases, made once for every test of this file.
fn fixture() -> &'static (PathBuf, Vec<PathBuf>) {
    static F: OnceLock<(PathBuf, Vec<PathBuf>)> = OnceLock::new();
    F.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("dataset-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let files = CASES
            .iter()
            .map(|(id, hs, tp, dir_deg, seed)| {
                simulated_and_fused(&dir, &case(id, *hs, *tp, *dir_deg, 50.0, *seed))
            })
            .collect();
        (dir, files)
    })
}

fn options(stride: f64) -> BuildOptions {
    BuildOptions {
        window: WindowOptions {
            spec: WindowSpec::new(40.0, stride, 20.0).unwrap(),
            keep_unlabelled: false,
        },
        force: true,
        ..BuildOptions::default()
    }
}

fn quiet(_: &FileOutcome) {}

fn strs(df: &DataFrame, c: &str) -> Vec<Option<String>> {
    df.column(c)
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|s| s.map(str::to_string))
        .collect()
}

fn f64s(df: &DataFrame, c: &str) -> Vec<Option<f64>> {
    df.column(c).unwrap().f64().unwrap().iter().collect()
}

fn u8s(df: &DataFrame, c: &str) -> Vec<Option<u8>> {
    df.column(c).unwrap().u8().unwrap().iter().collect()
}

fn lists(df: &DataFrame, c: &str) -> Vec<Option<Vec<f32>>> {
    df.column(c)
        .unwrap()
        .list()
        .unwrap()
        .amortized_iter()
        .map(|s| s.map(|s| s.as_ref().f32().unwrap().no_null_iter().collect()))
        .collect()
}

#[test]
fn windows_carry_their_labels_traces_and_the_fused_signal() {
    let (dir, files) = fixture();
    let out = dir.join("labels.parquet");
    let s = build_dataset(files, &out, &options(5.0), &quiet).unwrap();
    // 50 s at 20 Hz, 40-s windows every 5 s: floor((50 − 40)/5) + 1 = 3 per case.
    assert_eq!(s.metadata.rows, 18);
    assert!(s.metadata.skipped.is_empty(), "{:?}", s.metadata.skipped);
    let (df, meta) = read_table(&out).unwrap();
    let meta = meta.unwrap();
    assert_eq!(df.height(), 18);
    assert_eq!(meta["window_samples"], 800);
    // The default channels are the built-in model's: the six CO accelerations.
    assert_eq!(
        meta["channels"],
        serde_json::json!([
            "linear_x",
            "linear_y",
            "linear_z",
            "angular_x",
            "angular_y",
            "angular_z"
        ])
    );
    assert_eq!(meta["format_version"], 1);
    assert_eq!(meta["split"]["by"], "case");
    assert_eq!(meta["dataset_sha256"].as_str().unwrap().len(), 64);
    let ids = strs(&df, "window_id");
    assert_eq!(
        ids.iter().collect::<BTreeSet<_>>().len(),
        18,
        "window ids are unique"
    );
    let case_ids = strs(&df, "case_id");
    let (hs, tp, dir_deg) = (f64s(&df, "hs_m"), f64s(&df, "tp_s"), f64s(&df, "direction_deg"));
    let (sector, sea_state) = (u8s(&df, "sector"), u8s(&df, "sea_state"));
    let starts = f64s(&df, "window_start_s");
    let seeds: Vec<Option<u64>> = df.column("seed").unwrap().u64().unwrap().iter().collect();
    let onehot = lists(&df, "sector_onehot");
    let split = strs(&df, "split");
    let mut side: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for i in 0..18 {
        let id = case_ids[i].clone().unwrap();
        let &(_, h, t, d, seed) = CASES.iter().find(|c| c.0 == id).unwrap();
        assert_eq!(hs[i], Some(h), "{id}");
        assert_eq!(tp[i], Some(t));
        assert_eq!(dir_deg[i], Some(d));
        assert_eq!(sector[i], Some(sector_of(d)));
        assert_eq!(sea_state[i], seastate::simulate::waves::thesis_sea_state(h));
        assert_eq!(seeds[i], Some(seed));
        let v = onehot[i].as_ref().unwrap();
        assert_eq!(v.len(), 12);
        assert_eq!(
            v.iter().position(|x| *x == 1.0),
            Some(usize::from(sector_of(d)) - 1)
        );
        assert_eq!(v.iter().sum::<f32>(), 1.0);
        let k: usize = ids[i]
            .as_ref()
            .unwrap()
            .rsplit('#')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(starts[i], Some(5.0 * k as f64), "{id}");
        side.entry(id).or_default().insert(split[i].clone().unwrap());
    }
    assert!(
        side.values().all(|s| s.len() == 1),
        "a case on two sides: {side:?}"
    );
    for (c, want) in [
        ("origin", "simulation"),
        ("kind", "irregular"),
        ("spectrum", "ittc"),
    ] {
        assert!(strs(&df, c).iter().all(|v| v.as_deref() == Some(want)), "{c}");
    }
    assert!(f64s(&df, "sample_rate_hz").iter().all(|r| *r == Some(20.0)));
    for c in meta["channels"].as_array().unwrap() {
        let c = c.as_str().unwrap();
        assert!(
            lists(&df, c).iter().all(|v| v.as_ref().unwrap().len() == 800),
            "{c}"
        );
    }

    // The heave column of ss3-beam#1 against the fused file's own samples from 5 s on, every
    // fifth: the anti-alias low-pass passes the wave band (< 3 Hz) to 1e-7 and shifts nothing,
    // so what differs is the fused heave's content above 3 Hz (the five wave components lie
    // below 3 ωp ≈ 2.5 Hz; the hull adds little above): under 0.1 % RMS (2e-6 measured).
    let row = ids
        .iter()
        .position(|x| x.as_deref() == Some("ss3-beam#1"))
        .unwrap();
    let heave = lists(&df, "linear_z")[row].clone().unwrap();
    let fused: Vec<f64> = Recording::open(dir.join("ss3-beam.mcap"))
        .unwrap()
        .read_typed::<BodyAcceleration>("/co/acceleration", (None, None))
        .unwrap()
        .iter()
        .map(|m| m.message.linear.z)
        .collect();
    let (mut num, mut den) = (0.0, 0.0);
    for (k, h) in heave.iter().enumerate() {
        let f = fused[500 + 5 * k];
        num += (f64::from(*h) - f).powi(2);
        den += f * f;
    }
    let e = (num / den).sqrt();
    println!(
        "heave after resampling vs fused at 100 Hz: {:.4} % RMS",
        e * 100.0
    );
    assert!(e < 1e-3, "{e}");

    // Normalisation statistics are those of the training rows.
    let train: Vec<usize> = (0..18)
        .filter(|&i| split[i].as_deref() == Some("train"))
        .collect();
    let (mut sum, mut n) = (0.0, 0.0);
    for &i in &train {
        for x in lists(&df, "linear_z")[i].as_ref().unwrap() {
            sum += f64::from(*x);
            n += 1.0;
        }
    }
    let mean = meta["normalisation"]["linear_z"]["mean"].as_f64().unwrap();
    assert!(
        (mean - sum / n).abs() < 1e-9 * (1.0 + mean.abs()),
        "{mean} vs {}",
        sum / n
    );
}

#[test]
fn the_same_inputs_give_the_same_dataset_whatever_the_order_and_cores() {
    let (dir, files) = fixture();
    let a = build_dataset(files, &dir.join("order-a.parquet"), &options(10.0), &quiet).unwrap();
    let mut reversed = files.clone();
    reversed.reverse();
    let one_core = BuildOptions {
        jobs: 1,
        ..options(10.0)
    };
    let b = build_dataset(&reversed, &dir.join("order-b.parquet"), &one_core, &quiet).unwrap();
    assert_eq!(a.metadata.dataset_sha256, b.metadata.dataset_sha256);
    let seeded = BuildOptions {
        seed: 99,
        ..options(10.0)
    };
    let c = build_dataset(files, &dir.join("order-c.parquet"), &seeded, &quiet).unwrap();
    assert_eq!(c.metadata.rows, a.metadata.rows);
}

#[test]
fn filters_and_balancing_select_windows_by_label() {
    let (dir, files) = fixture();
    let mut o = options(5.0);
    o.filters.sea_states = Some([3u8].into());
    let s = build_dataset(files, &dir.join("ss3.parquet"), &o, &quiet).unwrap();
    // Two sea-state-3 cases, three windows each; the other twelve windows filtered out.
    assert_eq!(s.metadata.rows, 6);
    assert_eq!(s.metadata.dropped_windows["left out by a filter"], 12);
    let mut o = options(5.0);
    o.filters.hs_m = Some((0.04, 0.08));
    o.filters.tp_s = Some((1.1, 1.4));
    let s = build_dataset(files, &dir.join("range.parquet"), &o, &quiet).unwrap();
    assert_eq!(s.metadata.rows, 9, "ss3-beam, ss4-following, ss3-quartering");
    // Balancing: every sector holds one case of three windows already.
    let mut o = options(5.0);
    o.balance_sectors = true;
    let s = build_dataset(files, &dir.join("balanced.parquet"), &o, &quiet).unwrap();
    assert_eq!(s.metadata.rows, 18);
}

/// A folder of good and bad recordings: two good, one unfused, one unlabelled, one short, one
/// fused at 10 Hz, one that is not MCAP.
fn bad_batch() -> (PathBuf, Vec<PathBuf>) {
    let (fixture_dir, files) = fixture();
    let dir = fixture_dir.join("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let raw = simulate(&dir, &case("unfused", 0.05, 1.2, 60.0, 50.0, 11));
    let unlabelled = copy_without(&files[0], &dir.join("unlabelled.mcap"), &["/sea_state/truth"]);
    let short = simulated_and_fused(&dir, &case("short", 0.05, 1.2, 60.0, 20.0, 12));
    let slow_raw = simulate(&dir, &case("slow", 0.05, 1.2, 60.0, 50.0, 13));
    let slow = fuse(&slow_raw, &dir.join("slow.mcap"), Some(10.0));
    std::fs::remove_file(slow_raw).unwrap();
    let text = dir.join("notes.mcap");
    std::fs::write(&text, "not a recording\n").unwrap();
    let inputs = vec![
        files[0].clone(),
        files[1].clone(),
        raw,
        unlabelled,
        short,
        slow,
        text,
    ];
    (dir, inputs)
}

#[test]
fn bad_inputs_are_reported_the_rest_goes_on_and_skips_are_counted_by_reason() {
    let (dir, inputs) = bad_batch();
    let s = build_dataset(&inputs, &dir.join("lib.parquet"), &options(40.0), &quiet).unwrap();
    assert_eq!(s.metadata.rows, 2, "one window from each good case");
    let want: BTreeMap<String, usize> = [
        ("no /co/acceleration: the recording is not fused", 1),
        ("no label (/sea_state/truth)", 1),
        ("shorter than one window", 1),
        ("sample rate below the dataset rate", 1),
        ("not an MCAP recording", 1),
    ]
    .iter()
    .map(|(k, v)| (k.to_string(), *v))
    .collect();
    assert_eq!(s.metadata.skipped, want);
    assert_eq!(
        s.failed(),
        3,
        "unfused, slow and not MCAP are faults; unlabelled and short are policy"
    );

    // The command line: one line per bad input, the summary, exit code 1, the table written.
    let out = dir.join("cli.parquet");
    let mut a = vec!["dataset".to_string(), "build".into()];
    a.extend(args(&inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>()));
    a.extend(["-o".into(), out.display().to_string(), "--force".into()]);
    let o = common::seastate(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let err = common::stderr(&o);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{err}");
    for want in [
        "unfused-raw.mcap: no /co/acceleration: the recording is not fused (run `seastate fuse` first or use --fuse)",
        "unlabelled.mcap: skipped: no label (/sea_state/truth) (use --keep-unlabelled to keep its windows)",
        "short.mcap: skipped: shorter than one window: the longest stretch without a gap is 401 samples at 20 Hz, a window needs 800",
        "slow.mcap: sample rate below the dataset rate: 10.000 Hz is slower than the dataset's 20 Hz (choose --rate 10 or lower)",
        "notes.mcap: not an MCAP recording",
        "seastate: 3 of 7 recordings failed",
    ] {
        assert!(err.contains(want), "{want:?} not in:\n{err}");
    }
    assert!(
        stdout.contains("2 windows of 2 cases from 7 recordings"),
        "{stdout}"
    );
    assert!(stdout.contains("skipped 5 recordings: "), "{stdout}");
    assert_eq!(read_table(&out).unwrap().0.height(), 2);

    // --fuse fuses the unfused one in memory; --keep-unlabelled keeps the unlabelled copy,
    // whose window repeats ss2-head's sample for sample and is dropped as a duplicate (the
    // labelled one wins).
    let mut o = options(40.0);
    o.source.fuse = true;
    o.window.keep_unlabelled = true;
    let s = build_dataset(&inputs, &dir.join("fused.parquet"), &o, &quiet).unwrap();
    assert_eq!(s.metadata.fused_on_the_fly, 1);
    assert_eq!(s.metadata.rows, 3);
    assert_eq!(s.metadata.dropped_windows["duplicate of an earlier window"], 1);
    assert!(!s.metadata.skipped.contains_key("no label (/sea_state/truth)"));

    // A recording whose acceleration message breaks its schema (and has no label: kept, so that
    // its signal is read): unreadable, said once with the path in front and the reader's
    // detail after it.
    let broken = dir.join("broken.mcap");
    common::write_unchecked_message(
        &broken,
        "seastate.BodyAcceleration",
        "/co/acceleration",
        br#"{"timestamp":{"sec":0,"nsec":0},"frame_id":"body","linear":"fast"}"#,
    );
    let o = common::seastate(&[
        "dataset",
        "build",
        inputs[0].to_str().unwrap(),
        broken.to_str().unwrap(),
        "-o",
        dir.join("broken.parquet").to_str().unwrap(),
        "--force",
        "--keep-unlabelled",
    ]);
    let err = common::stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let line = err.lines().find(|l| l.contains("broken.mcap")).unwrap();
    assert!(
        line.contains("broken.mcap: unreadable recording: topic /co/acceleration, message 0"),
        "{line}"
    );
    assert_eq!(line.matches("broken.mcap").count(), 1, "{line}");

    // Nothing usable at all: an error, and no file.
    let none = dir.join("none.parquet");
    let e = build_dataset(&inputs[5..], &none, &options(40.0), &quiet).unwrap_err();
    assert!(e.to_string().starts_with("no windows left to write"), "{e}");
    assert!(!none.exists());
}

#[test]
fn unlabelled_windows_are_kept_with_null_labels_and_no_split_when_asked() {
    let (dir, files) = fixture();
    let u = copy_without(
        &files[4],
        &dir.join("unlabelled-only.mcap"),
        &["/sea_state/truth"],
    );
    let mut o = options(40.0);
    o.window.keep_unlabelled = true;
    let s = build_dataset(&[u], &dir.join("unlabelled.parquet"), &o, &quiet).unwrap();
    assert_eq!(s.metadata.rows, 1);
    let (df, _) = read_table(&dir.join("unlabelled.parquet")).unwrap();
    assert_eq!(f64s(&df, "hs_m"), [None]);
    assert_eq!(u8s(&df, "sector"), [None]);
    assert_eq!(strs(&df, "split"), [None]);
    assert_eq!(strs(&df, "kind"), [None]);
    assert_eq!(lists(&df, "sector_onehot"), [None]);
    assert_eq!(strs(&df, "origin"), [Some("simulation".into())], "from case.json");
    assert_eq!(strs(&df, "case_id"), [Some("ss1-port".into())]);
}

fn estimate(start_s: f64, length_s: f64, hs: f64, tp: f64, sector: u8, p: f64) -> SeaStateEstimate {
    let mut probs = [(1.0 - p) / 11.0; 12];
    probs[usize::from(sector - 1)] = p;
    let ns = |s: f64| Time::from_nanos((s * 1e9).round() as u64);
    SeaStateEstimate {
        timestamp: ns(start_s + length_s),
        window_start: ns(start_s),
        window_end: ns(start_s + length_s),
        hs,
        tp,
        sector,
        sector_probabilities: probs,
        direction_deg: None,
        horizon_s: None,
        hs_log_std: None,
        hs_interval_90: None,
        tp_log_std: None,
        tp_interval_90: None,
        in_domain: None,
        flags: Vec::new(),
        model: ModelId {
            name: "cnn-test".into(),
            sha256: "0123".into(),
        },
    }
}

/// A copy of `input` with `/sea_state/estimate` messages added.
fn annotate(input: &Path, output: &Path, estimates: &[SeaStateEstimate]) -> PathBuf {
    let rec = Recording::open(input).unwrap();
    let mut w = RecordingWriter::create(output, &WriterOptions::stage("annotate").force(true)).unwrap();
    let ch = w.channel::<SeaStateEstimate>("/sea_state/estimate").unwrap();
    copy_recording(&rec, &mut w, &[]).unwrap();
    for e in estimates {
        w.write(ch, e.timestamp.nanos(), e).unwrap();
    }
    w.finish().unwrap();
    output.to_path_buf()
}

#[test]
fn curation_picks_wrong_and_unsure_windows_with_their_samples() {
    let (dir, files) = fixture();
    // ss3-beam: Hs 0.05, Tp 1.2, sector 4. Right; Hs 50 % off; wrong sector; a 20-s window.
    let labelled = annotate(
        &files[1],
        &dir.join("annotated.mcap"),
        &[
            estimate(0.0, 40.0, 0.052, 1.18, 4, 0.9),
            estimate(5.0, 40.0, 0.075, 1.2, 4, 0.9),
            estimate(10.0, 40.0, 0.05, 1.2, 5, 0.6),
            estimate(0.0, 20.0, 0.2, 3.0, 1, 0.9),
        ],
    );
    // ss2-head without its label: sure at 0 s, unsure at 10 s.
    let bare = copy_without(&files[0], &dir.join("bare.mcap"), &["/sea_state/truth"]);
    let unlabelled = annotate(
        &bare,
        &dir.join("annotated-unlabelled.mcap"),
        &[
            estimate(0.0, 40.0, 0.03, 1.0, 7, 0.8),
            estimate(10.0, 40.0, 0.03, 1.0, 7, 0.25),
        ],
    );
    let plain = files[2].clone();
    let out = dir.join("picks.parquet");
    let o = CurateOptions {
        build: options(5.0),
        criteria: Criteria::default(),
        limit: None,
    };
    let s = curate(&[labelled, unlabelled, plain], &out, &o, &quiet).unwrap();
    assert_eq!(s.metadata.rows, 3);
    assert_eq!(s.metadata.skipped["no /sea_state/estimate: annotate it first"], 1);
    assert_eq!(
        s.metadata.dropped_windows["estimate window length differs from the dataset's"],
        1
    );
    let c = s.metadata.curation.as_ref().unwrap();
    assert_eq!((c.estimates, c.picked), (6, 3));
    let (df, _) = read_table(&out).unwrap();
    let reasons = strs(&df, "pick_reasons");
    let starts = f64s(&df, "window_start_s");
    let cases = strs(&df, "case_id");
    let picks: BTreeSet<(String, i64, String)> = (0..3)
        .map(|i| {
            (
                cases[i].clone().unwrap(),
                starts[i].unwrap().round() as i64,
                reasons[i].clone().unwrap(),
            )
        })
        .collect();
    let want: BTreeSet<(String, i64, String)> = [
        ("ss2-head", 10, "uncertain"),
        ("ss3-beam", 5, "hs"),
        ("ss3-beam", 10, "sector"),
    ]
    .iter()
    .map(|(a, b, c)| (a.to_string(), *b, c.to_string()))
    .collect();
    assert_eq!(picks, want);
    // The unlabelled pick has no label and no split; the labelled ones do.
    let unsure = cases
        .iter()
        .position(|c| c.as_deref() == Some("ss2-head"))
        .unwrap();
    assert_eq!(f64s(&df, "hs_m")[unsure], None);
    assert_eq!(strs(&df, "split")[unsure], None);
    assert!((f64s(&df, "estimate_max_probability")[unsure].unwrap() - 0.25).abs() < 1e-12);
    // The picked samples are the dataset's window at the same start.
    let built = dir.join("for-curation.parquet");
    build_dataset(&files[1..2], &built, &options(5.0), &quiet).unwrap();
    let (b, _) = read_table(&built).unwrap();
    let by_start = |df: &DataFrame, case: &str, start: f64| {
        let (c, s) = (strs(df, "case_id"), f64s(df, "window_start_s"));
        let i = (0..df.height())
            .find(|&i| c[i].as_deref() == Some(case) && (s[i].unwrap() - start).abs() < 1e-9)
            .unwrap();
        lists(df, "angular_x")[i].clone().unwrap()
    };
    assert_eq!(by_start(&df, "ss3-beam", 5.0), by_start(&b, "ss3-beam", 5.0));
    // A limit keeps the worst: the Hs pick (score 2.5) over the sector pick and the unsure one.
    let o = CurateOptions { limit: Some(1), ..o };
    let s = curate(
        &[dir.join("annotated.mcap"), dir.join("annotated-unlabelled.mcap")],
        &dir.join("worst.parquet"),
        &o,
        &quiet,
    )
    .unwrap();
    assert_eq!(s.metadata.rows, 1);
    let (w, _) = read_table(&dir.join("worst.parquet")).unwrap();
    assert_eq!(strs(&w, "pick_reasons"), [Some("hs".into())]);
}

#[test]
fn stats_reports_counts_checks_and_writes_readable_histograms() {
    let (dir, files) = fixture();
    let table = dir.join("for-stats.parquet");
    build_dataset(files, &table, &options(5.0), &quiet).unwrap();
    let png = dir.join("png");
    let o = common::seastate(&[
        "dataset",
        "stats",
        table.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}\n{}", common::stderr(&o));
    for want in [
        "rows: 18",
        "sector 7",
        "sea state 3",
        "dataset_sha256",
        "matches the content",
        "no NaN or infinite values",
    ] {
        assert!(out.contains(want), "{want:?} not in:\n{out}");
    }
    for name in ["hs", "tp", "direction", "sector", "splits"] {
        let bytes = std::fs::read(png.join(format!("for-stats-{name}.png"))).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{name}");
    }
    // A table whose content no longer matches its hash fails the check.
    let (mut df, meta) = read_table(&table).unwrap();
    let hs: Vec<Option<f64>> = f64s(&df, "hs_m").iter().map(|v| v.map(|x| x * 2.0)).collect();
    df.replace("hs_m", Column::new("hs_m".into(), hs)).unwrap();
    let tampered = dir.join("tampered.parquet");
    let kv = KeyValueMetadata::from_static(vec![("seastate.dataset".to_string(), meta.unwrap().to_string())]);
    ParquetWriter::new(std::fs::File::create(&tampered).unwrap())
        .with_key_value_metadata(Some(kv))
        .finish(&mut df)
        .unwrap();
    let o = common::seastate(&["dataset", "stats", tampered.to_str().unwrap(), "--no-png"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stdout).contains("does NOT match"));
}

#[test]
fn bad_options_are_refused_in_one_line() {
    let (_, files) = fixture();
    let f = files[0].to_str().unwrap();
    for (extra, want) in [
        (vec!["--channels", "heave"], "unknown channel \"heave\""),
        (vec!["--window", "40.01"], "not a whole number of samples"),
        (vec!["--split", "0.5,0.5,0.5"], "adding up to 1"),
        (vec!["--hs", "0.05"], "MIN:MAX"),
        (vec!["--sector", "13"], "from 1 to 12"),
        (vec!["--origin", "tank"], "use simulation or lab"),
    ] {
        let mut a = vec!["dataset", "build", f, "-o", "/tmp/never.parquet"];
        a.extend(extra);
        let o = common::seastate(&a);
        let e = common::stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(
            e.starts_with("seastate: error: ") && e.contains(want),
            "{want:?} not in {e}"
        );
        assert_eq!(e.lines().count(), 1, "{e}");
    }
}

#[test]
fn json_output_is_one_object_with_the_metadata_and_the_failures() {
    // `--json`: one object on stdout, the metadata the Parquet file holds, and each input that
    // failed with its reason; the exit code still says a file failed.
    let (_, files) = fixture();
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("not-a-recording.mcap");
    std::fs::write(&bad, b"nothing here").unwrap();
    let out = dir.path().join("t.parquet");
    let mut args = vec!["dataset", "build", "--json", "-o", out.to_str().unwrap()];
    args.extend(files.iter().map(|f| f.to_str().unwrap()));
    args.push(bad.to_str().unwrap());
    let o = common::seastate(&args);
    assert_eq!(o.status.code(), Some(1), "{}", common::stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let (table, _) = seastate::dataset::table::read_table(&out).unwrap();
    assert_eq!(v["metadata"]["rows"].as_u64().unwrap() as usize, table.height());
    assert_eq!(v["metadata"]["sources"].as_u64(), Some(files.len() as u64 + 1));
    let failed = v["failed"].as_array().unwrap();
    assert_eq!(failed.len(), 1, "{v}");
    assert!(failed[0]["input"]
        .as_str()
        .unwrap()
        .ends_with("not-a-recording.mcap"));
    assert!(!failed[0]["error"].as_str().unwrap().is_empty());
}

/// Builds shard k of `n` of `inputs` (those at i with i mod n = k − 1, as `--shard`).
fn shard_tables(inputs: &[PathBuf], n: usize, opts: &BuildOptions, dir: &Path, name: &str) -> Vec<PathBuf> {
    (1..=n)
        .map(|k| {
            let share: Vec<PathBuf> = inputs
                .iter()
                .enumerate()
                .filter(|(i, _)| i % n == k - 1)
                .map(|(_, p)| p.clone())
                .collect();
            let out = dir.join(format!("{name}-{k}-of-{n}.parquet"));
            let o = BuildOptions {
                shard: Some(Shard { k, n }),
                ..opts.clone()
            };
            let s = build_dataset(&share, &out, &o, &quiet).unwrap();
            assert_eq!(s.metadata.shard, Some(Shard { k, n }));
            assert_eq!(
                s.metadata.rows_by_split.keys().collect::<Vec<_>>(),
                ["none"],
                "no split in a shard"
            );
            out
        })
        .collect()
}

fn windows_of(path: &Path) -> Vec<seastate::dataset::Window> {
    let channels = seastate::dataset::Channel::names(seastate::dataset::Channel::DEFAULT);
    read_windows(path, &channels).unwrap().0
}

#[test]
fn shards_merge_into_the_table_of_one_build() {
    // The six cases, one of them twice under another file name (a repeat that only the merge
    // sees when the two copies fall in different shards), balanced by sector, cut every 5 s.
    let (dir, files) = fixture();
    let dir = dir.join("shards");
    std::fs::create_dir_all(&dir).unwrap();
    let mut inputs = files.clone();
    inputs.push(copy_without(&files[1], &dir.join("ss3-beam-again.mcap"), &[]));
    let opts = BuildOptions {
        balance_sectors: true,
        ..options(5.0)
    };
    let whole = build_dataset(&inputs, &dir.join("whole.parquet"), &opts, &quiet).unwrap();
    assert!(
        whole.metadata.dropped_windows["duplicate of an earlier window"] > 0,
        "{:?}",
        whole.metadata.dropped_windows
    );
    for n in [2, 3] {
        let mut tables = shard_tables(&inputs, n, &opts, &dir, "build");
        tables.reverse();
        let out = dir.join(format!("merged-{n}.parquet"));
        let merged = merge_shards(&tables, &out, true).unwrap();
        assert_eq!(
            serde_json::to_value(&merged.metadata).unwrap(),
            serde_json::to_value(&whole.metadata).unwrap(),
            "{n} shards"
        );
        assert_eq!(
            windows_of(&out),
            windows_of(&dir.join("whole.parquet")),
            "{n} shards"
        );
    }
    // What does not merge, in one line each.
    let tables = shard_tables(&inputs, 3, &opts, &dir, "again");
    let e = merge_shards(&tables[..2], &dir.join("x.parquet"), true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("shard 3/3 is missing"), "{e}");
    let e = merge_shards(
        &[
            tables[0].clone(),
            tables[0].clone(),
            tables[1].clone(),
            tables[2].clone(),
        ],
        &dir.join("x.parquet"),
        true,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("shard 1/3 is given twice"), "{e}");
    let other = shard_tables(&inputs, 3, &options(10.0), &dir, "stride10");
    let e = merge_shards(
        &[tables[0].clone(), other[1].clone(), tables[2].clone()],
        &dir.join("x.parquet"),
        true,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("stride10-2-of-3.parquet") && e.contains("stride_s is 10"),
        "{e}"
    );
    let e = merge_shards(&[dir.join("whole.parquet")], &dir.join("x.parquet"), true)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("whole.parquet") && e.contains("not a shard table"),
        "{e}"
    );
    // Merging replaces nothing without force.
    let e = merge_shards(&tables, &dir.join("whole.parquet"), false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("exists"), "{e}");
}

#[test]
fn curated_shards_merge_into_the_n_worst_of_all() {
    // Two annotated recordings whose picks interleave in score, cut into shards of one file
    // each: the merge's three worst are the three worst of the whole.
    let (dir, files) = fixture();
    let dir = dir.join("curated-shards");
    std::fs::create_dir_all(&dir).unwrap();
    let beam = annotate(
        &files[1],
        &dir.join("beam.mcap"),
        &[
            estimate(0.0, 40.0, 0.075, 1.2, 4, 0.9),
            estimate(5.0, 40.0, 0.065, 1.2, 4, 0.9),
            estimate(10.0, 40.0, 0.05, 1.2, 5, 0.6),
        ],
    );
    let following = annotate(
        &files[2],
        &dir.join("following.mcap"),
        &[
            estimate(0.0, 40.0, 0.12, 1.3, 1, 0.9),
            estimate(5.0, 40.0, 0.095, 1.3, 1, 0.9),
            estimate(10.0, 40.0, 0.07, 1.8, 1, 0.9),
        ],
    );
    let inputs = [beam, following];
    let o = CurateOptions {
        build: options(5.0),
        criteria: Criteria::default(),
        limit: Some(3),
    };
    let whole = curate(&inputs, &dir.join("whole.parquet"), &o, &quiet).unwrap();
    assert_eq!(whole.metadata.rows, 3);
    let tables: Vec<PathBuf> = (1..=2)
        .map(|k| {
            let out = dir.join(format!("picks-{k}-of-2.parquet"));
            let share = CurateOptions {
                build: BuildOptions {
                    shard: Some(Shard { k, n: 2 }),
                    ..o.build.clone()
                },
                ..o.clone()
            };
            curate(&inputs[k - 1..k], &out, &share, &quiet).unwrap();
            out
        })
        .collect();
    let merged = merge_shards(&tables, &dir.join("merged.parquet"), true).unwrap();
    assert_eq!(
        serde_json::to_value(&merged.metadata).unwrap(),
        serde_json::to_value(&whole.metadata).unwrap()
    );
    assert_eq!(
        windows_of(&dir.join("merged.parquet")),
        windows_of(&dir.join("whole.parquet"))
    );
}

#[test]
fn dataset_build_takes_shards_and_merge_completes_them_on_the_command_line() {
    let (_, files) = fixture();
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str], out: &Path| -> serde_json::Value {
        let mut args = vec![
            "dataset",
            "build",
            "--json",
            "--stride",
            "10",
            "-o",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        args.extend(files.iter().map(|f| f.to_str().unwrap()));
        let o = common::seastate(&args);
        assert!(o.status.success(), "{}", common::stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let whole = run(&[], &dir.path().join("whole.parquet"));
    let mut tables = Vec::new();
    for k in 1..=2 {
        let out = dir.path().join(format!("t-{k}-of-2.parquet"));
        let v = run(&["--shard", &format!("{k}/2")], &out);
        assert_eq!(v["metadata"]["sources"], 3, "every other input");
        tables.push(out);
    }
    let merged = dir.path().join("merged.parquet");
    let mut args = vec!["dataset", "merge", "--json", "-o", merged.to_str().unwrap()];
    args.extend(tables.iter().map(|t| t.to_str().unwrap()));
    let o = common::seastate(&args);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["metadata"], whole["metadata"]);
    // A shard table is no training table: merging one alone is refused by name.
    let o = common::seastate(&[
        "dataset",
        "merge",
        tables[0].to_str().unwrap(),
        "-o",
        dir.path().join("x.parquet").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        common::stderr(&o).contains("shard 2/2 is missing"),
        "{}",
        common::stderr(&o)
    );
}
