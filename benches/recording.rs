//! Throughput of the MCAP layer: writing typed messages, reading them back through the index,
//! decoding them, and the sequential fallback. `cargo bench --bench recording`.
//! Results go to docs/performance.md with the machine they ran on.

use std::time::Instant;

use seastate::messages::{Imu, Time, Vector3};
use seastate::recording::{Recording, RecordingWriter, Selection, WriterOptions};

const IMUS: usize = 4;
const RATE_HZ: usize = 100;

fn imu(k: usize, i: usize) -> Imu {
    let t = k as f64 / RATE_HZ as f64;
    Imu {
        timestamp: Time::from_nanos((t * 1e9) as u64),
        frame_id: format!("imu{}", i + 1),
        angular_velocity: Vector3::new(0.01 * (t + i as f64).sin(), 0.02 * t.cos(), 0.001 * t),
        linear_acceleration: Vector3::new(
            0.1 * t.sin(),
            0.05 * (2.0 * t).cos(),
            -9.81 + 0.3 * (0.7 * t).sin(),
        ),
    }
}

fn main() {
    let seconds: usize = std::env::var("BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let samples = seconds * RATE_HZ;
    let n = samples * IMUS;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bench.mcap");

    let t0 = Instant::now();
    let opts = WriterOptions {
        validate: false,
        ..WriterOptions::stage("bench")
    };
    let mut w = RecordingWriter::create(&path, &opts).unwrap();
    let chans: Vec<_> = (0..IMUS)
        .map(|i| w.channel::<Imu>(&format!("/imu/{}", i + 1)).unwrap())
        .collect();
    for k in 0..samples {
        for (i, &ch) in chans.iter().enumerate() {
            let m = imu(k, i);
            w.write(ch, m.timestamp.nanos(), &m).unwrap();
        }
    }
    w.finish().unwrap();
    let write_s = t0.elapsed().as_secs_f64();
    let bytes = std::fs::metadata(&path).unwrap().len();

    let t0 = Instant::now();
    let rec = Recording::open(&path).unwrap();
    let mut count = 0usize;
    let mut payload = 0usize;
    for m in rec.messages(&Selection::all()).unwrap() {
        let m = m.unwrap();
        count += 1;
        payload += m.data.len();
    }
    let read_s = t0.elapsed().as_secs_f64();
    assert_eq!(count, n);

    let t0 = Instant::now();
    let typed = rec.read_typed::<Imu>("/imu/2", (None, None)).unwrap();
    let typed_s = t0.elapsed().as_secs_f64();
    assert_eq!(typed.len(), samples);

    // The same file without its summary: the sequential fallback.
    let cut = dir.path().join("cut.mcap");
    let all = std::fs::read(&path).unwrap();
    std::fs::write(&cut, &all[..all.len() - 100]).unwrap();
    let t0 = Instant::now();
    let rec = Recording::open(&cut).unwrap();
    let seq = rec.messages(&Selection::all()).unwrap().count();
    let seq_s = t0.elapsed().as_secs_f64();

    let mps = |k: usize, s: f64| k as f64 / s / 1e6;
    println!("recording benchmark: {IMUS} IMUs at {RATE_HZ} Hz for {seconds} s = {n} seastate.Imu messages");
    println!(
        "  file: {bytes} bytes ({:.1} bytes/message; JSON payload {:.1} bytes/message)",
        bytes as f64 / n as f64,
        payload as f64 / n as f64
    );
    println!(
        "  write (typed, zstd):       {write_s:7.3} s  {:6.3} M messages/s",
        mps(n, write_s)
    );
    println!(
        "  read all, indexed (raw):   {read_s:7.3} s  {:6.3} M messages/s",
        mps(n, read_s)
    );
    println!(
        "  read one topic, decoded:   {typed_s:7.3} s  {:6.3} M messages/s",
        mps(samples, typed_s)
    );
    println!(
        "  sequential (no summary):   {seq_s:7.3} s  {:6.3} M messages/s ({seq} recovered)",
        mps(seq, seq_s)
    );
}
