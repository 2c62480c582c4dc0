//! The one way the tool writes a file: recordings, tables, reports, plots, manifests.
//!
//! An [`OutputFile`] is written under a temporary name in the target's own folder
//! (`.NAME.PID-SEQ.tmp`: unique to the process and to the output, so two outputs of one run
//! never share it), flushed to disk where the data matters, and renamed over the target only
//! when complete. An error, a panic (the value is dropped while unwinding) or an interrupt
//! ([`install_interrupt_handler`]) removes the temporary file; a reader never sees half a file.
//!
//! [`check_targets`] refuses, before any work starts, a run whose outputs would replace one of
//! its inputs or collide with each other.

use std::collections::BTreeSet;
use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

/// An error writing an output file ([`OutputFile`]) or checking its target.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The target exists and `force` was not given.
    #[error("{}: already exists", path.display())]
    Exists {
        /// The target.
        path: PathBuf,
    },
    /// The folder the target would lie in does not exist.
    #[error("{}: output folder {} does not exist", path.display(), dir.display())]
    NoFolder {
        /// The target.
        path: PathBuf,
        /// The missing folder.
        dir: PathBuf,
    },
    /// The target is `-` (standard output), a folder, or a path without a file name.
    #[error("{}: output must be a file path (not a folder, not standard output)", path.display())]
    NotAFile {
        /// The target.
        path: PathBuf,
    },
    /// Creating, writing, flushing to disk or renaming the file failed (a full disk, ...).
    #[error("{}: {}", path.display(), describe_write_error(source))]
    Write {
        /// The target.
        path: PathBuf,
        /// The error of the operating system.
        source: io::Error,
    },
    /// An interrupt is removing the unfinished outputs: the file was not created, or not
    /// renamed into place.
    #[error("{}: not written: the run is being interrupted", path.display())]
    Interrupted {
        /// The target (for a [`Scratch`] file, its path).
        path: PathBuf,
    },
    /// An output of the run would replace one of its inputs ([`check_targets`]).
    #[error("{}: would replace the input {}; choose another output", path.display(), input.display())]
    ReplacesInput {
        /// The output.
        path: PathBuf,
        /// The input, as given.
        input: PathBuf,
    },
    /// Two outputs of the run would have the same path ([`check_targets`]).
    #[error("{}: two outputs of this run would have this name (from {} and {}); give the inputs distinct names", path.display(), first.display(), second.display())]
    Collision {
        /// The output path both would have.
        path: PathBuf,
        /// The input of the first of the two outputs.
        first: PathBuf,
        /// The input of the second.
        second: PathBuf,
    },
}

impl OutputError {
    /// A [`Write`](Self::Write) error of the target `path`.
    pub fn write(path: &Path, source: io::Error) -> Self {
        Self::Write {
            path: path.to_path_buf(),
            source: os_error(source),
        }
    }

    /// Whether every later output to the same file system would fail the same way (the disk
    /// is full, the quota spent), so a batch should stop at it rather than fail each input.
    /// A file-size limit is not: a smaller output may still fit.
    pub fn exhausts_storage(&self) -> bool {
        matches!(self, Self::Write { source, .. }
            if matches!(source.kind(), io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded))
    }
}

/// The operating system's error inside `e`, where a writer wrapped it in its own: the `mcap`
/// writer hands a failed message header on as an `Other` error holding binrw's, which holds the
/// OS error (a full disk would otherwise not be known as one).
fn os_error(mut e: io::Error) -> io::Error {
    while e.kind() == io::ErrorKind::Other && e.get_ref().is_some() {
        let inner = e.into_inner().expect("checked: the error wraps another");
        e = match inner.downcast::<io::Error>() {
            Ok(io) => *io,
            Err(inner) => match inner.downcast::<binrw::Error>() {
                Ok(b) => match *b {
                    binrw::Error::Io(io) => io,
                    other => return io::Error::other(other),
                },
                Err(inner) => return io::Error::other(inner),
            },
        };
    }
    e
}

