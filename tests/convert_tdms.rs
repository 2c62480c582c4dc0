//! The TDMS reader against the reference reader npTDMS (PyPI, pinned in
//! `tests/interop/requirements.txt`): the lab's LabVIEW files, files built by the test writer
//! (interleaved, big-endian, several segments and chunks, an incomplete final segment) and files
//! written by npTDMS itself. `tests/interop/dump_tdms.py` prints what npTDMS reads; every value
//! and property must be the same, floats bit for bit.

use crate::common;
use crate::tdms_writer;

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::{json, Value as Json};

use seastate::convert::tdms::{
    parse_tdms, read_tdms_file, Channel, ChannelData, Property, TdmsFile, Timestamp,
};
use tdms_writer::{self as w, Endian, Index, Object, Segment, Value};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn lab(name: &str) -> PathBuf {
    repo().join("fixtures/lab/tdms").join(name)
}

use common::{interop_python as python, interop_setup as setup};

/// What npTDMS reads from `path`.
fn nptdms(path: &Path) -> Json {
    setup();
    let o = Command::new(python())
        .arg(repo().join("tests/interop/dump_tdms.py"))
        .arg(path)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "dump_tdms.py {}: {}",
        path.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn timestamp_json(t: &Timestamp) -> Json {
    json!({"seconds": t.seconds, "fractions": t.fractions, "unix_ns": t.to_unix_nanos() as i64})
}

/// A property as `dump_tdms.py` writes it: npTDMS keeps only int / float of the numeric types.
fn property_json(p: &Property) -> Json {
    let float = |v: f64| json!({"type": "float", "bits": v.to_bits()});
    let int = |v: Json| json!({"type": "int", "value": v});
    match p {
        Property::I8(v) => int(json!(v)),
        Property::I16(v) => int(json!(v)),
        Property::I32(v) => int(json!(v)),
        Property::I64(v) => int(json!(v)),
        Property::U8(v) => int(json!(v)),
        Property::U16(v) => int(json!(v)),
        Property::U32(v) => int(json!(v)),
        Property::U64(v) => int(json!(v)),
        Property::F32(v) => float(f64::from(*v)),
        Property::F64(v) => float(*v),
        Property::String(v) => json!({"type": "string", "value": v}),
        Property::Bool(v) => json!({"type": "bool", "value": v}),
        Property::Timestamp(t) => json!({"type": "timestamp", "value": timestamp_json(t)}),
    }
}

fn properties_json<'a>(props: impl IntoIterator<Item = (&'a String, &'a Property)>) -> Json {
    Json::Object(
        props
            .into_iter()
            .map(|(k, v)| (k.clone(), property_json(v)))
            .collect(),
    )
}

/// A channel's values as `dump_tdms.py` writes them (floats as their bits).
fn data_json(d: &ChannelData) -> Vec<Json> {
    fn all<T>(v: &[T], f: impl Fn(&T) -> Json) -> Vec<Json> {
        v.iter().map(f).collect()
    }
    match d {
        ChannelData::Empty => Vec::new(),
        ChannelData::I8(v) => all(v, |x| json!(x)),
        ChannelData::I16(v) => all(v, |x| json!(x)),
        ChannelData::I32(v) => all(v, |x| json!(x)),
        ChannelData::I64(v) => all(v, |x| json!(x)),
        ChannelData::U8(v) => all(v, |x| json!(x)),
        ChannelData::U16(v) => all(v, |x| json!(x)),
        ChannelData::U32(v) => all(v, |x| json!(x)),
        ChannelData::U64(v) => all(v, |x| json!(x)),
        ChannelData::F32(v) => all(v, |x| json!(x.to_bits())),
        ChannelData::F64(v) => all(v, |x| json!(x.to_bits())),
        ChannelData::Bool(v) => all(v, |x| json!(x)),
        ChannelData::String(v) => all(v, |x| json!(x)),
        ChannelData::Timestamp(v) => all(v, timestamp_json),
    }
}

