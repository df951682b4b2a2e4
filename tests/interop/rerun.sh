#!/usr/bin/env bash
# Rerun's own tools read what needle-twin records: `rerun rrd verify` loads
# each kind of recording (a simulate run, a calibration study, a campaign,
# one registered from scans, a Z-frame calibration)
# with the viewer's decoder, `rerun rrd print` shows the content digest as a
# recording property, and `rerun rrd stats` finds the layout and no unsorted
# timeline. rerun-sdk (the CLI and viewer) comes from PyPI at
# the version of the rerun crate; a CI that cannot install it fails.
set -euo pipefail
cd "$(dirname "$0")/../.."
want=$(awk '$0 == "name = \"rerun\"" { getline; gsub(/[^0-9.]/, ""); print; exit }' Cargo.lock)
[ -n "$want" ] || { echo "error: no rerun package in Cargo.lock"; exit 1; }
export RERUN_ANALYTICS=0
if ! rerun --version 2>/dev/null | grep -q "rerun-cli $want "; then
  python3 -m pip install -q "rerun-sdk==$want" \
    || { echo "error: could not install rerun-sdk==$want (Rerun's rrd tools)"; exit 1; }
fi
rerun analytics disable >/dev/null 2>&1 || true
bin=target/release/needle-twin
out=target/interop/rerun
rm -rf "$out" && mkdir -p "$out"
"$bin" simulate --random 3 --seed 7 --record "$out/simulate.rrd" > /dev/null
"$bin" calibrate --trials 5 --record "$out/calibrate.rrd" > /dev/null
"$bin" run --targets 5 --out "$out" > /dev/null
# A campaign registered from the markers' scans, and a Z-frame calibration
# (a scan the twin makes at a known pose) recorded slice by slice.
sed -e 's|^urdf = "../urdf/|urdf = "'"$PWD"'/urdf/|' -e 's|^\[markers\]$|[markers]\nsource = "image"|' \
  assets/scenario.toml > "$out/image.toml"
mkdir -p "$out/image"
"$bin" run --scenario "$out/image.toml" --targets 5 --out "$out/image" > /dev/null
mv "$out"/image/*.rrd "$out/image-campaign.rrd"
cargo build --release --quiet --example zframe_scan
target/release/examples/zframe_scan "$out/zframe.nrrd" > /dev/null
"$bin" calibrate --image "$out/zframe.nrrd" --fiducials z003 --record "$out/zframe.rrd" > /dev/null
for f in "$out"/*.rrd; do
  echo "-- rerun rrd verify $f"
  timeout 300 rerun rrd verify "$f"
  timeout 300 rerun rrd print "$f" | grep -q "/__properties/digest" \
    || { echo "error: $f: rerun rrd print shows no /__properties/digest"; exit 1; }
  # Every chunk in time order, and the layout shipped (a second store).
  stats=$(timeout 300 rerun rrd stats "$f")
  grep -q "every timeline on every chunk is sorted" <<< "$stats" \
    || { echo "error: $f: rerun rrd stats reports an unsorted timeline"; grep -A6 "Unsorted" <<< "$stats"; exit 1; }
  grep -q "StoreId(Blueprint" <<< "$stats" \
    || { echo "error: $f: no viewer layout (blueprint store)"; exit 1; }
  "$bin" inspect "$f" > /dev/null
done
echo "rerun interop passed"