/// What a failed write means for the person reading it: a full disk and a file-size limit are
/// named as such, not as a bare OS error.
pub fn describe_write_error(e: &io::Error) -> String {
    match e.kind() {
        io::ErrorKind::StorageFull => "cannot write: the disk is full (no space left on device)".into(),
        io::ErrorKind::QuotaExceeded => "cannot write: disk quota exceeded".into(),
        io::ErrorKind::FileTooLarge => {
            "cannot write: file too large (the file-size limit, `ulimit -f`, was reached)".into()
        }
        _ => format!("cannot write: {e}"),
    }
}

/// Temporary files of this process not yet renamed or removed, and whether an interrupt is
/// tearing the process down (then no new output starts).
#[derive(Default)]
struct Live {
    temps: BTreeSet<PathBuf>,
    stopping: bool,
}

static LIVE: Mutex<Live> = Mutex::new(Live {
    temps: BTreeSet::new(),
    stopping: false,
});

static NEXT: AtomicU64 = AtomicU64::new(0);

/// The registry of live temporary files. A panic elsewhere never leaves it inconsistent (every
/// critical section is a single insert, remove or rename), so a poisoned lock is still used.
fn live() -> MutexGuard<'static, Live> {
    LIVE.lock().unwrap_or_else(|p| p.into_inner())
}

/// The folder a target lies in (`.` for a bare file name).
fn folder_of(target: &Path) -> PathBuf {
    match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

const TEMP_SUFFIX: &str = ".tmp";

fn temporary_path(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let seq = NEXT.fetch_add(1, Ordering::Relaxed);
    target.with_file_name(format!(".{name}.{}-{seq}{TEMP_SUFFIX}", std::process::id()))
}

/// Checks that `target` can be written: its folder exists, it is not a folder, and it does not
/// exist unless `force`.
pub fn check_target(target: &Path, force: bool) -> Result<(), OutputError> {
    if target.as_os_str() == "-" {
        // Not a file named "-": the outputs are binary files written atomically, not streams.
        return Err(OutputError::NotAFile {
            path: target.to_path_buf(),
        });
    }
    let dir = folder_of(target);
    if !dir.is_dir() {
        return Err(OutputError::NoFolder {
            path: target.to_path_buf(),
            dir,
        });
    }
    if target.file_name().is_none() || target.is_dir() {
        return Err(OutputError::NotAFile {
            path: target.to_path_buf(),
        });
    }
    if target.exists() && !force {
        return Err(OutputError::Exists {
            path: target.to_path_buf(),
        });
    }
    Ok(())
}

/// A file being written; see the module documentation.
#[derive(Debug)]
pub struct OutputFile {
    target: PathBuf,
    tmp: PathBuf,
    file: Option<File>,
    sync: bool,
}

impl OutputFile {
    /// Creates the temporary file beside `target` (refused when `target` exists, unless `force`).
    pub fn create(target: impl AsRef<Path>, force: bool) -> Result<Self, OutputError> {
        let target = target.as_ref().to_path_buf();
        check_target(&target, force)?;
        let tmp = temporary_path(&target);
        // Registered and created under one lock, so an interrupt either sees the file or stops
        // it from being created.
        let mut live = live();
        if live.stopping {
            return Err(OutputError::Interrupted { path: target });
        }
        let file = File::create(&tmp).map_err(|e| OutputError::write(&target, e))?;
        live.temps.insert(tmp.clone());
        drop(live);
        Ok(Self {
            target,
            tmp,
            file: Some(file),
            sync: true,
        })
    }

    /// Whether [`finish`](Self::finish) flushes the file to disk before the rename (default:
    /// yes). The rename is atomic for readers either way; without the flush a power cut can
    /// leave the file short.
    pub fn sync(mut self, sync: bool) -> Self {
        self.sync = sync;
        self
    }

    /// The path the file will have once finished.
    pub fn target(&self) -> &Path {
        &self.target
    }

    fn file(&mut self) -> io::Result<&mut File> {
        self.file
            .as_mut()
            .ok_or_else(|| io::Error::other("output already finished"))
    }

    /// Flushes (if asked), renames the file into place and returns its path.
    pub fn finish(mut self) -> Result<PathBuf, OutputError> {
        let file = self.file.take().expect("an unfinished output holds its file");
        if self.sync {
            if let Err(e) = file.sync_all() {
                self.abandon(file);
                return Err(OutputError::write(&self.target, e));
            }
        }
        drop(file);
        let mut live = live();
        if live.stopping {
            drop(live);
            self.abandon_closed();
            return Err(OutputError::Interrupted {
                path: self.target.clone(),
            });
        }
        let renamed = std::fs::rename(&self.tmp, &self.target);
        live.temps.remove(&self.tmp);
        drop(live);
        if let Err(e) = renamed {
            let _ = std::fs::remove_file(&self.tmp);
            return Err(OutputError::write(&self.target, e));
        }
        Ok(self.target.clone())
    }

    fn abandon(&self, file: File) {
        drop(file);
        self.abandon_closed();
    }

    fn abandon_closed(&self) {
        let _ = std::fs::remove_file(&self.tmp);
        live().temps.remove(&self.tmp);
    }
}

impl Write for OutputFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file()?.write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.file()?.write_all(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file()?.flush()
    }
}