/// Our waveform times against npTDMS's `time_track`. npTDMS converts the start time to ns through
/// a float division and truncates `offset + k·increment` (from `numpy.linspace`) to whole ns, where
/// ours takes the exact start and rounds: the two may differ by up to 2 ns, no more.
fn check_times(what: &str, ours: &Channel, theirs: &Json) {
    let Some(theirs) = theirs.as_array() else {
        // npTDMS has no time track without wf_start_offset; ours then takes the offset as 0.
        assert!(
            ours.waveform_time_ns().is_none() || !ours.properties.contains_key("wf_start_offset"),
            "{what}: npTDMS has no time track"
        );
        return;
    };
    let mine = ours
        .waveform_time_ns()
        .unwrap_or_else(|| panic!("{what}: npTDMS has a time track, we have none"));
    assert_eq!(mine.len(), theirs.len(), "{what}: number of times");
    for (k, (a, b)) in mine.iter().zip(theirs).enumerate() {
        let b = b.as_i64().unwrap() as i128;
        assert!((a - b).abs() <= 2, "{what}: time {k}: ours {a}, npTDMS {b}");
    }
}

/// Compares everything we read from `path` with what npTDMS reads. With `prefix`, a channel's
/// values may be a prefix of npTDMS's (npTDMS also reads what it can of a partial last chunk;
/// we read whole chunks only).
fn compare(path: &Path, ours: &TdmsFile, prefix: bool) {
    let theirs = nptdms(path);
    let what = path.display();
    assert_eq!(
        properties_json(&ours.properties),
        theirs["properties"],
        "{what}: file properties"
    );
    let groups = theirs["groups"].as_array().unwrap();
    let names =
        |v: &[Json]| -> Vec<String> { v.iter().map(|g| g["name"].as_str().unwrap().to_owned()).collect() };
    let our_groups: Vec<_> = ours.groups.iter().map(|g| g.name.clone()).collect();
    assert_eq!(our_groups, names(groups), "{what}: groups");
    for (g, tg) in ours.groups.iter().zip(groups) {
        assert_eq!(
            properties_json(&g.properties),
            tg["properties"],
            "{what}: group {}",
            g.name
        );
        let channels = tg["channels"].as_array().unwrap();
        let our_channels: Vec<_> = g.channels.iter().map(|c| c.name.clone()).collect();
        assert_eq!(our_channels, names(channels), "{what}: channels of {}", g.name);
        for (c, tc) in g.channels.iter().zip(channels) {
            let what = format!("{what}: /'{}'/'{}'", g.name, c.name);
            assert_eq!(properties_json(&c.properties), tc["properties"], "{what}");
            assert_eq!(json!(c.data.type_name()), tc["type"], "{what}: type");
            let data = data_json(&c.data);
            let want = tc["data"].as_array().unwrap();
            if prefix {
                assert!(data.len() <= want.len(), "{what}: more values than npTDMS");
                assert_eq!(data[..], want[..data.len()], "{what}: values");
            } else {
                assert_eq!(data.len(), want.len(), "{what}: number of values");
                assert_eq!(&data, want, "{what}: values");
                check_times(&what, c, &tc["time_ns"]);
            }
        }
    }
}

#[test]
fn lab_samples_read_as_nptdms_reads_them() {
    for name in ["raw_timestamps.tdms", "big_endian.tdms"] {
        let path = lab(name);
        let ours = read_tdms_file(&path).unwrap();
        assert!(ours.warnings.is_empty(), "{name}: {:?}", ours.warnings);
        compare(&path, &ours, false);
    }
}

