//! Build script: obtains the ONNX Runtime shared library that `annotate` loads at run time.
//!
//! The `ort` crate is used with `load-dynamic` (its own binary download is not used). The
//! library comes from the PyPI `onnxruntime` wheel of the version that matches ort's API level
//! (ort 2.0.0-rc.15 ↔ ONNX Runtime 1.31): `python3 -m pip download` fetches the wheel once into
//! `<target>/onnxruntime-<version>/`, Python's zipfile takes `libonnxruntime.so` out of it, and
//! its path is compiled in as `SEASTATE_ORT_DYLIB`. At run time `ORT_DYLIB_PATH` overrides it.
//!
//! Nothing here fails the build: without Python or network the binary is built anyway and
//! `annotate` says what is missing. `SEASTATE_ORT_DYLIB` set in the build environment skips the
//! download and uses that file.

use std::path::{Path, PathBuf};
use std::process::Command;

const ORT_VERSION: &str = "1.31.1";

fn target_dir() -> PathBuf {
    // OUT_DIR is <target>/<profile>/build/<pkg>-<hash>/out.
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    out.ancestors()
        .find(|p| p.file_name().is_some_and(|n| n == "build"))
        .and_then(|b| b.parent())
        .and_then(|p| p.parent())
        .map(Path::to_path_buf)
        .unwrap_or(out)
}

fn library_name() -> &'static str {
    if cfg!(target_os = "macos") {
        "libonnxruntime.dylib"
    } else {
        "libonnxruntime.so"
    }
}

/// Downloads the wheel and extracts the library; the reason when it cannot.
fn fetch(dir: &Path) -> Result<PathBuf, String> {
    let lib = dir.join(library_name());
    if lib.is_file() {
        return Ok(lib);
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let status = Command::new(&python)
        .args([
            "-m",
            "pip",
            "download",
            "--quiet",
            "--retries",
            "1",
            "--timeout",
            "30",
        ])
        .args(["--no-deps", "--only-binary=:all:", "--dest"])
        .arg(dir)
        .arg(format!("onnxruntime=={ORT_VERSION}"))
        .status()
        .map_err(|e| format!("cannot run {python}: {e}"))?;
    if !status.success() {
        return Err(format!(
            "pip download onnxruntime=={ORT_VERSION} failed ({status})"
        ));
    }
    // Take the versioned library out of the wheel (a zip) into its unversioned name, atomically.
    let script = r#"
import glob, os, sys, zipfile
d, name, version = sys.argv[1], sys.argv[2], sys.argv[3]
wheels = glob.glob(os.path.join(d, "onnxruntime-" + version + "-*.whl"))
if not wheels: sys.exit("no wheel downloaded")
z = zipfile.ZipFile(wheels[0])
members = [m for m in z.namelist() if m.startswith("onnxruntime/capi/" + name)]
if not members: sys.exit("no " + name + " in " + wheels[0])
tmp = os.path.join(d, name + ".part")
with z.open(sorted(members)[0]) as src, open(tmp, "wb") as dst:
    dst.write(src.read())
os.replace(tmp, os.path.join(d, name))
for w in wheels: os.remove(w)
"#;
    let status = Command::new(&python)
        .args(["-c", script])
        .arg(dir)
        .arg(library_name())
        .arg(ORT_VERSION)
        .status()
        .map_err(|e| format!("cannot run {python}: {e}"))?;
    if !status.success() || !lib.is_file() {
        return Err("extracting the library from the wheel failed".into());
    }
    Ok(lib)
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=SEASTATE_ORT_DYLIB");
    println!("cargo:rustc-env=SEASTATE_ORT_VERSION={ORT_VERSION}");
    if let Ok(given) = std::env::var("SEASTATE_ORT_DYLIB") {
        println!("cargo:rustc-env=SEASTATE_ORT_DYLIB={given}");
        return;
    }
    let dir = target_dir().join(format!("onnxruntime-{ORT_VERSION}"));
    match fetch(&dir) {
        Ok(lib) => {
            // Deleted later, it is fetched again.
            println!("cargo:rerun-if-changed={}", lib.display());
            println!("cargo:rustc-env=SEASTATE_ORT_DYLIB={}", lib.display());
        }
        Err(why) => {
            println!("cargo:warning=ONNX Runtime {ORT_VERSION} not obtained ({why}); `seastate annotate` will need ORT_DYLIB_PATH");
            println!("cargo:rustc-env=SEASTATE_ORT_DYLIB=");
        }
    }
}