impl Seek for OutputFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.file()?.seek(pos)
    }
}

impl Drop for OutputFile {
    fn drop(&mut self) {
        if let Some(file) = self.file.take() {
            self.abandon(file);
        }
    }
}

/// A scratch file of this process (an intermediate a stage writes and reads back): removed
/// when dropped, and by the interrupt handler like an unfinished output.
#[derive(Debug)]
pub struct Scratch {
    path: PathBuf,
}

impl Scratch {
    /// Registers `path` (not yet created) for removal.
    pub fn new(path: PathBuf) -> Result<Self, OutputError> {
        let mut live = live();
        if live.stopping {
            return Err(OutputError::Interrupted { path });
        }
        live.temps.insert(path.clone());
        Ok(Self { path })
    }

    /// The scratch file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        live().temps.remove(&self.path);
    }
}

/// Writes `bytes` to `target` as one [`OutputFile`].
pub fn write_file(target: &Path, bytes: &[u8], force: bool) -> Result<PathBuf, OutputError> {
    let mut out = OutputFile::create(target, force)?;
    out.write_all(bytes).map_err(|e| OutputError::write(target, e))?;
    out.finish()
}

/// Writes a set of files that belong together (a report and its plots): every target is
/// checked before any is written, so a refused run leaves the old set whole.
pub fn write_files(files: &[(PathBuf, Vec<u8>)], force: bool) -> Result<(), OutputError> {
    for (path, _) in files {
        check_target(path, force)?;
    }
    for (path, bytes) in files {
        write_file(path, bytes, force)?;
    }
    Ok(())
}

/// The path as it will be once written: absolute, with `.` and `..` resolved through the
/// folder that exists, so `a/../b.mcap` and `b.mcap` compare equal.
fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let dir = folder_of(path);
    match (dir.canonicalize(), path.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()),
    }
}

/// Refuses, before any work starts, outputs that would replace an input or that two inputs of
/// one run would both write. `plan` pairs each output with the input it comes from.
pub fn check_targets<'a>(
    inputs: impl IntoIterator<Item = &'a Path>,
    plan: impl IntoIterator<Item = (&'a Path, &'a Path)>,
) -> Result<(), OutputError> {
    let inputs: Vec<(PathBuf, &Path)> = inputs.into_iter().map(|p| (resolved(p), p)).collect();
    let mut seen: Vec<(PathBuf, &Path)> = Vec::new();
    for (output, from) in plan {
        let key = resolved(output);
        if let Some((_, input)) = inputs.iter().find(|(r, _)| *r == key) {
            return Err(OutputError::ReplacesInput {
                path: output.to_path_buf(),
                input: input.to_path_buf(),
            });
        }
        if let Some((_, first)) = seen.iter().find(|(r, _)| *r == key) {
            return Err(OutputError::Collision {
                path: output.to_path_buf(),
                first: first.to_path_buf(),
                second: from.to_path_buf(),
            });
        }
        seen.push((key, from));
    }
    Ok(())
}

