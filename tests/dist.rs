//! The tool moves: packed by tools/dist.sh and unpacked elsewhere, it finds the ONNX Runtime
//! library beside itself and runs the demo, with nothing of the build folder on its path.

use crate::common;

use std::path::Path;
use std::process::Command;

fn run_unpacked(exe: &Path, args: &[&str], cwd: &Path, cache: &Path) -> std::process::Output {
    Command::new(exe)
        .args(args)
        .current_dir(cwd)
        .env_remove("ORT_DYLIB_PATH")
        .env("XDG_CACHE_HOME", cache)
        .output()
        .unwrap()
}

#[test]
fn a_packed_tool_runs_the_demo_from_anywhere() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    if !repo.join("target/onnxruntime-1.31.1/libonnxruntime.so").is_file() {
        // The build had no Python or network: there is no library to pack (annotate's own
        // tests say what is missing).
        eprintln!("no ONNX Runtime library was fetched; nothing to pack");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let packed = dir.path().join("packed");
    let o = Command::new("bash")
        .arg(repo.join("tools/dist.sh"))
        .args(["-o", packed.to_str().unwrap(), "--binary", common::seastate_bin()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    let archive = String::from_utf8_lossy(&o.stdout).trim().to_string();
    assert!(
        archive.ends_with(".tar.gz") && Path::new(&archive).is_file(),
        "{archive}"
    );

    let elsewhere = dir.path().join("elsewhere");
    std::fs::create_dir(&elsewhere).unwrap();
    let o = Command::new("tar")
        .args(["-xzf", &archive, "-C", elsewhere.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    let root = std::fs::read_dir(&elsewhere)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    for f in [
        "seastate",
        "libonnxruntime.so",
        "README.md",
        "LICENSE-MIT",
        "LICENSE-APACHE",
        "onnxruntime-LICENSE",
        "onnxruntime-ThirdPartyNotices.txt",
    ] {
        assert!(root.join(f).is_file(), "{f} is packed");
    }
    let exe = root.join("seastate");
    let cache = dir.path().join("cache");
    let work = dir.path().join("work");
    std::fs::create_dir(&work).unwrap();

    let o = run_unpacked(&exe, &["doctor"], &work, &cache);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}{}", common::stderr(&o));
    let beside = root.join("libonnxruntime.so");
    assert!(
        text.contains(&format!(
            "uses        {} (beside the executable)",
            beside.display()
        )),
        "{text}"
    );
    assert!(text.contains("loads       yes"), "{text}");

    let o = run_unpacked(&exe, &["demo", "-o", "demo", "--duration", "45"], &work, &cache);
    assert!(o.status.success(), "{}", common::stderr(&o));
    assert!(work.join("demo/annotated").is_dir());
    assert!(
        !cache.join("seastate").exists(),
        "the library beside it was used, the carried copy not written"
    );
}

#[test]
fn the_carried_library_is_written_once_and_rewritten_when_changed() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = b"not really a shared library, but bytes to carry".to_vec();
    let p = seastate::annotate::onnx::extract_runtime(&bytes, dir.path()).unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), bytes);
    assert!(p.ends_with(seastate::annotate::onnx::LIBRARY_NAME));
    let written = std::fs::metadata(&p).unwrap().modified().unwrap();
    // Found again as it is.
    assert_eq!(
        seastate::annotate::onnx::extract_runtime(&bytes, dir.path()).unwrap(),
        p
    );
    assert_eq!(std::fs::metadata(&p).unwrap().modified().unwrap(), written);
    // A damaged copy is replaced, whatever its size; other bytes go to another folder.
    for tampered in [
        &b"tampered"[..],
        &b"not really a shared library, but bytes to carrY"[..],
    ] {
        std::fs::write(&p, tampered).unwrap();
        let again = seastate::annotate::onnx::extract_runtime(&bytes, dir.path()).unwrap();
        assert_eq!(again, p);
        assert_eq!(std::fs::read(&p).unwrap(), bytes);
    }
    let other = seastate::annotate::onnx::extract_runtime(b"other bytes", dir.path()).unwrap();
    assert_ne!(other.parent(), p.parent());
}
