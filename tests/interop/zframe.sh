#!/usr/bin/env bash
# The Z-frame registration on a real scan against the clinic's own
# algorithm: the ProstateBRP project's ZFrameRegistration, run unchanged as a
# black box (its register.py, numpy and scipy), and `needle-twin calibrate
# --image` on the same T2 calibration scan of the z003 nine-fiducial
# template. Prints both poses and the twin's per-slice residuals; fails if
# they differ by more than 1.0 mm (at the frame's origin) or 1.0 degree, or
# if docs/commands.md's block is not the twin's output. Then both ways: a
# scan the twin makes at a known pose (examples/zframe_scan.rs) registered
# by the peer (within 1.0 mm, 1.0 degree) and by the twin (0.3 mm, 0.3 deg).
#
# Usage: tests/interop/zframe.sh [FIXTURES] [PEER]
#   FIXTURES: the real scans' folder (default: $NEEDLE_TWIN_FIXTURES,
#             ../shared/fixtures beside the repository, /work/shared/fixtures)
#   PEER:     the peer's folder (default: $NEEDLE_TWIN_ZFRAME_PEER,
#             ../shared/peers/zframe, /work/shared/peers/zframe)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
# The first folder that exists of: the argument, the variable, ../shared
# beside the repository, /work/shared (where this machine kind keeps them).
first() { for d in "$@"; do [ -n "$d" ] && [ -d "$d" ] && { echo "$d"; return; }; done; echo "${1:-}"; }
fixtures=$(first "${1:-}" "${NEEDLE_TWIN_FIXTURES:-}" "$root/../shared/fixtures" /work/shared/fixtures)
peer=$(first "${2:-}" "${NEEDLE_TWIN_ZFRAME_PEER:-}" "$root/../shared/peers/zframe" /work/shared/peers/zframe)
scan="$fixtures/zframe-scan/2 AX TSE T2 COVER TEMPLATE.nrrd"
[ -f "$scan" ] || { echo "error: no Z-frame scan at $scan"; exit 1; }
[ -f "$peer/register.py" ] || { echo "error: no Z-frame peer at $peer/register.py"; exit 1; }
venv=target/python/venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv" || { echo "error: cannot make a Python venv"; exit 1; }
fi
"$venv/bin/python" -c 'import numpy, scipy' 2>/dev/null || "$venv/bin/pip" install -q numpy scipy \
  || { echo "error: could not install numpy and scipy for the peer"; exit 1; }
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
# and 1.0 degree) and by the twin (within 0.3 mm and 0.3 degrees).
cargo build --release --quiet --example zframe_scan
target/release/examples/zframe_scan "$work/made.nrrd" > "$work/truth.json"
"$venv/bin/python" "$peer/register.py" "$work/made.nrrd" z003 9 2>/dev/null > "$work/peer-made.json" \
  || { cat "$work/peer-made.json"; echo "error: the peer did not register the twin's scan"; exit 1; }
target/release/needle-twin --json calibrate --image "$work/made.nrrd" --fiducials z003 > "$work/twin-made.json"
"$venv/bin/python" - "$work/truth.json" "$work/peer-made.json" "$work/twin-made.json" <<'PY'
import json, sys
import numpy as np
truth, peer, twin = (np.array(json.load(open(f))["ras_from_frame"]) for f in sys.argv[1:4])
def off(a, b):
    R = a[:3, :3].T @ b[:3, :3]
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))
(pt, pa), (tt, ta) = off(truth, peer), off(truth, twin)
print("the twin's own scan at a known pose: peer %.3f mm %.3f deg off, twin %.3f mm %.3f deg off" % (pt, pa, tt, ta))
if pt > 1.0 or pa > 1.0:
    sys.exit("error: the peer is more than 1.0 mm or 1.0 degree off the twin's scan")
if tt > 0.3 or ta > 0.3:
    sys.exit("error: the twin is more than 0.3 mm or 0.3 degrees off its own scan")
PY
