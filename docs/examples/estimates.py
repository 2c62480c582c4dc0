"""Read seastate's estimates from annotated recordings with Foxglove's `mcap` package.

    python docs/examples/estimates.py annotated/*.mcap

For each file: the per-window estimates of /sea_state/estimate (Hs, Tp, sector, the 90 %
intervals, the domain flags) beside the label of /sea_state/truth whose validity covers the
window, as one JSON object per file on stdout: the number of windows, the mean relative Hs and
Tp errors, and how many windows' true Hs lies in its 90 % interval. Messages are JSON, so
nothing of seastate is needed to read them (docs/python.md).
"""

import json
import sys

from mcap.reader import make_reader


def nanos(t):
    return t["sec"] * 1_000_000_000 + t["nsec"]


def read(path):
    estimates, labels = [], []
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _, channel, message in reader.iter_messages(topics=["/sea_state/estimate", "/sea_state/truth"]):
            m = json.loads(message.data)
            (estimates if channel.topic == "/sea_state/estimate" else labels).append(m)
    return estimates, labels


def label_of(labels, start, end):
    for label in labels:
        v_from = nanos(label["valid_from"]) if label.get("valid_from") else 0
        v_to = nanos(label["valid_to"]) if label.get("valid_to") else float("inf")
        if v_from <= start and end <= v_to:
            return label
    return None


def summary(path):
    estimates, labels = read(path)
    hs_err, tp_err, covered, flagged = [], [], 0, 0
    for e in estimates:
        flagged += bool(e.get("flags"))
        truth = label_of(labels, nanos(e["window_start"]), nanos(e["window_end"]))
        if truth is None:
            continue
        hs_err.append(abs(e["hs"] - truth["hs"]) / truth["hs"])
        tp_err.append(abs(e["tp"] - truth["tp"]) / truth["tp"])
        lo, hi = e.get("hs_interval_90") or (None, None)
        covered += lo is not None and lo <= truth["hs"] <= hi
    mean = lambda xs: sum(xs) / len(xs) if xs else None
    return {
        "file": path,
        "windows": len(estimates),
        "labelled": len(hs_err),
        "flagged": flagged,
        "hs_mape_pct": None if not hs_err else 100 * mean(hs_err),
        "tp_mape_pct": None if not tp_err else 100 * mean(tp_err),
        "hs_in_interval_90": covered,
    }


if __name__ == "__main__":
    for p in sys.argv[1:]:
        print(json.dumps(summary(p)))
