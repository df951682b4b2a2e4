#!/usr/bin/env bash
# The Z-frame registration on a real scan against the clinic's own
# algorithm: the ProstateBRP project's ZFrameRegistration, run unchanged as a
# black box (its register.py, numpy and scipy), and `needle-twin calibrate
# --image` on the same T2 calibration scan of the z003 nine-fiducial
# template. Prints both poses and the twin's per-slice residuals; fails if
# they differ by more than 1.0 mm (at the frame's origin) or 1.0 degree, or
# if docs/commands.md's block is not the twin's output. Then both ways: a
# scan the twin makes at a known pose (examples/zframe_scan.rs) registered
# by the peer (within 1.0 mm, 1.0 degree) and by the twin (0.3 mm, 0.3 deg),
# for the z003 template and the seven-rod z001 frame.
#
# Usage: tests/interop/zframe.sh FIXTURES PEER
#   FIXTURES: the folder of the real scans (zframe-scan/ in it)
#   PEER:     the folder of the peer (its register.py)
# .ci/run passes them.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
[ $# -eq 2 ] || { echo "usage: tests/interop/zframe.sh FIXTURES PEER"; exit 2; }
fixtures=$(cd "$1" && pwd) || { echo "error: no fixtures folder $1"; exit 1; }
peer=$(cd "$2" && pwd) || { echo "error: no peer folder $2"; exit 1; }
scan="$fixtures/zframe-scan/2 AX TSE T2 COVER TEMPLATE.nrrd"
[ -f "$scan" ] || { echo "error: no Z-frame scan at $scan"; exit 1; }
[ -f "$peer/register.py" ] || { echo "error: no Z-frame peer at $peer/register.py"; exit 1; }
venv=target/python/venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv" || { echo "error: cannot make a Python venv"; exit 1; }
fi
"$venv/bin/python" -c 'import numpy, scipy, SimpleITK' 2>/dev/null || "$venv/bin/pip" install -q numpy scipy SimpleITK \
  || { echo "error: could not install numpy, scipy and SimpleITK"; exit 1; }
cargo build --release --quiet
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$venv/bin/python" "$peer/register.py" "$scan" z003 9 2>/dev/null > "$work/peer.json" \
  || { cat "$work/peer.json"; echo "error: the peer did not register the scan"; exit 1; }
# From the scan's folder, as docs/commands.md shows it: its block is this output.
(cd "$(dirname "$scan")" && "$root/target/release/needle-twin" calibrate --image "$(basename "$scan")" --fiducials z003) > "$work/twin.txt" 2>/dev/null
cat "$work/twin.txt"
awk '/<!-- zframe: begin -->/ { on = 1; next } /<!-- zframe: end -->/ { on = 0 } on' docs/commands.md \
  | sed -e '1d' -e '2d' -e '$d' > "$work/doc.txt"
if ! diff -u "$work/doc.txt" "$work/twin.txt"; then
  echo "error: docs/commands.md's Z-frame block is not what the twin prints on the scan"
  exit 1
fi
target/release/needle-twin --json calibrate --image "$scan" --fiducials z003 > "$work/twin.json"
"$venv/bin/python" - "$work/peer.json" "$work/twin.json" <<'PY'
import json, sys
import numpy as np
peer = json.load(open(sys.argv[1])); twin = json.load(open(sys.argv[2]))
P = np.array(peer["ras_from_frame"]); T = np.array(twin["ras_from_frame"])
dt = float(np.linalg.norm(P[:3, 3] - T[:3, 3]))
R = P[:3, :3].T @ T[:3, :3]
da = float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))
np.set_printoptions(precision=4, suppress=True)
print("peer (ZFrameRegistration, slices %s, threshold %s):" % (peer["slices"], peer["threshold"]))
print(P)
print("twin (slices %s, RMS %.3f mm):" % (twin["slices_used"], twin["rms_mm"]))
print(T)
print("twin - peer: %.3f mm at the frame's origin, %.3f degrees" % (dt, da))
if dt > 1.0 or da > 1.0:
    sys.exit("error: the twin's pose is more than 1.0 mm or 1.0 degree from the peer's")
print("the twin's pose agrees with the peer's within 1.0 mm and 1.0 degree")
PY

