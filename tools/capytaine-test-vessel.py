#!/usr/bin/env python3
"""Solve the project's small test vessel with Capytaine and write its dataset as NetCDF.

The hull is a box barge of model scale (2.0 m x 0.4 m, draught 0.1 m; centre of gravity 0.02 m
below the waterline), meshed coarsely, with a lid on the waterplane against irregular
frequencies. Radiation and diffraction are solved on 16 frequencies (1.0-12.0 rad/s) and the
headings 0, 30, ..., 180 deg (the other side follows by port-starboard symmetry), in deep water,
rho = 1025 kg/m3. The result is fixtures/vessels/barge.nc (NetCDF-3, scipy's engine), the same
as NetCDF-4 (barge.nc4.nc), as Capytaine's WAMIT export (barge.1, .3, .hst), and with
Capytaine's motion RAOs (barge-rao.nc, variable RAO; and as a WAMIT .4, barge.4), beside
fixtures/vessels/barge.particulars.json, which the tests import.

Not run by the tests (it needs Capytaine from PyPI and a minute or two):

    python3 -m venv /tmp/capy && /tmp/capy/bin/pip install capytaine scipy
    /tmp/capy/bin/python tools/capytaine-test-vessel.py fixtures/vessels/barge.nc
"""
import sys

import numpy as np
import capytaine as cpt
from capytaine.io.xarray import separate_complex_values

L, B, T = 2.0, 0.4, 0.1
RHO, G = 1025.0, 9.81
COG = (0.0, 0.0, -0.02)


def barge():
    hull = cpt.mesh_parallelepiped(size=(L, B, 2 * T), center=(0, 0, 0), resolution=(20, 6, 4))
    hull = hull.immersed_part()
    lid = cpt.mesh_rectangle(size=(L, B), center=(0, 0, 0), resolution=(20, 6), normal=(0, 0, 1))
    body = cpt.FloatingBody(mesh=hull, lid_mesh=lid, dofs=cpt.rigid_body_dofs(rotation_center=COG),
                            center_of_mass=COG, name="barge")
    body.mass = RHO * L * B * T
    body.inertia_matrix = body.compute_rigid_body_inertia(rho=RHO)
    body.hydrostatic_stiffness = body.compute_hydrostatic_stiffness(rho=RHO, g=G)
    return body


def main(out):
    import xarray as xr
    body = barge()
    problems = xr.Dataset(coords={
        "omega": np.linspace(1.0, 12.0, 16),
        "wave_direction": np.radians(np.arange(0, 181, 30)),
        "radiating_dof": list(body.dofs),
        "water_depth": [np.inf],
        "rho": [RHO],
        "g": [G],
    })
    ds = cpt.BEMSolver().fill_dataset(problems, body, hydrostatics=True)
    stem = out[:-3] if out.endswith(".nc") else out
    # NetCDF-4, as Capytaine writes it where netCDF4 is installed ...
    cpt.export_dataset(stem + ".nc4.nc", ds)
    # ... NetCDF-3 (scipy's engine), with the same string coordinates ...
    nc3 = separate_complex_values(ds)
    for dof in ("radiating_dof", "influenced_dof"):
        nc3[dof] = nc3[dof].astype("str")
    nc3.to_netcdf(out, engine="scipy")
    # ... and Capytaine's own WAMIT export of the same solution (.1, .3, .hst).
    cpt.export_dataset(stem, ds, format="wamit", exports=("1", "3", "hst"))
    # The same with Capytaine's motion RAOs (potential damping only) as variable "RAO".
    with_rao = ds.assign(RAO=cpt.post_pro.rao(ds))
    rao3 = separate_complex_values(with_rao)
    for dof in ("radiating_dof", "influenced_dof"):
        rao3[dof] = rao3[dof].astype("str")
    rao3.to_netcdf(stem + "-rao.nc", engine="scipy")
    # Capytaine has no WAMIT .4 export: the same RAOs written here in WAMIT's .4 layout
    # (PER BETA I |xi| phase(deg) Re Im; WAMIT's e^{+iwt}, so the conjugate of Capytaine's
    # e^{-iwt} amplitudes; rotations per unit amplitude times ULEN = 1).
    write_wamit_4(stem + ".4", with_rao["RAO"])

    print(f"wrote {out}, {stem}.nc4.nc and {stem}.1/.3/.hst: "
          f"{len(ds.omega)} frequencies, {len(ds.wave_direction)} headings; {stem}-rao.nc and {stem}.4 with its RAOs")


def write_wamit_4(path, rao):
    dofs = [str(d) for d in rao.radiating_dof.values]
    with open(path, "w") as f:
        for omega in rao.omega.values:
            for beta in rao.wave_direction.values:
                for i, dof in enumerate(dofs, start=1):
                    x = np.conj(complex(rao.sel(omega=omega, wave_direction=beta, radiating_dof=dof).values))
                    f.write(f"{2 * np.pi / omega:14.6e}{np.degrees(beta):14.6e}{i:6d}"
                            f"{abs(x):14.6e}{np.degrees(np.angle(x)):14.6e}{x.real:14.6e}{x.imag:14.6e}\n")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "fixtures/vessels/barge.nc")