#[test]
fn lab_samples_hand_picked_values() {
    // Values as npTDMS 1.13.0 reads them.
    let f = read_tdms_file(&lab("raw_timestamps.tdms")).unwrap();
    assert_eq!(f.properties["name"], Property::String("raw_timestamps".into()));
    let c = f.channel("Untitled", "Untitled").unwrap();
    let v = c.values_f64().unwrap();
    assert_eq!(v.len(), 128);
    assert_eq!(v[0], 0.0);
    assert_eq!(v[1], 0.049067674327418015);
    assert_eq!(v[127], -0.04906767432741799);
    assert_eq!(v[127].to_bits(), 0xbfa9_1f65_f10d_d810);
    assert_eq!(c.properties["wf_increment"], Property::F64(0.001));
    assert_eq!(c.properties["wf_samples"], Property::I32(128));
    assert_eq!(
        c.properties["wf_start_time"],
        Property::Timestamp(Timestamp {
            seconds: 3_788_905_723,
            fractions: 1_265_713_805_430_620_160
        })
    );
    // npTDMS time_track(absolute_time=True, accuracy="ns") at 0, 1 and 127.
    let t = c.waveform_time_ns().unwrap();
    assert_eq!(
        [t[0], t[1], t[127]],
        [
            1_706_060_923_068_614_482,
            1_706_060_923_069_614_482,
            1_706_060_923_195_614_482
        ]
    );

    let f = read_tdms_file(&lab("big_endian.tdms")).unwrap();
    assert_eq!(
        f.properties["Title"],
        Property::String("LabVIEW Example (time domain)".into())
    );
    let amp = f.channel("Measured Data", "Amplitude sweep").unwrap();
    let phase = f.channel("Measured Data", "Phase sweep").unwrap();
    let (a, p) = (amp.values_f64().unwrap(), phase.values_f64().unwrap());
    // Seven segments of 500 samples (wf_samples is per segment).
    assert_eq!((a.len(), p.len()), (3500, 3500));
    assert_eq!(amp.properties["wf_samples"], Property::I32(500));
    assert_eq!(amp.properties["wf_increment"], Property::F64(0.001));
    assert_eq!(a[3499], 5.067986572324634);
    assert_eq!(a[3499].to_bits(), 0x4014_459e_45a2_ce47);
    assert_eq!((p[0], p[1]), (0.0, 0.0634175857813252));
    assert_eq!(p[3499].to_bits(), 0x3feb_077d_b22e_685e);
    assert_eq!(
        phase.properties["NI_ExpStartTimeStamp"],
        Property::Timestamp(Timestamp {
            seconds: 3_624_995_089,
            fractions: 15_764_410_690_959_310_848
        })
    );
    assert_eq!(phase.properties["NI_ExpIsRelativeTime"], Property::Bool(true));
    // wf_start_time is the TDMS epoch itself: relative time.
    let t = amp.waveform_time_ns().unwrap();
    assert_eq!(
        [t[0], t[1], t[3499]],
        [
            -2_082_844_800_000_000_000,
            -2_082_844_799_999_000_000,
            -2_082_844_796_501_000_000
        ]
    );
}

