"""Robot.ik of 10^6 gland targets from Python, per target: to set beside
`cargo bench --bench hot_paths -- ik_batch` (a benchmark that prints, not a
timed assertion). Run from the repository root:

    python python/bench/ik.py
"""

import time

import numpy as np

import needle_twin as nt

N = 1_000_000
REPEATS = 7

robot = nt.Robot.load()
# Volume-uniform in the default gland (robot frame; centre and radius as
# the scenario gives them), as the Rust bench draws its targets.
rom = robot.rom()
centre = np.array(rom["gland"]["centre_robot_mm"]) if "gland" in rom and "centre_robot_mm" in rom["gland"] else np.array([32.0, 0.0, 31.0])
radius = 15.0
rng = np.random.default_rng(20231118)
d = rng.normal(size=(N, 3))
d /= np.linalg.norm(d, axis=1, keepdims=True)
points = centre + d * radius * rng.uniform(size=(N, 1)) ** (1 / 3)

robot.ik(points[:1000])  # warm: the scenario and URDF are read per call, as the CLI reads them
best = float("inf")
for _ in range(REPEATS):
    t = time.perf_counter()
    ik = robot.ik(points)
    best = min(best, time.perf_counter() - t)
print(f"Robot.ik of {N} targets: best of {REPEATS} {best * 1e3:.1f} ms, {best / N * 1e9:.1f} ns per target; "
      f"{ik.reachable.mean() * 100:.1f} % reachable")
