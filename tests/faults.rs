//! Faults as they happen to a person running the tool: a kill in the middle of a campaign,
//! Ctrl-C and SIGTERM in a batch, a file-size limit, a disk that fills up, outputs that would
//! replace an input or each other, a recording cut short. Nothing is lost, nothing
//! half-written stays behind, and each failure is one line with a non-zero exit code.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{seastate, seastate_bin, stderr};
use seastate::recording::Recording;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Names in `dir` that are unfinished outputs (`.NAME....tmp`).
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with('.') || n.ends_with(".tmp"))
                .collect()
        })
        .unwrap_or_default()
}

fn mcap_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    v.sort();
    v
}

/// Waits (up to a minute) until `ready` holds, polling every 5 ms; false if the child exited
/// first.
fn wait_until(child: &mut Child, ready: impl Fn() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(60) {
        if ready() {
            return true;
        }
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

fn signal(child: &Child, name: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{name}");
}

fn spawn(args: &[&str]) -> Child {
    Command::new(seastate_bin())
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn campaign(out: &Path, count: usize) -> Vec<String> {
    [
        "simulate",
        "--campaign",
        "thesis-irregular",
        "--count",
        &count.to_string(),
        "--jobs",
        "1",
        "-o",
        s(out),
    ]
    .map(String::from)
    .into()
}

fn run(args: &[String]) -> std::process::Output {
    seastate(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

#[test]
fn a_killed_campaign_resumes_where_it_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c");
    let args = campaign(&out, 10);
    let mut child = spawn(&args.iter().map(String::as_str).collect::<Vec<_>>());
    // SIGKILL once two cases are done: no handler runs, a temporary file may stay.
    let started = wait_until(&mut child, || out.is_dir() && mcap_files(&out).len() >= 2);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(started, "the campaign never got going");
    assert!(!out.join("manifest.csv").exists());
    let done_before: Vec<(PathBuf, Vec<u8>)> = mcap_files(&out)
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();

    let o = run(&args);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(&format!(
            "{} cases were already complete and are kept",
            done_before.len()
        )),
        "{err}"
    );
    assert!(temporaries(&out).is_empty(), "{:?}", temporaries(&out));
    // The kept files are untouched, and the result is the campaign run in one go.
    for (p, bytes) in &done_before {
        assert_eq!(&std::fs::read(p).unwrap(), bytes, "{}", p.display());
    }
    let whole = dir.path().join("whole");
    let o = run(&campaign(&whole, 10));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("manifest.csv")).unwrap(),
        std::fs::read_to_string(whole.join("manifest.csv")).unwrap()
    );
    for (a, b) in mcap_files(&out).iter().zip(mcap_files(&whole)) {
        let messages = |p: &Path| common::all_messages(&Recording::open(p).unwrap());
        assert_eq!(messages(a), messages(&b), "{}", a.display());
    }
    // Complete now: the same command is refused rather than redone.
    let o = run(&args);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("the campaign is complete (use --force"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_resumed_campaign_keeps_only_files_of_its_own_cases() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c");
    let args = campaign(&out, 3);
    assert!(run(&args).status.success());
    std::fs::remove_file(out.join("manifest.csv")).unwrap();
    // Case 1's file replaced by case 0's; case 2's cut short; a temporary file of a process
    // that no longer runs (process ids stop at 2^22).
    let [c0, c1, c2] = [0, 1, 2].map(|i| out.join(format!("thesis-irregular-00000{i}.mcap")));
    std::fs::copy(&c0, &c1).unwrap();
    let bytes = std::fs::read(&c2).unwrap();
    std::fs::write(&c2, &bytes[..bytes.len() / 2]).unwrap();
    let stale = out.join(".thesis-irregular-000002.mcap.4194999-0.tmp");
    std::fs::write(&stale, "half").unwrap();
    let c1_before = std::fs::read(&c1).unwrap();

    let o = run(&args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!stale.exists(), "the stale temporary file is removed");
    assert!(err.contains("removed") && err.contains("4194999"), "{err}");
    let manifest = std::fs::read_to_string(out.join("manifest.csv")).unwrap();
    let rows: Vec<&str> = manifest.lines().skip(1).collect();
    assert!(rows[0].contains(",ok,"), "{manifest}");
    assert!(
        rows[1].contains(",failed,") && rows[1].contains("holds another case"),
        "{manifest}"
    );
    assert!(
        rows[2].contains(",failed,") && rows[2].contains("is incomplete"),
        "{manifest}"
    );
    assert_eq!(
        std::fs::read(&c1).unwrap(),
        c1_before,
        "not replaced without --force"
    );
    // --force redoes them.
    std::fs::remove_file(out.join("manifest.csv")).unwrap();
    let mut forced = args.clone();
    forced.push("--force".into());
    let o = run(&forced);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(Recording::open(&c2).unwrap().recovery_warning().is_none());
}

/// A campaign's files, as inputs for a batch.
fn inputs(dir: &Path, count: usize) -> Vec<PathBuf> {
    let out = dir.join("in");
    let o = run(&campaign(&out, count));
    assert!(o.status.success(), "{}", stderr(&o));
    mcap_files(&out)
}

#[test]
fn ctrl_c_in_a_batch_removes_the_unfinished_output_and_exits_130() {
    let dir = tempfile::tempdir().unwrap();
    let files = inputs(dir.path(), 12);
    let out = dir.path().join("fused");
    std::fs::create_dir(&out).unwrap();
    let mut args = vec!["fuse", "--jobs", "1", "-o", s(&out)];
    args.extend(files.iter().map(|p| s(p)));
    let mut child = spawn(&args);
    let writing = wait_until(&mut child, || !temporaries(&out).is_empty());
    signal(&child, "INT");
    let o = child.wait_with_output().unwrap();
    assert!(writing, "fuse finished before it could be interrupted");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("seastate: interrupted (SIGINT): removed ")
            && last.contains("unfinished output file"),
        "{err}"
    );
    assert!(temporaries(&out).is_empty(), "{:?}", temporaries(&out));
    // What was finished is whole.
    let done = mcap_files(&out);
    assert!(done.len() < files.len());
    for p in done {
        assert!(
            Recording::open(&p).unwrap().recovery_warning().is_none(),
            "{}",
            p.display()
        );
    }
}

#[test]
fn sigterm_in_a_campaign_exits_143_and_the_campaign_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c");
    let args = campaign(&out, 8);
    let mut child = spawn(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let writing = wait_until(&mut child, || {
        out.is_dir() && !mcap_files(&out).is_empty() && !temporaries(&out).is_empty()
    });
    signal(&child, "TERM");
    let o = child.wait_with_output().unwrap();
    assert!(writing, "the campaign finished before it could be stopped");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(143), "{err}");
    assert!(err.contains("terminated (SIGTERM)"), "{err}");
    assert!(temporaries(&out).is_empty(), "{:?}", temporaries(&out));
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(mcap_files(&out).len(), 8);
}