/// Removes the temporary files in `dir` left by processes that no longer run (a kill, a power
/// cut) and returns them. Only names of the form this module writes are touched, and only where
/// the process table can be asked (`/proc`); elsewhere nothing is removed.
pub fn remove_stale_temps(dir: &Path) -> Vec<PathBuf> {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return Vec::new();
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let own = std::process::id();
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = temp_owner(&name) else { continue };
        if pid != own && !proc.join(pid.to_string()).exists() && std::fs::remove_file(entry.path()).is_ok() {
            removed.push(entry.path());
        }
    }
    removed.sort();
    removed
}

/// The process id in a temporary name `.NAME.PID-SEQ.tmp` (or the older `.NAME.PID.tmp`).
fn temp_owner(name: &str) -> Option<u32> {
    let stem = name.strip_prefix('.')?.strip_suffix(TEMP_SUFFIX)?;
    let (_, tail) = stem.rsplit_once('.')?;
    let pid = tail.split_once('-').map_or(tail, |(pid, seq)| {
        if seq.bytes().all(|b| b.is_ascii_digit()) && !seq.is_empty() {
            pid
        } else {
            ""
        }
    });
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Removes every temporary file of this process and stops new outputs from starting; returns
/// how many were removed. The returned guard keeps every other thread from creating or
/// renaming an output until the process exits.
fn tear_down() -> (usize, MutexGuard<'static, Live>) {
    let mut live = live();
    live.stopping = true;
    let temps = std::mem::take(&mut live.temps);
    let n = temps.iter().filter(|t| std::fs::remove_file(t).is_ok()).count();
    (n, live)
}

/// Installs the handler of Ctrl-C (SIGINT), SIGTERM and SIGHUP: it removes every unfinished
/// output, prints one line and exits with 128 + the signal number (130, 143, 129). Finished
/// outputs stay. It also keeps SIGXFSZ from killing the process, so a file-size limit becomes
/// a write error that names it.
#[cfg(unix)]
pub fn install_interrupt_handler() -> io::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGXFSZ};
    signal_hook::flag::register(
        SIGXFSZ,
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    )?;
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])?;
    std::thread::Builder::new()
        .name("interrupt".into())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                let name = match signal {
                    SIGINT => "interrupted (SIGINT)",
                    SIGTERM => "terminated (SIGTERM)",
                    _ => "hung up (SIGHUP)",
                };
                let (n, _guard) = tear_down();
                eprintln!(
                    "seastate: {name}: removed {n} unfinished output file(s); finished outputs are kept"
                );
                std::process::exit(128 + signal);
            }
        })?;
    Ok(())
}

