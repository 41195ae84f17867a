# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Your own map
#
# utpp tracks lanes of real maps: an OpenDRIVE lane or route, a CommonRoad scenario's lanelet
# route, a Lanelet2 route (and waypoint files). This page runs one of each from the maps that
# come with the package (`utpp.sim.examples.MAPS`, each with its licence), first from Python,
# then from file to report on the command line. The runs are noise-free pure pursuit, one run
# each, so the page takes a few seconds. Everything is written into a temporary folder.

# %%
# %matplotlib inline
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import utpp
from utpp.sim.examples import EXAMPLES, MAPS

folder = tempfile.TemporaryDirectory(prefix="utpp-tutorial-map-")  # removed when the kernel ends
work = Path(folder.name)
print(sorted(p.name for p in MAPS.iterdir()))

# %% [markdown]
# ## An OpenDRIVE file
#
# `utpp.read_opendrive` reads the roads of a file (`utpp roads FILE` lists them on the command
# line). esmini's `curves.xodr` has one road of lines, clothoids and arcs.

# %%
curves = MAPS / "opendrive" / "esmini" / "curves.xodr"
network = utpp.read_opendrive(curves)
print(network.road_ids)

# %% [markdown]
# ## Your own experiment file on a lane of it
#
# An experiment file names the map, the road and the lane (`lane_id = -1`: the first lane right
# of the reference line, driven forward). This one is written from scratch; its keys are in the
# [experiment-file reference](../reference/schema.md).

# %%
experiment = work / "curves_pp.toml"
experiment.write_text(
    f"""
[road]
type = "opendrive"
file = "{curves.as_posix()}"
road_id = "{network.road_ids[0]}"
lane_id = -1

[vehicle]
wheelbase = 2.7
speed = 5.0
model = "exact"

[controller]
type = "pp"
lookahead_gain = 1.0
min_lookahead = 3.0

[noise]
enabled = false

[simulation]
dt = 0.1
steps = 2500
runs = 1
start_lateral = 0.5
start_heading_deg = 0.0
""",
    encoding="utf-8",
)
opendrive = utpp.run_config(utpp.load_config(experiment))
print(f"RMS lateral offset {1e3 * np.sqrt(np.mean(opendrive.lateral[0] ** 2)):.1f} mm")

# %% [markdown]
# ## A CommonRoad scenario and a Lanelet2 route
#
# The bundled experiment files `commonroad_route_pp` (12 lanelets of DEU_Starnberg, 780 m) and
# `lanelet2_route_pp` (9 lanelets of Lanelet2's `mapping_example.osm`, 335 m) name their routes
# by lanelet ids. They are read here as TOML and handed to `utpp.parse_config`, the folder of
# the bundled files given as `base_dir` so that their relative map paths resolve: the same way
# you would change a key from a script before running.


# %%
def bundled(name: str) -> utpp.ExperimentConfig:
    with open(EXAMPLES / f"{name}.toml", "rb") as f:
        raw = tomllib.load(f)
    return utpp.parse_config(raw, base_dir=EXAMPLES)


runs = {"OpenDRIVE lane (curves.xodr)": opendrive}
for label, name in (
    ("CommonRoad route", "commonroad_route_pp"),
    ("Lanelet2 route", "lanelet2_route_pp"),
):
    runs[label] = utpp.run_config(bundled(name))

# %%
fig, axes = plt.subplots(1, 3, figsize=(14, 4.5))
for ax, (label, result) in zip(axes, runs.items(), strict=True):
    path = result.poses[0, : int(result.rows[0]) if result.rows is not None else None, :2]
    ax.plot(path[:, 0], path[:, 1], lw=1.5, label="pure pursuit")
    ax.plot(path[0, 0], path[0, 1], "go", label="start")
    ax.set_title(label)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
fig.tight_layout()
plt.show()

for label, result in runs.items():
    n = int(result.rows[0]) if result.rows is not None else result.lateral.shape[1]
    e = result.lateral[0, :n]
    print(f"{label:28s} {n * result.dt:6.1f} s, RMS |e| {1e3 * np.sqrt(np.mean(e**2)):6.1f} mm")

# %% [markdown]
# ## From file to report on the command line
#
# `utpp examples NAME --out DIR` writes a bundled experiment with its map beside it, ready to
# edit; `utpp simulate` runs it into a result folder (which keeps a copy of the map with its
# SHA-256); `utpp report` writes a self-contained HTML page of the runs.


# %%
def cli(*args: str) -> str:
    done = subprocess.run(
        [sys.executable, "-m", "utpp.cli", *args], capture_output=True, text=True, check=True
    )
    return done.stdout


cli("examples", "opendrive_route_pp", "--out", str(work / "exp"))
cli("simulate", str(work / "exp" / "opendrive_route_pp.toml"), "--out", str(work / "run"))
cli("report", str(work / "run"))
print(sorted(p.name for p in (work / "run").iterdir()))

# %% [markdown]
# Open `report.html` of the result folder in a browser. More on maps (routes through
# junctions, lane changes, waypoint files, the checks on a file): [Maps and routes](../maps.md)
# and [Roads](../roads.md).