#[test]
fn a_file_size_limit_is_one_line_per_file_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let files = inputs(dir.path(), 2);
    let out = dir.path().join("fused");
    // 200 KiB: each fused file is about 1 MiB. Without the handler, SIGXFSZ would kill the
    // process silently.
    let script = format!(
        "ulimit -f 200; exec '{}' fuse -o '{}' '{}' '{}'",
        seastate_bin(),
        s(&out),
        s(&files[0]),
        s(&files[1])
    );
    let o = Command::new("bash").args(["-c", &script]).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let errors: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("seastate: error:"))
        .collect();
    assert_eq!(errors.len(), 2, "{err}");
    for e in errors {
        assert!(e.contains("file too large (the file-size limit"), "{e}");
    }
    assert!(
        std::fs::read_dir(&out).unwrap().next().is_none(),
        "nothing left in the output folder"
    );
}

/// Runs seastate with `args` (shell words; the output folder written `OUT`) with `OUT` on an
/// 8-MiB tmpfs in a user and mount namespace of the test's own (`unshare -rm`), and copies what
/// it left to `copy`. `None` where the kernel refuses those namespaces (the test then checks
/// nothing).
fn on_a_small_disk(dir: &Path, args: &str, copy: &Path) -> Option<std::process::Output> {
    let probe = Command::new("unshare").args(["-rm", "true"]).output();
    if !probe.is_ok_and(|o| o.status.success()) {
        eprintln!("no user and mount namespaces here (unshare -rm): the full-disk test is not run");
        return None;
    }
    let disk = dir.join("disk");
    std::fs::create_dir(&disk).unwrap();
    let out = format!("'{}/out'", s(&disk));
    let script = format!(
        "mount -t tmpfs -o size=8m tmpfs '{d}' || exit 99; '{bin}' {a}; rc=$?; cp -r {out} '{c}'; exit $rc",
        d = s(&disk),
        c = s(copy),
        bin = seastate_bin(),
        a = args.replace("OUT", &out),
    );
    let o = Command::new("unshare")
        .args(["-rm", "sh", "-c", &script])
        .output()
        .unwrap();
    assert_ne!(o.status.code(), Some(99), "tmpfs not mounted: {}", stderr(&o));
    Some(o)
}

