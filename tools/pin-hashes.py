#!/usr/bin/env python3
"""Pin the SHA-256 of every file PyPI has for the pinned Python packages.

Usage:
    python3 tools/pin-hashes.py training/requirements.txt tests/interop/requirements.txt
    python3 tools/pin-hashes.py --onnxruntime 1.31.1                  # print the table
    python3 tools/pin-hashes.py --onnxruntime 1.31.1 --write build.rs # rewrite it there

Requirements files: each `name==version` line (with its `; marker`, if any) is rewritten
with one `--hash=sha256:...` continuation line per file (wheels and sdist, every platform
and Python version) that PyPI's simple index lists for that exact version, so that
`pip install --require-hashes -r FILE` verifies what it downloads. Existing `--hash` lines
are replaced; comments, blank lines and markers are kept. Every requirement must be pinned
with `==`; inline comments are refused (pip cannot take them between continuation lines).

`--onnxruntime VERSION` gives build.rs's block of `ORT_VERSION` and the table of every
onnxruntime wheel of that version with its SHA-256; with `--write build.rs` the block between
its BEGIN and END marker comments is replaced, otherwise it is printed.

The hashes are PyPI's own (the `hashes` of its simple index, PEP 691 JSON); nothing is
downloaded. Run it after a deliberate version bump and review the diff. Standard library only.
"""

import argparse
import json
import re
import sys
import urllib.request

INDEX = "https://pypi.org/simple"
ACCEPT = "application/vnd.pypi.simple.v1+json"
SDIST_EXTS = (".tar.gz", ".zip", ".tar.bz2", ".tgz")
BEGIN = "// BEGIN pinned onnxruntime wheels"
END = "// END pinned onnxruntime wheels"


def canonical(name):
    """PEP 503 normalised project name."""
    return re.sub(r"[-_.]+", "-", name).lower()


def file_name_version(filename):
    """(canonical project name, version) of a wheel or sdist file name; None for others."""
    if filename.endswith(".whl"):
        parts = filename[: -len(".whl")].split("-")
        return (canonical(parts[0]), parts[1].lower()) if len(parts) >= 5 else None
    for ext in SDIST_EXTS:
        if filename.endswith(ext):
            stem = filename[: -len(ext)]
            if "-" in stem:
                name, version = stem.rsplit("-", 1)
                return canonical(name), version.lower()
    return None


def files_of(index, name, version):
    """[(file name, sha256)] of every file of NAME==VERSION on the index, sorted by name."""
    url = "%s/%s/" % (index.rstrip("/"), canonical(name))
    request = urllib.request.Request(url, headers={"Accept": ACCEPT})
    with urllib.request.urlopen(request, timeout=60) as response:
        if not response.headers.get("Content-Type", "").startswith(ACCEPT):
            sys.exit("%s did not answer with the simple index JSON" % url)
        project = json.load(response)
    want = (canonical(name), version.lower())
    found = []
    for f in project["files"]:
        if file_name_version(f["filename"]) == want:
            sha256 = f.get("hashes", {}).get("sha256")
            if not sha256:
                sys.exit("%s: no sha256 for %s" % (url, f["filename"]))
            found.append((f["filename"], sha256))
    if not found:
        sys.exit("%s==%s: no files on %s" % (name, version, url))
    return sorted(found)


def logical_lines(text):
    """The file's lines with backslash continuations joined; comments and blanks kept."""
    out, pending = [], ""
    for line in text.splitlines():
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
        else:
            out.append(pending + line)
            pending = ""
    if pending:
        out.append(pending)
    return out


def requirement(line):
    """(name, version, marker) of a pinned requirement line, its --hash options dropped."""
    spec = re.sub(r"\s--hash=\S+", " ", " " + line).strip()
    if " #" in spec or spec.startswith("-"):
        sys.exit("cannot pin %r: one `name==version ; marker` per line, no options or "
                 "inline comments" % line)
    spec, _, marker = spec.partition(";")
    match = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s=]+)", spec.strip())
    if not match:
        sys.exit("cannot pin %r: not `name==version`" % line)
    return match.group(1), match.group(2), marker.strip()


def pin_requirements(path, index):
    with open(path) as f:
        lines = logical_lines(f.read())
    out = []
    for line in lines:
        if not line.strip() or line.lstrip().startswith("#"):
            out.append(line)
            continue
        name, version, marker = requirement(line)
        head = "%s==%s" % (name, version) + (" ; %s" % marker if marker else "")
        hashes = sorted({sha256 for _, sha256 in files_of(index, name, version)})
        out.append(" \\\n".join([head] + ["    --hash=sha256:" + h for h in hashes]))
        print("%s: %s==%s, %d files" % (path, name, version, len(hashes)), file=sys.stderr)
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def onnxruntime_block(version, index):
    wheels = [(n, h) for n, h in files_of(index, "onnxruntime", version) if n.endswith(".whl")]
    lines = [
        BEGIN + " (generated by tools/pin-hashes.py; do not edit by hand)",
        "// Every wheel PyPI has for onnxruntime %s, with the SHA-256 that PyPI's simple index" % version,
        "// (%s/onnxruntime/, PEP 691 JSON) gives for it. After a version bump:" % index.rstrip("/"),
        "//     python3 tools/pin-hashes.py --onnxruntime VERSION --write build.rs",
        'const ORT_VERSION: &str = "%s";' % version,
        "const ORT_WHEELS: &[(&str, &str)] = &[",
    ]
    for name, sha256 in wheels:
        lines += ["    (", '        "%s",' % name, '        "%s",' % sha256, "    ),"]
    lines += ["];", END]
    return "\n".join(lines) + "\n"


def write_block(path, block):
    with open(path) as f:
        text = f.read()
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        sys.exit("%s: no %r ... %r block" % (path, BEGIN, END))
    end = text.index("\n", end) + 1
    with open(path, "w") as f:
        f.write(text[:start] + block + text[end:])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("requirements", nargs="*", help="requirements files to rewrite")
    parser.add_argument("--onnxruntime", metavar="VERSION", help="build.rs's wheel table")
    parser.add_argument("--write", metavar="BUILD_RS", help="rewrite the table in this file")
    parser.add_argument("--index", default=INDEX, help="simple index URL (default: PyPI)")
    args = parser.parse_args()
    if not args.requirements and not args.onnxruntime:
        parser.error("give requirements files or --onnxruntime VERSION")
    if args.write and not args.onnxruntime:
        parser.error("--write needs --onnxruntime")
    for path in args.requirements:
        pin_requirements(path, args.index)
    if args.onnxruntime:
        block = onnxruntime_block(args.onnxruntime, args.index)
        if args.write:
            write_block(args.write, block)
        else:
            sys.stdout.write(block)


if __name__ == "__main__":
    main()
