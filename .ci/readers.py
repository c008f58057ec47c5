"""hydrokit's snapshots read by the tools users load them with.

Run by .ci/run inside the virtual environment it makes (h5py, swiftsimio,
yt, tomli-w, pandas), with a hydrokit binary built with the `hdf5` feature:

    python .ci/readers.py path/to/hydrokit WORKDIR

1. SPH runs written as CSV, HDF5 and VTK: swiftsimio loads the HDF5
   snapshot of a 2-D Gresho vortex and yt's SWIFT frontend that of a 3-D
   uniform box, and the positions, densities, velocities, masses, box, time
   and units must be those of the CSV of the same step (bit for bit for the
   data); the VTK file's arrays must be the CSV's too.
2. A mesh run (2-D Sedov blast) written the same way: yt's Athena++
   frontend loads the .athdf snapshot, whose cells, densities, pressures,
   domain and time must be the CSV's; the XDMF file must describe the
   datasets that are in the file; the VTK image data must hold the CSV's
   cells.
3. Initial conditions written by h5py in the SWIFT layout, made from the
   particles of a built-in generator (the initial snapshot of a run), are run
   by `hydrokit run` to the same final state as the built-in generator.
4. The README's Python snippets run.

Each check prints one line; any failure raises and exits non-zero.
"""

import csv
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import swiftsimio
import tomli_w
import yt

yt.set_log_level(40)

HYDROKIT = Path(sys.argv[1]).resolve()
WORK = Path(sys.argv[2]).resolve()
WORK.mkdir(parents=True, exist_ok=True)