/// What a batch that met a full disk (two workers) must show: exit 1, one error line per
/// worker at most (and `others` more, for outputs written after the batch), each naming the
/// full disk, and every output it finished whole. Its stderr, the number of error lines and the
/// finished outputs (in `copy`).
fn stopped_by_a_full_disk(
    o: &std::process::Output,
    copy: &Path,
    others: usize,
) -> (String, usize, Vec<PathBuf>) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let errors: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("seastate: error:"))
        .collect();
    assert!(!errors.is_empty() && errors.len() <= 2 + others, "{err}");
    assert!(errors.iter().all(|e| e.contains("the disk is full")), "{err}");
    let files = mcap_files(copy);
    for f in &files {
        common::read_everything(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
    let n = errors.len();
    (err, n, files)
}

/// A campaign on a disk that fills up stops at the first case that does not fit: one error
/// line per worker, not one per case; the cases it finished are whole and in the manifest, and
/// it says how many are left (the small disk: [`on_a_small_disk`]).
#[test]
fn a_full_disk_stops_a_campaign_at_the_first_case_that_does_not_fit() {
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy");
    // 40 cases of about 1.1 MB: six or seven fit.
    let args = "simulate --campaign thesis-irregular --count 40 --jobs 2 -o OUT";
    let Some(o) = on_a_small_disk(dir.path(), args, &copy) else {
        return;
    };
    let (err, errors, files) = stopped_by_a_full_disk(&o, &copy, 0);
    assert!((4..=8).contains(&files.len()), "{} files: {err}", files.len());
    let manifest = std::fs::read_to_string(copy.join("manifest.csv")).unwrap();
    let rows: Vec<&str> = manifest.lines().skip(1).collect();
    assert_eq!(rows.len(), 40);
    assert_eq!(rows.iter().filter(|r| r.contains(",ok,")).count(), files.len());
    let left = rows
        .iter()
        .filter(|r| r.contains("not simulated: the campaign stopped"))
        .count();
    assert_eq!(left + files.len() + errors, 40, "{manifest}");
    assert!(
        err.contains(&format!(
            "the disk is full: the campaign stopped with {left} cases not simulated"
        )),
        "{err}"
    );
}

/// A batch of `stage` (its options before the inputs) over `count` campaign files into a disk
/// that fills up: what [`stopped_by_a_full_disk`] checks, `fit` outputs finished, and a line
/// saying how many recordings were not `done`.
fn a_batch_stops_on_a_full_disk(stage: &str, count: usize, fit: std::ops::RangeInclusive<usize>, done: &str) {
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy");
    let inputs = inputs(dir.path(), count);
    assert_eq!(inputs.len(), count);
    let list: Vec<String> = inputs.iter().map(|p| format!("'{}'", s(p))).collect();
    let args = format!("{stage} --jobs 2 {} -o OUT", list.join(" "));
    let Some(o) = on_a_small_disk(dir.path(), &args, &copy) else {
        return;
    };
    let (err, errors, files) = stopped_by_a_full_disk(&o, &copy, 0);
    assert!(fit.contains(&files.len()), "{} files: {err}", files.len());
    let left = count - files.len() - errors;
    assert!(left > 0, "{err}");
    assert!(
        err.contains(&format!(
            "the disk is full: {left} of {count} recordings not {done}"
        )),
        "{err}"
    );
}

/// A fuse batch stops the same way: 20 fused copies of about 1.2 MB each into 8 MiB, a
/// handful fit.
#[test]
fn a_full_disk_stops_a_fuse_batch() {
    a_batch_stops_on_a_full_disk("fuse", 20, 2..=8, "fused");
}

/// So does an annotate batch: each annotated copy holds the IMUs, the fused acceleration and
/// the estimates, about 2.2 MB, so two or three fit.
#[test]
fn a_full_disk_stops_an_annotate_batch() {
    a_batch_stops_on_a_full_disk("annotate --fuse", 12, 1..=4, "annotated");
}

/// A convert batch stops the same way, and its table lists the runs it did not start (each
/// converted run is about 0.8 MB: eight to ten of the twenty fit).
#[test]
fn a_full_disk_stops_a_convert_batch_and_lists_the_runs_not_started() {
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy");
    let input = &inputs(dir.path(), 1)[0];
    let log = dir.path().join("run.txt");
    common::export_veristand(input, &log);
    let mut sheet = String::from("run,imu_file,waves,hs_m,tp_s,direction_deg\n");
    for k in 1..=20 {
        sheet.push_str(&format!("run-{k:02},{},irregular,0.05,1.2,150\n", s(&log)));
    }
    let sheet_path = dir.path().join("runs.csv");
    std::fs::write(&sheet_path, sheet).unwrap();
    let args = format!(
        "convert --run-sheet '{}' --rig csad --jobs 2 -o OUT",
        s(&sheet_path)
    );
    let Some(o) = on_a_small_disk(dir.path(), &args, &copy) else {
        return;
    };
    // Perhaps summary.csv too, written last.
    let (err, _, files) = stopped_by_a_full_disk(&o, &copy, 1);
    assert!((4..=12).contains(&files.len()), "{} files: {err}", files.len());
    let table = String::from_utf8_lossy(&o.stdout);
    let status = |word: &str| table.lines().filter(|l| l.contains(word)).count();
    assert_eq!(status(" converted "), files.len(), "{table}");
    let left = status(" not started ");
    assert_eq!(left + files.len() + status(" failed "), 20, "{table}");
    assert!(left > 0, "{table}");
    assert!(
        err.contains(&format!("the disk is full: {left} of 20 runs not converted")),
        "{err}"
    );
}

#[test]
fn two_inputs_with_one_name_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let files = inputs(dir.path(), 2);
    for (sub, f) in ["a", "b"].iter().zip(&files) {
        std::fs::create_dir(dir.path().join(sub)).unwrap();
        std::fs::copy(f, dir.path().join(sub).join("run.mcap")).unwrap();
    }
    let (a, b) = (dir.path().join("a/run.mcap"), dir.path().join("b/run.mcap"));
    for stage in ["annotate", "fuse"] {
        let out = dir.path().join(format!("out-{stage}"));
        let o = seastate(&[stage, s(&a), s(&b), "-o", s(&out)]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{stage}: {err}");
        assert_eq!(err.lines().count(), 1, "{stage}: {err}");
        assert!(
            err.contains("two outputs of this run would have this name"),
            "{err}"
        );
        assert!(
            String::from_utf8_lossy(&o.stdout).is_empty(),
            "no success reported"
        );
        assert!(
            std::fs::read_dir(&out).unwrap().next().is_none(),
            "{stage}: nothing written"
        );
    }
}

#[test]
fn an_output_that_is_the_input_is_refused_even_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let files = inputs(dir.path(), 1);
    let input = &files[0];
    let before = std::fs::read(input).unwrap();
    let via = input
        .parent()
        .unwrap()
        .join("../in")
        .join(input.file_name().unwrap());
    for output in [input.clone(), via] {
        let o = seastate(&[
            "export",
            s(input),
            "--rig",
            "csad",
            "--format",
            "csv",
            "-o",
            s(&output),
            "--force",
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("would replace the input"), "{err}");
        for args in [
            vec!["fuse", s(input), "-o", s(&output), "--force"],
            vec!["dataset", "build", s(input), "-o", s(&output), "--force"],
        ] {
            let o = seastate(&args);
            assert_eq!(o.status.code(), Some(1), "{args:?}");
            assert!(stderr(&o).contains("would replace the input"), "{}", stderr(&o));
        }
    }
    assert_eq!(std::fs::read(input).unwrap(), before);
}

#[test]
fn a_recording_cut_short_keeps_what_describes_it() {
    let dir = tempfile::tempdir().unwrap();
    let files = inputs(dir.path(), 1);
    let bytes = std::fs::read(&files[0]).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let rec = Recording::open(&cut).unwrap();
    assert!(rec.recovery_warning().is_some());
    for name in ["vessel.json", "rig.json", "case.json"] {
        assert!(rec.attachment_json(name).unwrap().is_some(), "{name}");
    }
    // summary.json (what the run reports) only exists once the run is over.
    assert!(rec.attachment_json("summary.json").unwrap().is_none());
    // fuse reads its rig from the cut file and says the input was cut.
    let out = dir.path().join("fused.mcap");
    let o = seastate(&["fuse", s(&cut), "-o", s(&out)]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("warning") && err.contains("truncated"), "{err}");
    // The fused file keeps them too, ahead of its messages: cut again, still there.
    let fused = std::fs::read(&out).unwrap();
    let cut2 = dir.path().join("cut2.mcap");
    std::fs::write(&cut2, &fused[..fused.len() / 3]).unwrap();
    let rec = Recording::open(&cut2).unwrap();
    for name in ["rig.json", "case.json", "fusion.json"] {
        assert!(rec.attachment_json(name).unwrap().is_some(), "{name}");
    }
}

#[test]
fn a_panic_in_a_batch_item_is_one_line_naming_its_source() {
    seastate::batch::install_panic_hook();
    let e = seastate::batch::isolated(|| -> u8 { panic!("index {} out of range", 9) }).unwrap_err();
    assert!(e.starts_with("index 9 out of range (at tests/faults.rs:"), "{e}");
    assert!(!e.contains('\n'), "{e}");
}

#[test]
fn one_rule_for_outputs_a_file_for_one_input_a_folder_for_several_never_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let files = inputs(dir.path(), 2);
    let (a, b) = (s(&files[0]), s(&files[1]));
    let two = dir.path().join("two.mcap");
    for args in [
        vec!["fuse", a, b, "-o", s(&two)],
        vec!["annotate", a, b, "-o", s(&two)],
    ] {
        let o = seastate(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(
            stderr(&o).contains("2 inputs need an output folder"),
            "{}",
            stderr(&o)
        );
        assert!(!two.exists(), "no folder named two.mcap");
    }
    let work = dir.path().join("work");
    std::fs::create_dir(&work).unwrap();
    for args in [
        vec!["fuse", a, "-o", "-"],
        vec!["simulate", "--hs", "0.05", "--tp", "1.2", "-o", "-"],
        vec!["export", a, "--rig", "csad", "--format", "csv", "-o", "-"],
    ] {
        let o = Command::new(seastate_bin())
            .args(&args)
            .current_dir(&work)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(stderr(&o).contains("standard output"), "{}", stderr(&o));
        assert!(
            std::fs::read_dir(&work).unwrap().next().is_none(),
            "{args:?}: nothing named -"
        );
    }
}

#[test]
fn quiet_keeps_the_results_and_errors_and_drops_the_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let files = inputs(dir.path(), 1);
    let bytes = std::fs::read(&files[0]).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = dir.path().join("fused.mcap");
    let loud = seastate(&["fuse", s(&cut), "-o", s(&out)]);
    assert!(stderr(&loud).contains("warning"), "{}", stderr(&loud));
    let quiet = seastate(&["fuse", "-q", s(&cut), "-o", s(&out), "--force"]);
    assert!(quiet.status.success());
    assert!(stderr(&quiet).is_empty(), "{}", stderr(&quiet));
    assert_eq!(quiet.stdout, loud.stdout, "the result line stays");
    // Errors are not warnings.
    let o = seastate(&["-q", "fuse", s(&cut), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("already exists (use --force to overwrite)"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn verbose_says_what_was_found_and_chosen_and_changes_no_result() {
    let dir = tempfile::tempdir().unwrap();
    let files = inputs(dir.path(), 2);
    let folder = files[0].parent().unwrap();
    let plain = seastate(&["fuse", s(folder), "-o", s(&dir.path().join("a"))]);
    let o = seastate(&[
        "fuse",
        "-v",
        "--jobs",
        "1",
        s(folder),
        "-o",
        s(&dir.path().join("b")),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains(&format!("{}: 2 recordings", folder.display())),
        "{err}"
    );
    assert!(err.contains("2 recordings on 1 worker thread(s)"), "{err}");
    // The result lines name the outputs, which differ; their count does not.
    assert_eq!(
        o.stdout.split(|b| *b == b'\n').count(),
        plain.stdout.split(|b| *b == b'\n').count()
    );
    assert!(stderr(&plain).is_empty(), "{}", stderr(&plain));
    // The model and the library it runs on.
    let o = seastate(&["model", "show", "-v"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("model ") && err.contains("sha256") && err.contains("ONNX Runtime"),
        "{err}"
    );
    // Not both.
    let o = seastate(&["fuse", "-q", "-v", s(folder), "-o", s(&dir.path().join("c"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn a_folder_stands_for_its_recordings_in_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let files = inputs(dir.path(), 2);
    let folder = files[0].parent().unwrap();
    let fused = dir.path().join("fused");
    let o = seastate(&["fuse", s(folder), "-o", s(&fused)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(mcap_files(&fused).len(), 2);
    let o = seastate(&["inspect", "--json", s(&fused)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 2);
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let o = seastate(&["inspect", s(&empty)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("a folder without .mcap files"),
        "{}",
        stderr(&o)
    );
}
