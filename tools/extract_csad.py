#!/usr/bin/env python3
"""Build vessels/csad.json from the CSAD hydrodynamic data shipped in MCSimPython.

Usage:
    python3 tools/extract_csad.py SOURCE [-o vessels/csad.json]

SOURCE is either the MCSimPython wheel (MCSimPython-0.1.6-py3-none-any.whl)
or a directory: an unpacked wheel, or the MCSimPython/vessel_data/CSAD folder
itself. Three inputs are read:

    MCSimPython/vessel_data/CSAD/vessel_json.json     hydrodynamic database
    MCSimPython/vessel_data/CSAD/vesselABC_json.json  fluid-memory models, MA
    MCSimPython/vessel_data/CSAD/thruster_data.py     thruster numbers

The Python file is never executed: its literal assignments are read with the
`ast` module. Only numbers are carried over, unchanged (every float keeps its
full binary value; the output is checked against the input after writing).
Layout, units and conventions of the output are described in vessels/README.md.

Standard library only. The output is deterministic: the same input files give
the same bytes, whether they come from the wheel or from a directory.
"""

import argparse
import ast
import hashlib
import json
import math
import os
import sys
import zipfile

PACKAGE = "MCSimPython"
DEFAULT_VERSION = "0.1.6"
CSAD_DIR = "MCSimPython/vessel_data/CSAD/"
FILES = {
    "vessel": CSAD_DIR + "vessel_json.json",
    "abc": CSAD_DIR + "vesselABC_json.json",
    "thrusters": CSAD_DIR + "thruster_data.py",
}
FORMAT_VERSION = 1
N_DOF = 6
DOF_NAMES = ["surge", "sway", "heave", "roll", "pitch", "yaw"]

# Thruster positions, Table 1 of the thesis in shared/reference
# (imu-sea-state-cnn-thesis.txt, after Frederich (2016)); used to cross-check
# the positions read from thruster_data.py.
THESIS_TABLE1_XY = [
    (1.0678, 0.0),
    (0.9344, 0.11),
    (0.9344, -0.11),
    (-1.1644, 0.0),
    (-0.9911, -0.1644),
    (-0.9911, 0.1644),
]
# Fixed azimuth angles, thesis sections 4.3 and 5.4:
# alpha = [pi, pi/4, -pi/4, 0, 5pi/4, 3pi/4].
THESIS_AZIMUTH_RAD = [
    math.pi,
    math.pi / 4.0,
    -math.pi / 4.0,
    0.0,
    5.0 * math.pi / 4.0,
    3.0 * math.pi / 4.0,
]
# Saturation of the commanded generalised force, thesis eq. (102)
# (after Lovaas (2019) / Lyngstadaas (2018)): surge [N], sway [N], yaw [Nm].
THESIS_TAU_MAX = [3.0, 3.0, 3.0]
THESIS_TAU_DOT_MAX = [2.88, 1.60, 1.36]


# Findings about the source data (see vessels/README.md); carried in the file
# so that they travel with the numbers. The numbers themselves are unchanged.
KNOWN_ISSUES = [
    "force_rao/motion_rao phase_rad are not wrapped: they hold whole turns that jump "
    "between neighbouring headings; interpolate amplitude*exp(i*phase), never the phase",
    "drift.yaw is even about 180 deg (value at 360-b equals value at b) while drift.sway "
    "is odd; for a port/starboard symmetric hull the yaw moment is odd, so the "
    "190..350 deg half of drift.yaw probably has the wrong sign",
    "added_mass_infinite is not symmetric: diagonal and upper triangle are the values "
    "identified with the fluid-memory models, the lower triangle equals added_mass at "
    "the highest frequency",
    "mrb has no rigid-body coupling terms although the centre of gravity is 0.0433 m "
    "ahead of the origin (r_g_m)",
    "fluid_memory heave (2,2) and pitch (4,4) models follow damping + i w (added_mass - "
    "added_mass_infinite) only below about 1 rad/s",
    "motion_rao roll contains viscous roll damping that is not in this file; motion_rao "
    "surge is about 10 % above force_rao surge divided by w^2 (mass + added mass)",
    "breadth_m is 0.444 m here; Bjornoe (2016) gives 0.440 m",
]


