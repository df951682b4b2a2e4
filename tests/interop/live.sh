#!/usr/bin/env bash
# Live viewing against the real Rerun CLI (rerun-sdk, installed by
# tests/interop/rerun.sh, which runs first): `rerun --port P --save FILE`
# is a gRPC server that writes what it receives. What it received from
# `--connect` must equal the file the same run wrote (the same entities
# with the same rows, `rerun rrd print`), and must differ from another
# run's; a recording streamed without a file leaves no file; `serve --connect`
# streams its session (pyigtl's client from tests/interop/run.sh drives it).
set -euo pipefail
# Job control: background jobs do not ignore SIGINT, which stops `rerun --save` cleanly.
set -m
cd "$(dirname "$0")/../.."

bin=target/release/needle-twin
out=target/interop/live
rm -rf "$out" && mkdir -p "$out"
port=19876
url="rerun+http://127.0.0.1:$port/proxy"
# pip's `rerun` is a Python wrapper; the server is signalled directly.
rerun_bin=$(python3 -c 'import os, rerun_cli; print(os.path.join(os.path.dirname(rerun_cli.__file__), "rerun"))')

# Starts the receiving server writing to "$1"; waits until it listens.
receive() {
  rx_file=$1
  "$rerun_bin" --port "$port" --save "$1" > "$1.log" 2>&1 &
  rx=$!
  for _ in $(seq 1 100); do
    grep -q "Listening for gRPC" "$1.log" 2>/dev/null && return 0
    sleep 0.1
  done
  echo "error: rerun --save did not listen: $(cat "$1.log")"; exit 1
}
# Compares two recordings entity by entity: the rows each entity holds, by
# its columns, summed over the chunks `rerun rrd print` lists. How rows are
# cut into chunks depends on when each stream's batcher flushed, which
# differs between a file and a network stream (even after `rrd optimize`,
# seen here), so a chunk-by-chunk comparison (`rrd compare`) is not stable.
rows() {
  rerun rrd print "$1" 2> /dev/null \
    | sed -nE 's/^Chunk\([^)]*\) with ([0-9]+) rows \([^)]*\) - (.*)$/\1 \2/p' \
    | awk '{ n = $1; $1 = ""; total[$0] += n } END { for (k in total) print k, total[k] }' | sort
}
same() {
  rows "$1" > "$out/compare.a"
  rows "$2" > "$out/compare.b"
  [ -s "$out/compare.a" ] || { echo "error: $1 lists no rows"; exit 1; }
  diff "$out/compare.a" "$out/compare.b" > "$out/compare.log"
}

# Stops the server, so that it closes its file, once what the sender
# flushed has reached it: the sender's flush returns when the messages are
# sent, not written, and a server stopped at once lost the tail of a stream
# (seen in CI: one event, the results and the targets). The server writes
# as it receives (measured: 253770 bytes as the sender exited, 272775 bytes
# 0.1 s later, then still), so the file still for two seconds is all of it.
done_receiving() {
  local size=-1 still=0
  for _ in $(seq 1 300); do
    now=$(stat -c %s "$rx_file" 2> /dev/null || echo 0)
    if [ "$now" = "$size" ]; then still=$((still + 1)); else still=0; size=$now; fi
    [ "$still" -ge 20 ] && break
    sleep 0.1
  done
  kill -INT "$rx"; { wait "$rx" || true; } 2> /dev/null
}

echo "-- run --connect: the stream equals the file"
receive "$out/run-received.rrd"
"$bin" run --targets 5 --seed 3 --out "$out/run" --connect "$url" > /dev/null
done_receiving
same "$out/run-received.rrd" "$out"/run/scenario-seed3-*.rrd \
  || { tail -20 "$out/compare.log"; echo "error: what the viewer received differs from the file"; exit 1; }
"$bin" run --targets 4 --seed 3 --out "$out/other" > /dev/null
if same "$out/run-received.rrd" "$out"/other/scenario-seed3-*.rrd; then
  echo "error: the comparison does not tell two runs apart"; exit 1
fi

