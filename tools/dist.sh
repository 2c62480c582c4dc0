#!/usr/bin/env bash
# Packs seastate for another machine: one archive holding the executable with the ONNX Runtime
# library beside it (found there first, so nothing depends on this build folder), the licences
# (seastate's, ONNX Runtime's and its third-party notices), the README and the docs.
#
#   tools/dist.sh [-o DIR] [--binary PATH]
#
#  -o DIR         where the archive goes (default: target/dist)
#  --binary PATH  pack this executable instead of building one (cargo build --release --locked)
#
# Prints the archive's path: DIR/seastate-VERSION-TARGET.tar.gz, which unpacks into
# seastate-VERSION-TARGET/. Needs the library build.rs fetched (target/onnxruntime-VERSION/).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
OUT="$REPO/target/dist"
BINARY=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    -o) OUT="$2"; shift 2 ;;
    --binary) BINARY="$2"; shift 2 ;;
    *) echo "dist: unknown argument $1 (use -o DIR, --binary PATH)" >&2; exit 2 ;;
  esac
done

fail() { echo "dist: $1" >&2; exit 1; }

version="$(sed -n 's/^version = "\(.*\)"$/\1/p' "$REPO/Cargo.toml" | head -n 1)"
ort="$(sed -n 's/^const ORT_VERSION: &str = "\(.*\)";$/\1/p' "$REPO/build.rs")"
target="$(rustc -vV | sed -n 's/^host: //p')"
[[ -n "$version" && -n "$ort" && -n "$target" ]] || fail "cannot read the version, ONNX Runtime version or target"

if [[ -z "$BINARY" ]]; then
  (cd "$REPO" && cargo build --release --locked) >&2 || fail "cargo build --release failed"
  BINARY="$REPO/target/release/seastate"
fi
[[ -x "$BINARY" ]] || fail "$BINARY: no executable"
lib_dir="$REPO/target/onnxruntime-$ort"
case "$(uname -s)" in
  Darwin) lib="libonnxruntime.dylib" ;;
  *) lib="libonnxruntime.so" ;;
esac
for f in "$lib" LICENSE ThirdPartyNotices.txt; do
  [[ -f "$lib_dir/$f" ]] || fail "$lib_dir/$f missing: build once with Python and network (build.rs fetches it)"
done

name="seastate-$version-$target"
stage="$(mktemp -d "${TMPDIR:-/tmp}/seastate-dist.XXXXXX")"
trap 'rm -rf "$stage"' EXIT
mkdir -p "$stage/$name" "$OUT"
cp "$BINARY" "$stage/$name/seastate"
cp "$lib_dir/$lib" "$stage/$name/$lib"
cp "$lib_dir/LICENSE" "$stage/$name/onnxruntime-LICENSE"
cp "$lib_dir/ThirdPartyNotices.txt" "$stage/$name/onnxruntime-ThirdPartyNotices.txt"
cp "$REPO/README.md" "$REPO/LICENSE-MIT" "$REPO/LICENSE-APACHE" "$stage/$name/"
cp -r "$REPO/docs" "$stage/$name/docs"
archive="$OUT/$name.tar.gz"
# Written beside, renamed when whole.
tar -C "$stage" -czf "$archive.part" "$name"
mv "$archive.part" "$archive"
echo "$archive"
