"""One CSAD case in MCSimPython 0.1.6, timed: the reference for seastate's speed ratio.

The case (design notes, "Peers to measure against"): 40 s, RK4 at dt = 0.01 s, 100 wave
components of a modified Pierson-Moskowitz sea (Hs 0.05 m, Tp 1.1 s, head sea, frequencies
equally spaced over [0.5, 4] wp, random phases), first-order wave loads only, no DP, 6 DOF.
Prints one JSON line: {"seconds": wall time of the time loop, "steps": 4000}.
"""
import json
import time

import numpy as np
from MCSimPython.simulator.csad import CSAD_DP_6DOF
from MCSimPython.waves.wave_loads import WaveLoad
from MCSimPython.waves.wave_spectra import ModifiedPiersonMoskowitz


def main():
    dt, duration, n = 0.01, 40.0, 100
    hs, tp = 0.05, 1.1
    wp = 2 * np.pi / tp
    freqs = np.linspace(0.5 * wp, 4.0 * wp, n)
    _, spectrum = ModifiedPiersonMoskowitz(freqs)(hs, tp)
    amps = np.sqrt(2 * spectrum * (freqs[1] - freqs[0]))
    eps = np.random.default_rng(1).uniform(0, 2 * np.pi, n)
    angles = np.full(n, np.pi)
    vessel = CSAD_DP_6DOF(dt, method="RK4")
    loads = WaveLoad(amps, freqs, eps, angles, config_file=vessel._config_file, interpolate=True)
    steps = int(round(duration / dt))
    start = time.perf_counter()
    for k in range(steps):
        tau = loads(k * dt, vessel.get_eta())
        vessel.integrate(0.0, 0.0, tau)
    seconds = time.perf_counter() - start
    assert np.all(np.isfinite(vessel.get_eta()))
    print(json.dumps({"seconds": seconds, "steps": steps}))


if __name__ == "__main__":
    main()
