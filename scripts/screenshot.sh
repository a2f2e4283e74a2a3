#!/usr/bin/env bash
# README's picture: the first screen of a run's report.html, as a reader opening it sees it,
# taken by headless Chromium (scripts/setup.sh --with-chromium installs it).
#
#   scripts/screenshot.sh                                   # results/embedded → docs/report_first_screen.png
#   scripts/screenshot.sh RUN_DIR OUT.png [WIDTH HEIGHT]    # any run, any size (default 1280 × 900)
#
# The page draws its 3D views with JavaScript: Chromium is given 5 s of virtual time to
# run it before the picture is taken. `pipeline report RUN_DIR` rebuilds a report.html
# that is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
run="${1:-results/embedded}"
out="${2:-docs/report_first_screen.png}"
width="${3:-1280}"
height="${4:-900}"
page="$run/report.html"
if [ ! -f "$page" ]; then
  echo "screenshot: no $page; make it with \`pipeline report $run\`" >&2
  exit 1
fi
browser=""
for b in chromium chromium-browser google-chrome; do
  if command -v "$b" > /dev/null; then browser="$b"; break; fi
done
if [ -z "$browser" ]; then
  echo "screenshot: no Chromium found; install it with scripts/setup.sh --with-chromium" >&2
  exit 1
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars \
  --user-data-dir="$tmp/profile" --window-size="$width,$height" \
  --virtual-time-budget=5000 --screenshot="$tmp/shot.png" \
  "file://$(realpath "$page")" > "$tmp/log" 2>&1 || { cat "$tmp/log" >&2; exit 1; }
mv "$tmp/shot.png" "$out"
echo "screenshot: $page → $out (${width} × ${height})"
