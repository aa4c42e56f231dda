#!/usr/bin/env bash
# How fast Foxglove Studio 1.48 (headless) draws the full-range envelope plot of a recording:
# serves the harness of shared/tools/foxglove-render/ (installed under /tmp/fxharness) and
# REC with plot_load_layout.json (one plot: /accel/envelope.body_front_right_min/_max), then
# plot_load.js prints, every STEP s up to LIMIT s after the page load, how far the line
# reaches across the plot (x1 of the coloured pixels) and keeps the screenshots in OUT_DIR.
#   plot_load.sh REC.mcap OUT_DIR        (STEP=5 LIMIT=130 by default)
set -eu
here=$(cd "$(dirname "$0")" && pwd)
rec=$(readlink -f "$1"); out=$(readlink -m "$2"); mkdir -p "$out"
H=/tmp/fxharness
tool=${FOXGLOVE_RENDER:-$here/../../../../../shared/tools/foxglove-render}
srv_dir=$(mktemp -d /tmp/fxplot.XXXXXX)
for d in studio-base react react-dom; do ln -s "$H/$d" "$srv_dir/$d"; done
cp "$tool/index.html" "$tool/rangeserver.py" "$srv_dir/"; ln -s "$rec" "$srv_dir/rec.mcap"
cp "$here/plot_load_layout.json" "$srv_dir/layout.json"
port=$((8900 + RANDOM % 90))
(cd "$srv_dir" && exec python3 rangeserver.py "$port") >"$srv_dir/http.log" 2>&1 &
srv=$!
trap 'kill $srv 2>/dev/null; rm -rf "$srv_dir"' EXIT
sleep 1
NODE_PATH="$H/node_modules" node "$here/plot_load.js" \
  "http://127.0.0.1:$port/index.html?layoutId=l1&ds=remote-file&ds.url=http://127.0.0.1:$port/rec.mcap" \
  "$out" "${STEP:-5}" "${LIMIT:-130}"