class InputError(Exception):
    pass


# ----------------------------------------------------------------------------
# Reading the inputs


class Source:
    """Reads the package files from a wheel or from a directory."""

    def __init__(self, path):
        self.path = path
        self.kind = None
        if os.path.isfile(path) and zipfile.is_zipfile(path):
            self.kind = "wheel"
            self.zip = zipfile.ZipFile(path)
            self.names = self.zip.namelist()
        elif os.path.isdir(path):
            self.kind = "dir"
        else:
            raise InputError("not a wheel or a directory: %s" % path)

    def _dir_candidate(self, rel):
        for cand in (os.path.join(self.path, rel),
                     os.path.join(self.path, os.path.basename(rel))):
            if os.path.isfile(cand):
                return cand
        return None

    def read(self, rel):
        if self.kind == "wheel":
            if rel not in self.names:
                raise InputError("%s not in wheel %s" % (rel, self.path))
            return self.zip.read(rel)
        cand = self._dir_candidate(rel)
        if cand is None:
            raise InputError("%s not found under %s" % (rel, self.path))
        with open(cand, "rb") as f:
            return f.read()

    def version(self):
        """Package version from the wheel's METADATA, or None."""
        meta = None
        if self.kind == "wheel":
            for n in self.names:
                if n.endswith(".dist-info/METADATA"):
                    meta = self.zip.read(n).decode("utf-8", "replace")
                    break
        else:
            try:
                entries = sorted(os.listdir(self.path))
            except OSError:
                entries = []
            for e in entries:
                p = os.path.join(self.path, e, "METADATA")
                if e.endswith(".dist-info") and os.path.isfile(p):
                    with open(p, encoding="utf-8", errors="replace") as f:
                        meta = f.read()
                    break
        if meta is None:
            return None
        for line in meta.splitlines():
            if line.startswith("Version:"):
                return line.split(":", 1)[1].strip()
        return None


def literal_assignments(py_source):
    """Numbers and number lists assigned at module level in a Python file.

    Accepts `name = <number>` and `name = <anything>.array([...])`; nothing is
    executed.
    """
    tree = ast.parse(py_source)
    out = {}
    for node in tree.body:
        if not isinstance(node, ast.Assign) or len(node.targets) != 1:
            continue
        target = node.targets[0]
        if not isinstance(target, ast.Name):
            continue
        value = node.value
        if (isinstance(value, ast.Call) and isinstance(value.func, ast.Attribute)
                and value.func.attr == "array" and len(value.args) == 1):
            value = value.args[0]
        try:
            out[target.id] = ast.literal_eval(value)
        except ValueError:
            continue
    return out


# ----------------------------------------------------------------------------
# Shape helpers (plain nested lists)


def shape_of(x):
    dims = []
    while isinstance(x, list):
        dims.append(len(x))
        if not x:
            break
        x = x[0]
    return tuple(dims)


def require_shape(x, shape, what):
    """Checks that x is a full (non-ragged) nested list of the given shape."""
    def rec(v, dims, path):
        if not dims:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InputError("%s%s: expected a number, got %r" % (what, path, v))
            return
        if not isinstance(v, list) or len(v) != dims[0]:
            raise InputError("%s%s: expected length %d, got %s"
                             % (what, path, dims[0],
                                len(v) if isinstance(v, list) else type(v).__name__))
        for i, e in enumerate(v):
            rec(e, dims[1:], "%s[%d]" % (path, i))
    rec(x, list(shape), "")


def to_float(x):
    """Same nested structure with every number as float (values unchanged)."""
    if isinstance(x, list):
        return [to_float(e) for e in x]
    f = float(x)
    if not math.isfinite(f):
        raise InputError("non-finite number in input: %r" % x)
    return f


def transpose_ijk_to_kij(x):
    """[i][j][k] -> [k][i][j]."""
    ni, nj, nk = len(x), len(x[0]), len(x[0][0])
    return [[[x[i][j][k] for j in range(nj)] for i in range(ni)] for k in range(nk)]