#[cfg(not(unix))]
pub fn install_interrupt_handler() -> io::Result<()> {
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn nothing_appears_until_finished_and_a_drop_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.bin");
        let mut out = OutputFile::create(&target, false).unwrap();
        out.write_all(b"half").unwrap();
        assert!(!target.exists());
        assert_eq!(names(dir.path()).len(), 1, "one temporary file");
        drop(out);
        assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));

        let mut out = OutputFile::create(&target, false).unwrap();
        out.write_all(b"whole").unwrap();
        assert_eq!(out.finish().unwrap(), target);
        assert_eq!(std::fs::read(&target).unwrap(), b"whole");
        assert_eq!(names(dir.path()), ["a.bin"]);
        assert!(live().temps.is_empty() || !live().temps.iter().any(|t| t.starts_with(dir.path())));
    }

    #[test]
    fn an_existing_file_is_kept_unless_forced() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.txt");
        std::fs::write(&target, "old").unwrap();
        let e = write_file(&target, b"new", false).unwrap_err();
        assert!(matches!(e, OutputError::Exists { .. }), "{e}");
        assert_eq!(std::fs::read(&target).unwrap(), b"old");
        write_file(&target, b"new", true).unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        let e = write_file(&dir.path().join("no/such/x"), b"", true).unwrap_err();
        assert!(matches!(e, OutputError::NoFolder { .. }), "{e}");
        let e = write_file(dir.path(), b"", true).unwrap_err();
        assert!(matches!(e, OutputError::NotAFile { .. }), "{e}");
        let e = check_target(Path::new("-"), true).unwrap_err();
        assert!(matches!(e, OutputError::NotAFile { .. }), "{e}");
    }

    #[test]
    fn two_outputs_of_one_process_to_one_target_never_share_a_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("run.mcap");
        let mut a = OutputFile::create(&target, true).unwrap();
        let mut b = OutputFile::create(&target, true).unwrap();
        a.write_all(b"from a").unwrap();
        b.write_all(b"from b, longer").unwrap();
        assert_ne!(a.tmp, b.tmp);
        a.finish().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"from a");
        b.finish().unwrap();
        assert_eq!(
            std::fs::read(&target).unwrap(),
            b"from b, longer",
            "whole, never mixed"
        );
    }

    #[test]
    fn full_disks_and_size_limits_are_named() {
        let full = io::Error::from(io::ErrorKind::StorageFull);
        assert!(describe_write_error(&full).contains("disk is full"));
        let big = io::Error::from(io::ErrorKind::FileTooLarge);
        assert!(describe_write_error(&big).contains("file-size limit"));
        let e = OutputError::write(Path::new("x/y.mcap"), full);
        assert!(e.exhausts_storage());
        let e = e.to_string();
        assert!(e.starts_with("x/y.mcap: cannot write: the disk is full"), "{e}");
        let quota = io::Error::from(io::ErrorKind::QuotaExceeded);
        assert!(OutputError::write(Path::new("q"), quota).exhausts_storage());
        // A size limit or a permission stops one file, not the batch.
        for kind in [io::ErrorKind::FileTooLarge, io::ErrorKind::PermissionDenied] {
            let e = OutputError::write(Path::new("q"), io::Error::from(kind));
            assert!(!e.exhausts_storage(), "{kind:?}");
        }
    }

    #[test]
    fn outputs_replacing_an_input_or_each_other_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a/run.mcap");
        let b = dir.path().join("b/run.mcap");
        std::fs::create_dir_all(a.parent().unwrap()).unwrap();
        std::fs::create_dir_all(b.parent().unwrap()).unwrap();
        std::fs::write(&a, "").unwrap();
        std::fs::write(&b, "").unwrap();
        let out = dir.path().join("out/run.mcap");
        let e = check_targets(
            [a.as_path(), b.as_path()],
            [(out.as_path(), a.as_path()), (out.as_path(), b.as_path())],
        )
        .unwrap_err();
        assert!(matches!(e, OutputError::Collision { .. }), "{e}");
        // The same file by another spelling.
        let via = dir.path().join("b/../a/run.mcap");
        let e = check_targets([a.as_path()], [(via.as_path(), a.as_path())]).unwrap_err();
        assert!(matches!(e, OutputError::ReplacesInput { .. }), "{e}");
        let other = dir.path().join("a/run.csv");
        check_targets([a.as_path()], [(other.as_path(), a.as_path())]).unwrap();
    }

    #[test]
    fn temporary_names_name_their_process() {
        assert_eq!(temp_owner(".case-0001.mcap.4242-7.tmp"), Some(4242));
        assert_eq!(temp_owner(".case-0001.mcap.4242.tmp"), Some(4242));
        assert_eq!(temp_owner(".notes.tmp"), None);
        assert_eq!(temp_owner("case.mcap.4242-7.tmp"), None);
        assert_eq!(temp_owner(".a.mcap.42x-7.tmp"), None);
        let dir = tempfile::tempdir().unwrap();
        // A process id above the kernel's maximum (2^22) never runs.
        let stale = dir.path().join(".c.mcap.4194999-0.tmp");
        let mine = dir.path().join(format!(".c.mcap.{}-0.tmp", std::process::id()));
        let other = dir.path().join(".keep.tmp");
        for p in [&stale, &mine, &other] {
            std::fs::write(p, "").unwrap();
        }
        let removed = remove_stale_temps(dir.path());
        if Path::new("/proc/self").exists() {
            assert_eq!(removed, std::slice::from_ref(&stale));
        }
        assert!(mine.exists() && other.exists());
    }
}