/// Files built with the test writer: name, bytes, and whether the last chunk is cut.
fn written_files() -> Vec<(&'static str, Vec<u8>, bool)> {
    let mut files = Vec::new();
    let wave = |o: Object| {
        o.prop("wf_start_time", Value::Time(3_790_000_000, 1 << 62))
            .prop("wf_start_offset", Value::F64(0.0))
            .prop("wf_increment", Value::F64(0.05))
    };
    for (name, toc) in [
        ("interleaved-le.tdms", w::INTERLEAVED),
        ("interleaved-be.tdms", w::INTERLEAVED | w::BIG_ENDIAN),
        ("contiguous-be.tdms", w::BIG_ENDIAN),
    ] {
        let e = Endian::of(toc);
        let n = 4u64;
        let mut raw = Vec::new();
        // Three chunks per segment.
        for chunk in 0..3 {
            let k = |i: u64| (chunk * n + i) as f64;
            let columns = vec![
                (0..n).map(|i| Value::F64((k(i) * 0.3).sin())).collect::<Vec<_>>(),
                (0..n).map(|i| Value::I16(k(i) as i16 - 5)).collect(),
                (0..n)
                    .map(|i| Value::Time(3_790_000_000 + k(i) as i64, u64::MAX - i))
                    .collect(),
                (0..n).map(|i| Value::F32(k(i) as f32 / 3.0)).collect(),
            ];
            if toc & w::INTERLEAVED != 0 {
                raw.extend(w::interleave(e, &columns));
            } else {
                for c in &columns {
                    raw.extend(w::values(e, c));
                }
            }
        }
        let first = Segment::new(toc | w::NEW_OBJ_LIST)
            .objects(vec![
                Object::root().prop("name", Value::Str(name.into())),
                Object::group("Motion").prop("rate", Value::F64(20.0)),
                wave(Object::channel("Motion", "heave").index(Index::of(w::F64, n))),
                Object::channel("Motion", "count").index(Index::of(w::I16, n)),
                Object::channel("Motion", "clock").index(Index::of(w::TIMESTAMP, n)),
                Object::channel("Motion", "pitch").index(Index::of(w::F32, n)),
            ])
            .raw(raw.clone());
        // The same objects again, without metadata, then with "same as previous" indexes.
        let second = Segment::new(toc).raw(raw.clone());
        let third = Segment::new(toc)
            .objects(vec![Object::channel("Motion", "heave")
                .index(Index::Same)
                .prop("wf_increment", Value::F64(0.025))])
            .raw(raw);
        files.push((name, w::file(&[first, second, third]), false));
    }
    // Strings and a new object list in the second segment.
    let e = Endian::Little;
    let notes = ["start", "", "bølge ≈ 0,1 m"];
    let seg1 = Segment::new(w::NEW_OBJ_LIST)
        .objects(vec![
            Object::channel("Log", "note").index(Index::strings(&notes)),
            Object::channel("Log", "level").index(Index::of(w::U32, 3)),
        ])
        .raw(
            [
                w::strings(e, &notes),
                w::values(e, &[Value::U32(1), Value::U32(2), Value::U32(3)]),
            ]
            .concat(),
        );
    let seg2 = Segment::new(w::NEW_OBJ_LIST)
        .objects(vec![
            Object::channel("Log", "level").index(Index::Same),
            Object::channel("Log", "ok").index(Index::of(w::BOOL, 2)),
        ])
        .raw(
            [
                w::values(e, &[Value::U32(4), Value::U32(5), Value::U32(6)]),
                vec![1, 0],
            ]
            .concat(),
        );
    files.push(("strings-new-list.tdms", w::file(&[seg1, seg2]), false));
    // A channel listed with no raw data (0xFFFFFFFF) in a segment that extends the object list:
    // it has no data there nor in the next segment without metadata, then its old index again.
    let ab = |a: &[f64], b: &[i32]| [w::f64s(e, a), w::i32s(e, b)].concat();
    let segs = [
        Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![
                Object::channel("g", "a").index(Index::of(w::F64, 2)),
                Object::channel("g", "b").index(Index::of(w::I32, 1)),
            ])
            .raw(ab(&[1.0, 2.0], &[10])),
        Segment::new(0)
            .objects(vec![Object::channel("g", "b")])
            .raw(ab(&[3.0, 4.0], &[])),
        Segment::new(0).raw(ab(&[5.0, 6.0], &[])),
        Segment::new(0)
            .objects(vec![Object::channel("g", "b").index(Index::Same)])
            .raw(ab(&[7.0, 8.0], &[20])),
    ];
    files.push(("no-data-for-one.tdms", w::file(&segs), false));
    // An incomplete final segment: next-segment offset all ones, two whole chunks.
    let seg1 = Segment::new(w::NEW_OBJ_LIST)
        .objects(vec![wave(
            Object::channel("Motion", "surge").index(Index::of(w::F64, 2)),
        )])
        .raw(w::f64s(e, &[0.5, 1.5]));
    let mut seg2 = Segment::new(0).raw(w::f64s(e, &[2.5, 3.5, 4.5, 5.5]));
    seg2.next_offset = Some(u64::MAX);
    let incomplete = w::file(&[seg1, seg2]);
    files.push(("incomplete-all-ones.tdms", incomplete.clone(), false));
    // …and the same cut in the middle of its second chunk.
    files.push((
        "incomplete-cut.tdms",
        incomplete[..incomplete.len() - 5].to_vec(),
        true,
    ));
    files
}

