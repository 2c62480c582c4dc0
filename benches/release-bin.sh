# Sourced by the benchmark scripts: cd to the repository and set BIN to the seastate binary
# they time, SEASTATE_BIN when given (an already built one), else the release build.
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"
BIN="${SEASTATE_BIN:-}"
if [[ -z "$BIN" ]]; then
  cargo build --release --quiet
  BIN="$REPO/target/release/seastate"
fi