# Both ways: a scan the twin makes at a known pose with the real scan's
# geometry (examples/zframe_scan.rs), registered by the peer (within 1.0 mm
# and 1.0 degree) and by the twin (within 0.3 mm and 0.3 degrees): the z003
# template, and the seven-rod z001 frame at the same pose.
cargo build --release --quiet --example zframe_scan
both_ways() {  # FRAME FIDUCIALS NAME: the scan $work/NAME.nrrd, its truth $work/NAME.truth.json
  local frame=$1 n=$2 made="$work/$3"
  target/release/examples/zframe_scan "$made.nrrd" "$frame" > "$made.truth.json"
  "$venv/bin/python" "$peer/register.py" "$made.nrrd" "$frame" "$n" 2>/dev/null > "$made.peer.json" \
    || { cat "$made.peer.json"; echo "error: the peer did not register the twin's $frame scan"; exit 1; }
  target/release/needle-twin --json calibrate --image "$made.nrrd" --fiducials "$frame" > "$made.twin.json"
  "$venv/bin/python" - "$frame" "$made.truth.json" "$made.peer.json" "$made.twin.json" <<'PY'
import json, sys
import numpy as np
frame = sys.argv[1]
truth, peer, twin = (np.array(json.load(open(f))["ras_from_frame"]) for f in sys.argv[2:5])
def off(a, b):
    R = a[:3, :3].T @ b[:3, :3]
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))
(pt, pa), (tt, ta) = off(truth, peer), off(truth, twin)
print("the twin's %s scan at a known pose: peer %.3f mm %.3f deg off, twin %.3f mm %.3f deg off" % (frame, pt, pa, tt, ta))
if pt > 1.0 or pa > 1.0:
    sys.exit("error: the peer is more than 1.0 mm or 1.0 degree off the twin's %s scan" % frame)
if tt > 0.3 or ta > 0.3:
    sys.exit("error: the twin is more than 0.3 mm or 0.3 degrees off its own %s scan" % frame)
PY
}
both_ways z003 9 made
both_ways z001 7 made1

# Geometry against a second reader: SimpleITK reads the scan the twin wrote
# with the size, spacing, origin and direction the twin made it with (LPS,
# as ITK keeps it), and the rods' spots, found by SimpleITK and scipy alone,
# lie where the rods the twin drew cross the slices.
"$venv/bin/python" - "$work/made.nrrd" "$work/made.truth.json" <<'PY'
import json, sys
import numpy as np
import SimpleITK as sitk
from scipy import ndimage
img = sitk.ReadImage(sys.argv[1])
truth = np.array(json.load(open(sys.argv[2]))["ras_from_frame"])
want = {"size": (256, 256, 20), "spacing": (0.703125, 0.703125, 2.4),
        "origin": (-85.831593513489, -123.67441177368, -121.28337669373), "direction": (1, 0, 0, 0, 1, 0, 0, 0, 1)}
got = {"size": img.GetSize(), "spacing": img.GetSpacing(), "origin": img.GetOrigin(), "direction": img.GetDirection()}
for k in want:
    if not np.allclose(got[k], want[k], atol=1e-9, rtol=0):
        sys.exit("error: SimpleITK reads %s %s, the twin wrote %s" % (k, got[k], want[k]))
a = sitk.GetArrayFromImage(img).astype(float)  # k, j, i
rods = [((61, 35), 0), ((61, -35), 2), ((35, -115), 3), ((-35, -115), 5), ((-61, -35), 6), ((-61, 35), 8)]
lps = np.diag([-1.0, -1.0, 1.0])
worst = 0.0
for k in (4, 10, 16):
    sl = a[k]
    bg = np.median(sl)
    lab, n = ndimage.label(sl > bg + 0.5 * (sl.max() - bg))
    spots = []
    for c in ndimage.center_of_mass(np.clip(sl - bg, 0, None), lab, range(1, n + 1)):
        spots.append(np.array(img.TransformContinuousIndexToPhysicalPoint((c[1], c[0], float(k)))))
    z = np.array(img.TransformContinuousIndexToPhysicalPoint((0.0, 0.0, float(k))))[2]
    for (x, y), _ in rods:
        # The rod's line in LPS, crossed with the slice's plane z.
        p0 = lps @ (truth[:3, :3] @ np.array([x, y, 0.0]) + truth[:3, 3])
        d = lps @ (truth[:3, :3] @ np.array([0.0, 0.0, 1.0]))
        hit = p0 + d * (z - p0[2]) / d[2]
        worst = max(worst, min(np.linalg.norm(s - hit) for s in spots))
print("SimpleITK reads the twin's scan with its size, spacing, origin and direction; the rods' spots (scipy) are within %.3f mm of where the twin drew them" % worst)
if worst > 0.3:
    sys.exit("error: a rod's spot is more than 0.3 mm from where the twin drew it")
PY
