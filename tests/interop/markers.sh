#!/usr/bin/env bash
# The markers' calibration scans against a second reader: `needle-twin
# calibrate --write-volume` on the default scenario, each scan read by
# SimpleITK, as NRRD and as NIfTI. Fails unless SimpleITK sees the size, spacing, origin and
# direction the scenario's [imaging] implies (axial, 1 mm voxels, 96 mm
# across, centred on the markers' centroid at the first pose, worked out
# here from the markers' true positions the twin reports), and unless the
# brightest blobs SimpleITK finds (threshold half-way to the peak, its
# connected components, the intensity-weighted centre of gravity) lie
# within 0.3 mm of the twin's true marker positions.
#
# Usage: tests/interop/markers.sh (run by .ci/run after zframe.sh, whose
# venv it reuses).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
venv=target/python/venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv" || { echo "error: cannot make a Python venv"; exit 1; }
fi
"$venv/bin/python" -c 'import numpy, SimpleITK' 2>/dev/null || "$venv/bin/pip" install -q numpy SimpleITK \
  || { echo "error: could not install numpy and SimpleITK"; exit 1; }
cargo build --release --quiet
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
target/release/needle-twin --json calibrate --write-volume "$work/scans" > "$work/twin.json"
target/release/needle-twin --json calibrate --write-volume "$work/nifti" --volume-format nifti > "$work/twin-nifti.json"
for report in "$work/twin.json" "$work/twin-nifti.json"; do
"$venv/bin/python" - "$report" <<'PY'
import json, sys
import numpy as np
import SimpleITK as sitk
twin = json.load(open(sys.argv[1]))
ras_to_lps = np.array([-1.0, -1.0, 1.0])
home = np.array([m["true_mm"] for m in twin["markers"] if m["scan"] == 0]) * ras_to_lps
centre = home.mean(axis=0)
n, step = 96, 1.0
want_origin = centre - (n - 1) / 2 * step  # axial: LPS directions are the identity
worst = 0.0
# NIfTI keeps the geometry in 32-bit floats: 1e-4 mm of about 100 mm.
atol = 1e-4 if twin["files"][0].endswith(".nii.gz") else 1e-6
for k, f in enumerate(twin["files"]):
    img = sitk.ReadImage(f)
    size, spacing = img.GetSize(), np.array(img.GetSpacing())
    origin, direction = np.array(img.GetOrigin()), np.array(img.GetDirection()).reshape(3, 3)
    assert size == (n, n, n), (f, size)
    assert np.allclose(spacing, step, atol=atol), (f, spacing)
    assert np.allclose(direction, np.eye(3), atol=atol), (f, direction)
    assert np.allclose(origin, want_origin, atol=atol), (f, origin, want_origin)
    a = sitk.GetArrayFromImage(img)
    background, peak = float(np.median(a)), float(a.max())
    mask = sitk.BinaryThreshold(img, (background + peak) / 2, 1e30, 1, 0)
    labels = sitk.ConnectedComponent(mask)
    # The blob and the voxels touching it, weighted by the signal above
    # the background.
    grown = sitk.GrayscaleDilate(labels, [1, 1, 1], sitk.sitkBox)
    weight = sitk.Cast(img - background, sitk.sitkFloat64)
    stats = sitk.LabelIntensityStatisticsImageFilter()
    stats.Execute(grown, weight)
    truth = np.array([m["true_mm"] for m in twin["markers"] if m["scan"] == k]) * ras_to_lps
    blobs = sorted(stats.GetLabels(), key=lambda l: -stats.GetSum(l))[:4]
    for l in blobs:
        c = np.array(stats.GetCenterOfGravity(l))
        d = float(np.min(np.linalg.norm(truth - c, axis=1)))
        worst = max(worst, d)
    print("%s: %s voxels of %s mm at %s; %d blobs, the brightest %d within %.3f mm of the true markers"
          % (f.split("/")[-1], size, spacing.tolist(), np.round(origin, 3).tolist(), len(stats.GetLabels()), len(blobs), worst))
    assert len(stats.GetLabels()) == 4, stats.GetLabels()
if worst > 0.3:
    sys.exit("error: a blob SimpleITK finds lies %.3f mm from the twin's true marker" % worst)
print("SimpleITK reads the twin's scans (%s) where the scenario puts them; its blobs lie within %.3f mm of the true markers (at most 0.3)" % (twin["files"][0].rsplit("_", 1)[1].split(".", 1)[1], worst))
PY
done
