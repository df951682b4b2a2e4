"""The twin from a notebook: a study over marker noise, its error plotted
against the noise, and a registration fitted to the example observations.

Run from the repository root, after building the package (docs/python.md):

    python examples/python/noise_study.py [--out FIGURE.png]
"""

import argparse
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import needle_twin as nt

parser = argparse.ArgumentParser()
parser.add_argument("--out", default="noise_study.png", help="the figure (PNG)")
args = parser.parse_args()

# 1. A study over marker noise: the main job at each noise, as
#    `needle-twin sweep examples/python/noise.toml` runs it; its tables as Arrow.
with tempfile.TemporaryDirectory() as tables:
    study = nt.sweep("examples/python/noise.toml", out=tables)
    targets = study.targets.to_pandas()
inserted = targets[targets["inserted"]]
by_noise = inserted.groupby("markers.noise_mm")[["error_registration_mm", "placement_error_mm", "biopsy_error_mm"]]
mean, sd = by_noise.mean(), by_noise.std()
print("mean over inserted targets, mm (3 trials x 30 targets per noise):")
print(mean.round(3).to_string())

# 2. The figure: error against noise, mean and one SD.
fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
for column, label in [
    ("error_registration_mm", "registration part of the 3D error"),
    ("placement_error_mm", "placement error (across the needle)"),
    ("biopsy_error_mm", "biopsy error (tip to the moved target)"),
]:
    ax.errorbar(mean.index, mean[column], yerr=sd[column], marker="o", capsize=3, label=label)
ax.set_xscale("log", base=2)
ax.set_xticks(mean.index, [f"{v:g}" for v in mean.index])
ax.set_xlabel("marker noise, mm (1 sigma)")
ax.set_ylabel("error at the gland, mm")
ax.set_title("needle-twin: error against marker noise (default scenario, clinical tissue)")
ax.grid(alpha=0.3)
ax.legend(fontsize=8, loc="upper left")
ax.set_ylim(0, None)
fig.tight_layout()
fig.savefig(args.out)
print(f"figure: {args.out}")

# 3. A registration fitted to the example observations (the scanner's
#    marker positions at each pose), then the main job with it.
scenario = nt.Scenario.load()
observations = pd.read_csv("assets/observations.csv")
registration = scenario.calibrate(observations)
print(f"registration from {len(observations)} observations: FRE {registration.fre_mm:.3f} mm, "
      f"{registration.outliers.num_rows} outliers")
print(np.array2string(registration.matrix, precision=3, suppress_small=True))
run = scenario.run(targets=20, registration=registration)
print(f"run with it: {run.summary['inserted']} inserted, mean placement error "
      f"{run.table.to_pandas()['placement_error_mm'].mean():.3f} mm")