def run(*args):
    """Runs hydrokit; its output goes to our stdout."""
    cmd = [str(HYDROKIT), *map(str, args)]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def read_csv(path):
    """A hydrokit CSV snapshot as a dict of float arrays."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    names = [n.strip() for n in rows[0]]
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    return {n: data[:, k] for k, n in enumerate(names)}


def same(label, got, want):
    got = np.asarray(got, dtype=float)
    want = np.asarray(want, dtype=float)
    if got.shape != want.shape or not np.array_equal(got, want):
        diff = np.max(np.abs(got - want)) if got.shape == want.shape else "shape"
        raise SystemExit(f"FAIL {label}: differs from the CSV (max |diff| {diff}, shapes {got.shape} {want.shape})")
    print(f"ok   {label}: {got.size} values identical to the CSV")


def close(label, got, want, rtol):
    got = np.asarray(got, dtype=float)
    want = np.asarray(want, dtype=float)
    err = np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-300))
    if got.shape != want.shape or not err <= rtol:
        raise SystemExit(f"FAIL {label}: max relative difference {err:.3e} > {rtol:g}")
    print(f"ok   {label}: max relative difference {err:.3e} (<= {rtol:g})")


def vtk_arrays(path):
    """The named DataArrays of a VTK XML ASCII file."""
    root = ET.parse(path).getroot()
    out = {}
    for a in root.iter("DataArray"):
        name = a.get("Name")
        values = np.array([float(v) for v in (a.text or "").split()])
        comps = int(a.get("NumberOfComponents", "1"))
        out[name] = values.reshape(-1, comps) if comps > 1 else values
    return root, out


# 1. SPH: swiftsimio and yt on the SWIFT-layout snapshot.
sph = WORK / "gresho"
run("run", "gresho", "--out", sph, "-q", "--set", "initial.resolution=24",
    "--set", "t_end=0.02", "--set", 'output.formats=["csv","hdf5","vtk"]')
ref = read_csv(sph / "snapshot_0001.csv")
n = len(ref["x"])
snap = sph / "snapshot_0001.hdf5"

data = swiftsimio.load(str(snap))
coords = data.gas.coordinates
same("swiftsimio gas.coordinates x", coords[:, 0].value, ref["x"])
same("swiftsimio gas.coordinates y", coords[:, 1].value, ref["y"])
same("swiftsimio gas.velocities vx", data.gas.velocities[:, 0].value, ref["vx"])
same("swiftsimio gas.densities", data.gas.densities.value, ref["rho"])
same("swiftsimio gas.masses", data.gas.masses.value, ref["m"])
same("swiftsimio gas.internal_energies", data.gas.internal_energies.value, ref["u"])
same("swiftsimio metadata.boxsize", data.metadata.boxsize.value, [1.0, 1.0, 1.0])
summary_time = 0.02
same("swiftsimio metadata.time", [data.metadata.time.value], [summary_time])
assert str(coords.units) == "cm", coords.units
assert str(data.gas.densities.units) == "g/cm**3", data.gas.densities.units
print("ok   swiftsimio units: coordinates cm, densities g/cm**3 (code units = cgs)")
ratio = data.gas.smoothing_lengths.value / ref["h"]
assert np.allclose(ratio, ratio[0], rtol=1e-12, atol=0), "SmoothingLengths are not a fixed multiple of h"
print(f"ok   swiftsimio smoothing lengths = {ratio[0]:.6f} x hydrokit h (SWIFT's 2 sigma)")

root, arrays = vtk_arrays(sph / "snapshot_0001.vtp")
same("VTK .vtp points x", arrays["position"][:, 0], ref["x"])
same("VTK .vtp rho", arrays["rho"], ref["rho"])
pvd = ET.parse(sph / "snapshots.pvd").getroot()
files = [d.get("file") for d in pvd.iter("DataSet")]
assert files == ["snapshot_0000.vtp", "snapshot_0001.vtp"], files
print("ok   snapshots.pvd lists the two VTK snapshots")

# yt's SWIFT frontend indexes three periodic axes (its particle index fails
# on a 2-D file), so it reads a 3-D run: a jittered uniform box.
box = WORK / "uniform-box"
run("run", "uniform-box", "--out", box, "-q", "--set", "initial.resolution=10",
    "--set", 'initial.lattice="jittered"', "--set", "t_end=0.01",
    "--set", 'output.formats=["csv","hdf5"]')
ref = read_csv(box / "snapshot_0001.csv")
ds = yt.load(str(box / "snapshot_0001.hdf5"))
assert type(ds).__name__ == "SwiftDataset", type(ds)
same("yt domain_right_edge", ds.domain_right_edge.to("cm").value, [1.0, 1.0, 1.0])
assert ds.dimensionality == 3, ds.dimensionality
assert all(ds.periodicity), ds.periodicity
same("yt current_time", [float(ds.current_time.to("s"))], [0.01])
ad = ds.all_data()
order = np.argsort(ad["PartType0", "ParticleIDs"].value)
for axis, name in enumerate("xyz"):
    same(f"yt PartType0 Coordinates {name}", ad["PartType0", "Coordinates"][order, axis].to("cm").value, ref[name])
same("yt PartType0 Densities", ad["PartType0", "Densities"][order].to("g/cm**3").value, ref["rho"])
same("yt PartType0 Masses", ad["PartType0", "Mass"][order].to("g").value, ref["m"])
print(f"ok   yt loads the SPH snapshot as SWIFT: {len(order)} gas particles, 3-D, periodic")

# 2. Mesh: yt's Athena++ frontend on the .athdf snapshot, the XDMF, the VTK.
mesh = WORK / "sedov-mesh"
run("run", "sedov-mesh", "--out", mesh, "-q", "--set", "initial.resolution=32",
    "--set", "t_end=0.01", "--set", 'output.formats=["csv","hdf5","vtk"]')
ref = read_csv(mesh / "snapshot_0001.csv")
athdf = mesh / "snapshot_0001.athdf"
ds = yt.load(str(athdf))
assert type(ds).__name__ == "AthenaPPDataset", type(ds)
same("yt domain_dimensions", ds.domain_dimensions, [32, 32, 1])
same("yt domain_left_edge", ds.domain_left_edge.value[:2], [-0.5, -0.5])
same("yt domain_right_edge", ds.domain_right_edge.value[:2], [0.5, 0.5])
same("yt current_time", [float(ds.current_time.value)], [0.01])
grid = ds.covering_grid(0, ds.domain_left_edge, ds.domain_dimensions)
# covering_grid is indexed [x, y, z]; the CSV is flat with x fastest.
rho = grid["athena_pp", "rho"].value[:, :, 0].T.ravel()
press = grid["athena_pp", "press"].value[:, :, 0].T.ravel()
xc = grid["index", "x"].value[:, :, 0].T.ravel()
same("yt Athena++ cell centres x", xc, ref["x"])
same("yt Athena++ rho", rho, ref["rho"])
same("yt Athena++ press", press, ref["p"])

xdmf = ET.parse(str(athdf) + ".xdmf").getroot()
with h5py.File(athdf, "r") as f:
    for item in xdmf.iter("DataItem"):
        if item.get("Format") == "HDF":
            fname, dset = item.text.strip().split(":")
            assert fname == athdf.name, fname
            dims = tuple(int(v) for v in item.get("Dimensions").split())
            assert f[dset].shape == dims, (dset, f[dset].shape, dims)
    names = [a.get("Name") for a in xdmf.iter("Attribute")]
    assert names[:2] == ["rho", "press"], names
print("ok   XDMF: every HDF dataset it names is in the .athdf with its dimensions")

root, arrays = vtk_arrays(mesh / "snapshot_0001.vti")
image = root.find("ImageData")
assert image.get("WholeExtent") == "0 32 0 32 0 1", image.get("WholeExtent")
same("VTK .vti rho", arrays["rho"], ref["rho"])
same("VTK .vti p", arrays["p"], ref["p"])

# 3. SWIFT-layout initial conditions written by h5py, against the built-in
#    generator that made the same particles.
built = WORK / "gresho-built-in"
run("run", "gresho", "--out", built, "-q", "--set", "initial.resolution=24", "--set", "t_end=0.02")
start = read_csv(built / "snapshot_0000.csv")
n = len(start["x"])
ics = WORK / "gresho-ics.hdf5"
with h5py.File(ics, "w") as f:
    h = f.create_group("Header")
    h.attrs["BoxSize"] = [1.0, 1.0, 1.0]
    h.attrs["Dimension"] = 2
    h.attrs["NumPart_ThisFile"] = [n, 0, 0, 0, 0, 0]
    h.attrs["NumPart_Total"] = [n, 0, 0, 0, 0, 0]
    h.attrs["NumPart_Total_HighWord"] = [0] * 6
    h.attrs["MassTable"] = [0.0] * 6
    h.attrs["Flag_Entropy_ICs"] = 0
    h.attrs["NumFilesPerSnapshot"] = 1
    g = f.create_group("PartType0")
    zeros = np.zeros(n)
    g["Coordinates"] = np.column_stack([start["x"], start["y"], zeros])
    g["Velocities"] = np.column_stack([start["vx"], start["vy"], zeros])
    g["Masses"] = start["m"]
    g["InternalEnergy"] = start["u"]
    g["ParticleIDs"] = np.arange(1, n + 1, dtype=np.uint64)
print(f"ok   h5py wrote {ics.name}: {n} particles in the SWIFT layout (no smoothing lengths)")

scene = tomllib.loads(subprocess.run([str(HYDROKIT), "show", "gresho"], check=True,
                                     capture_output=True, text=True).stdout)
scene["name"] = "gresho-from-file"
scene["t_end"] = 0.02
scene["initial"] = {"generator": "file", "path": ics.name}
scene_file = WORK / "gresho-from-file.toml"
scene_file.write_text(tomli_w.dumps(scene))
from_file = WORK / "gresho-from-file"
run("run", scene_file, "--out", from_file, "-q")
a = read_csv(built / "snapshot_0001.csv")
b = read_csv(from_file / "snapshot_0001.csv")
same("IC file run: particle IDs kept", b["id"], np.arange(1, n + 1))
# The two runs differ only in the h–rho iteration's starting guess (the
# built-in lattice spacing against the file's mean spacing) and so in where
# it stops within its tolerance; positions move by far less.
close("IC file run: final x", b["x"], a["x"], 1e-12)
close("IC file run: final rho", b["rho"], a["rho"], 1e-12)
close("IC file run: final vx", b["vx"] + 1.0, a["vx"] + 1.0, 1e-12)
close("IC file run: final u", b["u"], a["u"], 1e-12)

# 4. The README's Python snippets, run as a newcomer would after
#    `hydrokit run sod` with HDF5 output (the initial-conditions snippet
#    gets arrays of its own).
import re

snippets = WORK / "readme"
snippets.mkdir(exist_ok=True)
subprocess.run([str(HYDROKIT), "run", "sod", "-q", "--set", 'output.formats=["csv","hdf5"]'],
               check=True, cwd=snippets)
readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
assert len(blocks) >= 3, f"{len(blocks)} Python snippets in the README"
import os

os.chdir(snippets)
k = 16
for i, block in enumerate(blocks):
    namespace = {"x": (np.arange(k) + 0.5) / k, "y": np.full(k, 0.5), "vx": np.zeros(k),
                 "vy": np.zeros(k), "m": np.full(k, 1.0 / k), "u": np.full(k, 1.5)}
    exec(compile(block, f"README.md python snippet {i + 1}", "exec"), namespace)
    print(f"ok   README Python snippet {i + 1} of {len(blocks)} runs")
print("all reader checks passed")
