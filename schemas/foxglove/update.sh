#!/usr/bin/env bash
# Regenerate (or, with --check, verify) the vendored Foxglove JSON Schemas in
# this directory from the npm package @foxglove/schemas at a pinned version.
#
#   schemas/foxglove/update.sh          # rewrite schemas/foxglove/<Name>.json
#   schemas/foxglove/update.sh --check  # compare with the committed files, exit 1 on any difference
#
# Needs node and npm, and access to the npm registry.
set -euo pipefail

# --- configuration ---------------------------------------------------------
PACKAGE="@foxglove/schemas"
VERSION="2.1.0"
# Foxglove schema names to vendor; each becomes <Name>.json in this directory.
NAMES=(
  FrameTransform
  SceneUpdate
  PoseInFrame
)
# ---------------------------------------------------------------------------

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"

mode=update
case "${1:-}" in
  "") ;;
  --check) mode=check ;;
  -h|--help)
    sed -n '2,8p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
    exit 0
    ;;
  *)
    echo "usage: $0 [--check]" >&2
    exit 2
    ;;
esac

for tool in node npm tar; do
  command -v "$tool" >/dev/null 2>&1 || { echo "error: '$tool' not found on PATH" >&2; exit 2; }
done

WORK="$(mktemp -d "${TMPDIR:-/tmp}/foxglove-schemas.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT

# Fetch and unpack the pinned package; its dist/ needs tslib at run time.
(
  cd "$WORK"
  tarball="$(npm pack "${PACKAGE}@${VERSION}" --silent)"
  tar -xzf "$tarball"
  printf '{ "name": "foxglove-schemas-extract", "private": true }\n' > package.json
  npm install --silent --no-audit --no-fund --no-package-lock "tslib@^2" >/dev/null
)

OUTDIR="$HERE"
if [[ "$mode" == check ]]; then
  OUTDIR="$WORK/generated"
  mkdir -p "$OUTDIR"
fi

# Write each schema with the byte layout Foxglove publishes in its repository
# (2-space indented JSON plus a trailing newline). Depending on the package
# version the export is named either foxglove_<Name> or <Name>.
(
  cd "$WORK"
  node - "$OUTDIR" "${NAMES[@]}" <<'EOF'
const fs = require('fs');
const path = require('path');
const [outDir, ...names] = process.argv.slice(2);
const mod = require('./package/dist/jsonschema/index.js');
let failed = false;
for (const name of names) {
  const schema = mod['foxglove_' + name] ?? mod[name];
  if (schema === undefined || schema === null || typeof schema !== 'object') {
    console.error(`error: schema '${name}' not found in package`);
    failed = true;
    continue;
  }
  fs.writeFileSync(path.join(outDir, name + '.json'), JSON.stringify(schema, null, 2) + '\n');
}
process.exit(failed ? 1 : 0);
EOF
)

if [[ "$mode" == update ]]; then
  echo "wrote ${#NAMES[@]} schema(s) from ${PACKAGE}@${VERSION} into ${HERE}: ${NAMES[*]}"
  exit 0
fi

# --check: byte-for-byte comparison of every listed schema.
status=0
for name in "${NAMES[@]}"; do
  committed="$HERE/$name.json"
  if [[ ! -f "$committed" ]]; then
    echo "MISSING: schemas/foxglove/$name.json (run schemas/foxglove/update.sh)" >&2
    status=1
  elif ! cmp -s "$committed" "$OUTDIR/$name.json"; then
    echo "DIFFERS: schemas/foxglove/$name.json does not match ${PACKAGE}@${VERSION}:" >&2
    diff -u "$committed" "$OUTDIR/$name.json" | head -n 40 >&2 || true
    status=1
  fi
done
# Any *.json here that is not in the list is stale.
for f in "$HERE"/*.json; do
  [[ -e "$f" ]] || continue
  base="$(basename "$f" .json)"
  listed=0
  for name in "${NAMES[@]}"; do [[ "$name" == "$base" ]] && listed=1; done
  if [[ $listed -eq 0 ]]; then
    echo "UNLISTED: schemas/foxglove/$base.json is not in NAMES of update.sh" >&2
    status=1
  fi
done

if [[ $status -eq 0 ]]; then
  echo "ok: ${#NAMES[@]} schema(s) match ${PACKAGE}@${VERSION}"
else
  echo "schemas/foxglove is out of date: run schemas/foxglove/update.sh and commit the result" >&2
fi
exit $status