echo "-- calibrate --connect: the stream equals the file"
receive "$out/calibrate-received.rrd"
"$bin" calibrate --trials 5 --record "$out/calibrate.rrd" --connect "$url" > /dev/null
done_receiving
same "$out/calibrate-received.rrd" "$out/calibrate.rrd" \
  || { tail -20 "$out/compare.log"; echo "error: what the viewer received differs from the calibration's file"; exit 1; }

echo "-- simulate --connect without --record: streamed, no file"
receive "$out/simulate-received.rrd"
mkdir "$out/cwd"
(cd "$out/cwd" && "$OLDPWD/$bin" simulate --target 50,0,64.142 --target 30,-20,-50 --connect "$url" > /dev/null)
done_receiving
receive "$out/norecord-received.rrd"
"$bin" run --targets 2 --out "$out/cwd" --no-record --connect "$url" > /dev/null
done_receiving
# The run's CSV and its manifest, no recording.
[ "$(ls "$out/cwd" | sed 's/-[0-9a-f]\{12\}\./-ID./')" = "scenario-seed20231118-ID.csv
scenario-seed20231118-ID.manifest.json" ] \
  || { echo "error: a stream without a file wrote one: $(ls "$out/cwd")"; exit 1; }
printed=$(rerun rrd print "$out/norecord-received.rrd" 2>/dev/null)
grep -q "/world/robot" <<< "$printed" || { echo "error: run --no-record --connect streamed nothing"; exit 1; }
# The same simulation recorded to a file instead: equal but for what only a
# file has (its digest) and the command line in the provenance.
"$bin" simulate --target 50,0,64.142 --target 30,-20,-50 --record "$out/simulate.rrd" > /dev/null
for f in simulate-received simulate; do
  rerun rrd filter --drop-entity /__properties/digest --drop-entity /run/provenance \
    "$out/$f.rrd" -o "$out/$f.filtered.rrd" 2> /dev/null
done
same "$out/simulate-received.filtered.rrd" "$out/simulate.filtered.rrd" \
  || { tail -20 "$out/compare.log"; echo "error: the streamed simulation differs from the recorded one"; exit 1; }
printed=$(rerun rrd print "$out/simulate-received.rrd" 2>/dev/null)
grep -q "/run/provenance" <<< "$printed" || { echo "error: the stream has no provenance"; exit 1; }

echo "-- serve --connect: the session streams as it ends"
receive "$out/serve-received.rrd"
"$bin" serve --bind 127.0.0.1 --port 18961 --sessions 1 --connect "$url" 2> "$out/serve.log" &
srv=$!
for _ in $(seq 1 100); do grep -q "listening on" "$out/serve.log" 2>/dev/null && break; sleep 0.1; done
timeout 120 target/interop/venv/bin/python tests/interop/brp_v2.py 127.0.0.1 18961 2 > "$out/serve-client.out"
wait "$srv"
done_receiving
printed=$(rerun rrd print "$out/serve-received.rrd")
for entity in /session/messages /world/robot /world/reported_tip; do
  grep -q "$entity" <<< "$printed" || { echo "error: the live session has no $entity"; exit 1; }
done
echo "-- sweep --connect: each point streams as it ends"
mkdir -p "$out/study"
sed -e 's/^targets = 40/targets = 3/' -e 's/^trials = .*/trials = 1/' -e '/^"tissue.needle.bevel_deg"/d' \
  -e 's|^scenario = "scenario.toml"|scenario = "'"$PWD"'/assets/scenario.toml"|' assets/study.toml > "$out/study/tiny.toml"
receive "$out/sweep-received.rrd"
"$bin" sweep "$out/study/tiny.toml" --out "$out/study" --connect "$url" > /dev/null
done_receiving
rerun rrd optimize "$out/sweep-received.rrd" -o "$out/sweep-received.opt" 2> /dev/null
printed=$(rerun rrd print "$out/sweep-received.opt" 2>/dev/null)
grep -q "with 4 rows .* - /study/points " <<< "$printed" \
  || { echo "error: the study's 4 points were not streamed: $(grep study/points <<< "$printed")"; exit 1; }
echo "live viewing passed"
