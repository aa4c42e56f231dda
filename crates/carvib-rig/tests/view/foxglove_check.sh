#!/usr/bin/env bash
# Fresh opens and seeks of a recording in Foxglove Studio 1.48 with a layout; counts the car's
# pixels in each screenshot (foxglove_check.js). Needs the harness of
# shared/tools/foxglove-render/ (render.sh installs it under /tmp/fxharness) and /usr/bin/chromium.
#   foxglove_check.sh REC.mcap LAYOUT.json OUT_DIR [OPENS] [SEEK_FRACTIONS] [OPEN_TIMES_RFC3339]
set -eu
here=$(cd "$(dirname "$0")" && pwd)
rec=$(readlink -f "$1"); layout=$(readlink -f "$2"); out=$(readlink -m "$3")
opens=${4:-3}; seeks=${5:-}; times=${6:-}
H=/tmp/fxharness
tool=${FOXGLOVE_RENDER:-$here/../../../../../shared/tools/foxglove-render}
for f in "$H/studio-base/assets/index.js" "$H/node_modules/puppeteer-core" /usr/bin/chromium "$tool/index.html"; do
  [ -e "$f" ] || { echo "missing $f (run shared/tools/foxglove-render/render.sh once)"; exit 2; }
done
mkdir -p "$out"
srv_dir=$(mktemp -d /tmp/fxcheck.XXXXXX)
for d in studio-base react react-dom; do ln -s "$H/$d" "$srv_dir/$d"; done
cp "$tool/index.html" "$tool/rangeserver.py" "$srv_dir/"
cp "$rec" "$srv_dir/rec.mcap"; cp "$layout" "$srv_dir/layout.json"
port=${FOXGLOVE_CHECK_PORT:-$((8800 + RANDOM % 100))}
(cd "$srv_dir" && exec python3 rangeserver.py "$port") >"$srv_dir/http.log" 2>&1 &
srv=$!
trap 'kill $srv 2>/dev/null; rm -rf "$srv_dir"' EXIT
sleep 1
NODE_PATH="$H/node_modules" node "$here/foxglove_check.js" \
  "http://127.0.0.1:$port/index.html?layoutId=l1&ds=remote-file&ds.url=http://127.0.0.1:$port/rec.mcap" \
  "$out" "$opens" "$seeks" "" "$times"