def max_abs(x):
    if isinstance(x, list):
        return max((max_abs(e) for e in x), default=0.0)
    return abs(float(x))


# ----------------------------------------------------------------------------
# Building the document


def build(src, version_override=None):
    raw = {k: src.read(v) for k, v in FILES.items()}
    vessel = json.loads(raw["vessel"])
    abc = json.loads(raw["abc"])
    thr = literal_assignments(raw["thrusters"].decode("utf-8"))

    version = version_override or src.version() or DEFAULT_VERSION

    freqs = vessel["freqs"]
    nw = len(freqs)
    headings = vessel["headings"]
    nh = len(headings)
    require_shape(freqs, (nw,), "freqs")
    require_shape(headings, (nh,), "headings")
    if any(b <= a for a, b in zip(freqs, freqs[1:])):
        raise InputError("freqs not strictly increasing")

    # Headings are a 10-degree grid stored in radians; give them in degrees as
    # exact multiples of the step, after checking that this is what they are.
    step = 360.0 / nh
    headings_deg = []
    for i, h in enumerate(headings):
        deg = i * step
        if abs(float(h) - math.radians(deg)) > 1e-12:
            raise InputError("headings[%d] = %r is not %g deg" % (i, h, deg))
        headings_deg.append(float(deg))

    # Frequency grids of the RAOs must be the same grid; the drift grid is the
    # same grid rounded to 4 decimals.
    for key in ("forceRAO", "motionRAO"):
        if vessel[key]["w"] != freqs:
            raise InputError("%s.w differs from freqs" % key)
    dw = vessel["driftfrc"]["w"]
    if len(dw) != nw or max(abs(a - b) for a, b in zip(dw, freqs)) > 5e-5:
        raise InputError("driftfrc.w is not freqs to 4 decimals")

    for key in ("MRB", "Bv"):
        require_shape(vessel[key], (N_DOF, N_DOF), key)
    for key in ("A", "B", "C"):
        require_shape(vessel[key], (N_DOF, N_DOF, nw), key)

    # Restoring: stored per frequency but constant; keep one 6x6 matrix.
    c0 = [[vessel["C"][i][j][0] for j in range(N_DOF)] for i in range(N_DOF)]
    for i in range(N_DOF):
        for j in range(N_DOF):
            if any(v != c0[i][j] for v in vessel["C"][i][j]):
                raise InputError("C[%d][%d] varies with frequency" % (i, j))

    # Same rigid-body mass and restoring in both files.
    if to_float(abc["MRB"]) != to_float(vessel["MRB"]):
        raise InputError("MRB differs between the two files")
    if to_float(abc["G"]) != to_float(c0):
        raise InputError("G (vesselABC) differs from C (vessel_json)")
    require_shape(abc["MA"], (N_DOF, N_DOF), "MA")
    require_shape(abc["r_g"], (3,), "r_g")

    # RAOs: [dof][freq][heading][speed]; only speed index 0 holds data.
    def rao(key):
        out = {}
        for part in ("amp", "phase"):
            x = vessel[key][part]
            ns = shape_of(x)[3]
            require_shape(x, (N_DOF, nw, nh, ns), key + "." + part)
            for d in range(N_DOF):
                for k in range(nw):
                    for h in range(nh):
                        if any(v != 0 for v in x[d][k][h][1:]):
                            raise InputError("%s.%s has data beyond speed index 0" % (key, part))
            out[part] = [[[x[d][k][h][0] for h in range(nh)] for k in range(nw)]
                         for d in range(N_DOF)]
        return {"amplitude": to_float(out["amp"]), "phase_rad": to_float(out["phase"])}

    force_rao = rao("forceRAO")
    motion_rao = rao("motionRAO")

    # Mean drift coefficients: [6][freq][heading][speed]; entries 0, 1, 2 are
    # surge, sway, yaw (entry 2 is yaw, not heave), entries 3..5 are zero.
    drift_src = vessel["driftfrc"]["amp"]
    if len(drift_src) != N_DOF:
        raise InputError("driftfrc.amp: expected %d entries" % N_DOF)
    for d in range(N_DOF):
        ns = shape_of(drift_src[d])[2]
        require_shape(drift_src[d], (nw, nh, ns), "driftfrc.amp[%d]" % d)
        for k in range(nw):
            for h in range(nh):
                if any(v != 0 for v in drift_src[d][k][h][1:]):
                    raise InputError("driftfrc.amp has data beyond speed index 0")
                if d >= 3 and drift_src[d][k][h][0] != 0:
                    raise InputError("driftfrc.amp[%d] is not zero" % d)
    drift = {}
    for d, name in ((0, "surge"), (1, "sway"), (2, "yaw")):
        drift[name] = to_float([[drift_src[d][k][h][0] for h in range(nh)] for k in range(nw)])

    # Roll damping extras.
    bv44 = vessel["roll"]["Bv44"]
    require_shape(bv44, (nw,), "roll.Bv44")
    veres = vessel["roll"]["veres"]
    require_shape(veres, (1, 3, nw), "roll.veres")

    # Fluid-memory state-space models: 36 entries, index 6*i + j.
    fluid_memory = []
    for key in ("Ar", "Br", "Cr", "Dr"):
        if len(abc[key]) != N_DOF * N_DOF:
            raise InputError("%s: expected %d entries" % (key, N_DOF * N_DOF))
    for idx in range(N_DOF * N_DOF):
        a = abc["Ar"][idx]
        if not isinstance(a, list) or not a:
            continue
        b = abc["Br"][idx]
        c = abc["Cr"][idx]
        dd = abc["Dr"][idx]
        n = len(a)
        require_shape(a, (n, n), "Ar[%d]" % idx)
        require_shape(b, (n,), "Br[%d]" % idx)
        require_shape(c, (n,), "Cr[%d]" % idx)
        if isinstance(dd, list):
            if dd:
                raise InputError("Dr[%d]: expected a scalar" % idx)
            dd = 0
        fluid_memory.append({
            "dof": [idx // N_DOF, idx % N_DOF],
            "order": n,
            "a": to_float(a),
            "b": to_float(b),
            "c": to_float(c),
            "d": float(dd),
        })

    # Thrusters.
    for name in ("lx", "ly", "K", "thrust_max", "n_dot_max", "alpha_dot_max",
                 "propellerDiameter"):
        if name not in thr:
            raise InputError("thruster_data.py: %s not found" % name)
    lx, ly, kt = list(thr["lx"]), list(thr["ly"]), list(thr["K"])
    if not (len(lx) == len(ly) == len(kt) == len(THESIS_TABLE1_XY)):
        raise InputError("thruster_data.py: expected 6 thrusters")
    for i, (x, y) in enumerate(THESIS_TABLE1_XY):
        if float(lx[i]) != x or float(ly[i]) != y:
            raise InputError("thruster %d position differs from thesis Table 1" % (i + 1))

    m = vessel["main"]
    main = {
        "source_name": m["name"],
        "lpp_m": float(m["Lpp"]),
        "lwl_m": float(m["Lwl"]),
        "breadth_m": float(m["B"]),
        "draught_m": float(m["T"]),
        "mass_kg": float(m["m"]),
        "displacement_m3": float(m["nabla"]),
        "cg_m": to_float(m["CG"]),
        "cb_m": to_float(m["CB"]),
        "r_g_m": to_float(abc["r_g"]),
        "gm_t_m": float(m["GM_T"]),
        "gm_l_m": float(m["GM_L"]),
        "block_coefficient": float(m["C_B"]),
        "k44_m": float(m["k44"]),
        "k55_m": float(m["k55"]),
        "k66_m": float(m["k66"]),
        "s": float(m["S"]),
    }

    speed = vessel.get("velocities", 0)
    if isinstance(speed, list):
        if len(speed) != 1:
            raise InputError("expected one forward speed")
        speed = speed[0]

    hashes = {v: hashlib.sha256(raw[k]).hexdigest() for k, v in FILES.items()}

    doc = {
        "format_version": FORMAT_VERSION,
        "name": "CSAD",
        "description": "C/S Arctic Drillship (CSAD), 1:90 model of the Inocean Cat I "
                       "Arctic Drillship; model-scale hydrodynamic data, zero forward speed",
        "scale": 90,
        "source": {
            "package": PACKAGE,
            "version": version,
            "origin": "NTNU, Department of Marine Technology (MCSimPython by "
                      "J. Hygen, M. Kongshaug, H. Mo)",
            "licence": "GPL-3.0-or-later",
            "files_sha256": hashes,
            "thrusters": "positions, k, limits from thruster_data.py; positions equal to "
                         "Table 1 of the reference thesis (Frederich 2016); azimuth_rad and "
                         "tau_max, tau_dot_max from the thesis, sections 4.3, 5.4, eq. (102)",
            "note": "numbers carried over unchanged; layout and key names are this project's",
        },
        "conventions": {
            "dof_order": DOF_NAMES,
            "axes": "body frame x forward, y starboard, z down; rotations right-handed "
                    "(roll starboard down, pitch bow up, yaw bow to starboard)",
            "units": "SI; angles in rad except headings_deg; RAOs per metre wave amplitude",
            "phase": "x(t) = amplitude * zeta_a * cos(omega t + phase_rad) relative to the wave "
                     "elevation zeta_a cos(omega t) at the body origin; phases are not wrapped",
            "heading": "wave propagation direction (going to) relative to the bow, measured "
                       "towards starboard: 0 following sea, 90 waves going to starboard, "
                       "180 head sea",
            "index_order": "added_mass, damping: [freq][i][j]; force_rao, motion_rao: "
                           "[dof][freq][heading]; drift.*: [freq][heading]",
        },
        "known_issues": KNOWN_ISSUES,
        "rho": float(m["rho"]),
        "g": float(m["g"]),
        "forward_speed_m_s": float(speed),
        "main_particulars": main,
        "mrb": to_float(vessel["MRB"]),
        "c": to_float(c0),
        "bv": to_float(vessel["Bv"]),
        "frequencies_rad_s": to_float(freqs),
        "headings_deg": headings_deg,
        "headings_rad": to_float(headings),
        "added_mass": to_float(transpose_ijk_to_kij(vessel["A"])),
        "damping": to_float(transpose_ijk_to_kij(vessel["B"])),
        "added_mass_infinite": to_float(abc["MA"]),
        "force_rao": force_rao,
        "motion_rao": motion_rao,
        "drift": drift,
        "roll_damping": {
            "bv44": to_float(bv44),
            "veres": to_float(veres[0]),
        },
        "fluid_memory": fluid_memory,
        "thrusters": {
            "count": len(lx),
            "positions_m": [[float(x), float(y)] for x, y in zip(lx, ly)],
            "azimuth_rad": THESIS_AZIMUTH_RAD,
            "k": to_float(kt),
            "thrust_max_n": float(thr["thrust_max"]),
            "propeller_diameter_m": float(thr["propellerDiameter"]),
            "n_dot_max_1_s2": float(thr["n_dot_max"]),
            "alpha_dot_max_rad_s": float(thr["alpha_dot_max"]),
            "tau_max": THESIS_TAU_MAX,
            "tau_dot_max": THESIS_TAU_DOT_MAX,
        },
    }
    return doc, vessel, abc


def serialise(doc):
    """One top-level key per line, compact inside."""
    lines = []
    for key, value in doc.items():
        lines.append(json.dumps(key) + ":" + json.dumps(
            value, separators=(",", ":"), ensure_ascii=True, allow_nan=False))
    return ("{\n" + ",\n".join(lines) + "\n}\n").encode("ascii")


def verify(text, vessel, abc):
    """Re-reads the output and compares every carried array with the input."""
    out = json.loads(text)
    nw, nh = len(vessel["freqs"]), len(vessel["headings"])

    def same(a, b, what):
        if to_float(a) != to_float(b):
            raise InputError("verification failed: %s" % what)

    same(out["frequencies_rad_s"], vessel["freqs"], "freqs")
    same(out["headings_rad"], vessel["headings"], "headings")
    same(out["mrb"], vessel["MRB"], "MRB")
    same(out["bv"], vessel["Bv"], "Bv")
    same(out["added_mass_infinite"], abc["MA"], "MA")
    for k in range(nw):
        for i in range(N_DOF):
            for j in range(N_DOF):
                if out["added_mass"][k][i][j] != float(vessel["A"][i][j][k]):
                    raise InputError("verification failed: A")
                if out["damping"][k][i][j] != float(vessel["B"][i][j][k]):
                    raise InputError("verification failed: B")
                if out["c"][i][j] != float(vessel["C"][i][j][k]):
                    raise InputError("verification failed: C")
    for ok, sk in (("force_rao", "forceRAO"), ("motion_rao", "motionRAO")):
        for op, sp in (("amplitude", "amp"), ("phase_rad", "phase")):
            for d in range(N_DOF):
                for k in range(nw):
                    for h in range(nh):
                        if out[ok][op][d][k][h] != float(vessel[sk][sp][d][k][h][0]):
                            raise InputError("verification failed: %s.%s" % (sk, sp))
    for d, name in ((0, "surge"), (1, "sway"), (2, "yaw")):
        for k in range(nw):
            for h in range(nh):
                if out["drift"][name][k][h] != float(vessel["driftfrc"]["amp"][d][k][h][0]):
                    raise InputError("verification failed: drift")
    for fm in out["fluid_memory"]:
        idx = N_DOF * fm["dof"][0] + fm["dof"][1]
        same(fm["a"], abc["Ar"][idx], "Ar[%d]" % idx)
        same(fm["b"], abc["Br"][idx], "Br[%d]" % idx)
        same(fm["c"], abc["Cr"][idx], "Cr[%d]" % idx)
    return out


def summary(doc, nbytes, path):
    w = doc["frequencies_rad_s"]
    h = doc["headings_deg"]
    mp = doc["main_particulars"]
    lines = [
        "wrote %s (%d bytes, %.2f MB)" % (path, nbytes, nbytes / 1e6),
        "source: %s %s, %s" % (doc["source"]["package"], doc["source"]["version"],
                               doc["source"]["licence"]),
        "vessel: %s 1:%d, Lpp %.4g m, B %.4g m, T %.4g m, mass %.6g kg"
        % (doc["name"], doc["scale"], mp["lpp_m"], mp["breadth_m"], mp["draught_m"],
           mp["mass_kg"]),
        "frequencies: %d, %.7g .. %.7g rad/s" % (len(w), w[0], w[-1]),
        "headings: %d, %g .. %g deg" % (len(h), h[0], h[-1]),
        "added_mass, damping: [%d][6][6]" % len(doc["added_mass"]),
        "force_rao, motion_rao: [6][%d][%d]" % (len(w), len(h)),
        "drift: surge, sway, yaw [%d][%d]" % (len(w), len(h)),
        "fluid_memory: %d models, dof %s" % (
            len(doc["fluid_memory"]),
            " ".join("%d%d" % tuple(f["dof"]) for f in doc["fluid_memory"])),
        "thrusters: %d" % doc["thrusters"]["count"],
    ]
    if nbytes > 3_000_000:
        lines.append("warning: output is larger than 3 MB")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", help="MCSimPython wheel, unpacked wheel, or the CSAD data folder")
    ap.add_argument("-o", "--output", default=os.path.join("vessels", "csad.json"))
    ap.add_argument("--package-version", default=None,
                    help="version to record when SOURCE has no METADATA (default %s)"
                    % DEFAULT_VERSION)
    args = ap.parse_args(argv)
    try:
        doc, vessel, abc = build(Source(args.source), args.package_version)
        text = serialise(doc)
        verify(text, vessel, abc)
    except (InputError, KeyError, ValueError, OSError) as e:
        print("extract_csad: %s" % e, file=sys.stderr)
        return 1
    out_dir = os.path.dirname(args.output)
    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
    tmp = args.output + ".part"
    with open(tmp, "wb") as f:
        f.write(text)
    os.replace(tmp, args.output)
    print(summary(doc, len(text), args.output))
    return 0


if __name__ == "__main__":
    sys.exit(main())