#[test]
fn files_of_the_test_writer_read_as_nptdms_reads_them() {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes, cut) in written_files() {
        let path = dir.path().join(name);
        std::fs::write(&path, &bytes).unwrap();
        let ours = parse_tdms(&bytes, &path).unwrap_or_else(|e| panic!("{e}"));
        let incomplete = name.starts_with("incomplete");
        assert_eq!(
            !ours.warnings.is_empty(),
            incomplete,
            "{name}: {:?}",
            ours.warnings
        );
        compare(&path, &ours, cut);
    }
    // The cut file: 1 + 1 chunks of surge, the warning says so.
    let (_, bytes, _) = written_files().pop().unwrap();
    let f = parse_tdms(&bytes, Path::new("cut.tdms")).unwrap();
    assert_eq!(
        f.channel("Motion", "surge").unwrap().values_f64().unwrap(),
        [0.5, 1.5, 2.5, 3.5]
    );
    assert!(f.warnings[0].contains("recovered 2 values"), "{:?}", f.warnings);
    let (_, bytes, _) = written_files()
        .into_iter()
        .find(|f| f.0 == "no-data-for-one.tdms")
        .unwrap();
    let f = parse_tdms(&bytes, Path::new("no-data-for-one.tdms")).unwrap();
    assert_eq!(f.channel("g", "a").unwrap().data.len(), 8);
    assert_eq!(f.channel("g", "b").unwrap().data, ChannelData::I32(vec![10, 20]));
}

#[test]
fn files_written_by_nptdms_read_as_nptdms_reads_them() {
    setup();
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(python())
        .arg(repo().join("tests/interop/write_tdms.py"))
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for name in ["nptdms-types.tdms", "nptdms-waveform-4712.tdms"] {
        let path = dir.path().join(name);
        let ours = read_tdms_file(&path).unwrap();
        assert!(ours.warnings.is_empty(), "{name}: {:?}", ours.warnings);
        compare(&path, &ours, false);
    }
    let ours = read_tdms_file(&dir.path().join("nptdms-types.tdms")).unwrap();
    // Three segments; the third has only float64, notes and the new group's channel.
    assert_eq!(ours.channel("Rig", "int8").unwrap().data.len(), 10);
    assert_eq!(ours.channel("Rig", "float64").unwrap().data.len(), 12);
    assert_eq!(ours.channel("Rig", "notes").unwrap().data.len(), 7);
    assert_eq!(
        ours.channel("Other", "late").unwrap().data,
        ChannelData::I16(vec![1, 2, 3])
    );
}

#[test]
fn the_comparison_catches_a_changed_value() {
    // Guards the guard: one changed sample, and the comparison with npTDMS must fail.
    let bytes = std::fs::read(lab("raw_timestamps.tdms")).unwrap();
    let mut ours = parse_tdms(&bytes, &lab("raw_timestamps.tdms")).unwrap();
    if let ChannelData::F64(v) = &mut ours.groups[0].channels[0].data {
        v[64] = f64::from_bits(v[64].to_bits() ^ 1);
    }
    let path = lab("raw_timestamps.tdms");
    let caught = std::panic::catch_unwind(|| compare(&path, &ours, false));
    assert!(caught.is_err(), "a 1-ulp change went unnoticed");
}

#[test]
fn files_of_our_own_tdms_export_read_as_nptdms_reads_them() {
    // `seastate export --format tdms` of a short recording: the production writer, checked by
    // the reference reader (values bit for bit, waveform times within 2 ns).
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.mcap");
    common::Example::default().write(&rec).unwrap();
    let rig = dir.path().join("rig.json");
    let mut lab = seastate::convert::rig::csad_rig();
    lab.imus.truncate(2);
    for (i, imu) in lab.imus.iter_mut().enumerate() {
        imu.id = format!("{}", i + 1);
    }
    std::fs::write(&rig, serde_json::to_string(&lab).unwrap()).unwrap();
    let out = dir.path().join("out.tdms");
    let o = common::seastate(&[
        "export",
        rec.to_str().unwrap(),
        "--rig",
        rig.to_str().unwrap(),
        "--format",
        "tdms",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let ours = read_tdms_file(&out).unwrap();
    assert!(ours.warnings.is_empty());
    assert_eq!(ours.groups[0].channels.len(), 12);
    compare(&out, &ours, false);
}
