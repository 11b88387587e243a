#!/usr/bin/env bash
# The replay page in headless Chromium: `avdrl-evaluator render` writes it (and the MP4 when
# ffmpeg runs), Chromium loads it with no script error, its frames advance when stepped, and a
# screenshot at a fixed frame shows the ego drawn in its colour (the page counts its pixels).
# Exit 77 (skipped) without Chromium.
#   replay_browser_test.sh AVDRL_EVALUATOR EVALUATOR_FIXTURE
set -euo pipefail
EVAL=$1
FIX=$2
CHROMIUM=${CHROMIUM:-$(command -v chromium || command -v chromium-browser || true)}
[ -n "$CHROMIUM" ] || { echo "replay_browser_test: no chromium (Debian: apt-get install chromium): skipped"; exit 77; }
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
browse() { timeout 120 "$CHROMIUM" --headless --no-sandbox --disable-gpu --hide-scrollbars \
  --user-data-dir="$T/profile" "$@" 2> "$T/chromium.log"; }

"$FIX" --out "$T/att.pb" --heads 2 --duration-s 8
"$EVAL" run --checkpoint "$T/att.pb" --episodes 2 --seed 3 --quiet --out "$T/run" > /dev/null 2>&1 \
  || fail "run"
mp4=""; command -v ffmpeg > /dev/null && mp4="--mp4"
"$EVAL" render --checkpoint "$T/att.pb" --trace "$T/run" --episode 1 --out "$T/replay" $mp4 > "$T/render.txt" \
  || fail "render: $(cat "$T/render.txt")"
page="$T/replay/episode-1.html"
[ -s "$page" ] || fail "render wrote no page"
n=$(sed -n 's/.* \([0-9]*\) frames.*/\1/p' "$T/render.txt")
[ "${n:-0}" -gt 20 ] || fail "render recorded ${n:-no} frames: $(cat "$T/render.txt")"
if [ -n "$mp4" ]; then
  frames=$(ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames -of csv=p=0 \
    "$T/replay/episode-1.mp4")
  [ "$frames" -eq "$n" ] || fail "the MP4 has $frames frames, the replay $n"
fi

# The page's own test mode: five clicks on "step" from frame 10 must land on frame 15, with no error.
dom=$(browse --dump-dom --virtual-time-budget=5000 "file://$page#frame=10&test") || fail "chromium: $(tail -5 "$T/chromium.log")"
status=$(echo "$dom" | grep -o '<p id="status">[^<]*' | sed 's/.*>//')
echo "page status: $status"
grep -q "frames $n, frame 15, errors 0, advanced 5" <<<"$status" || fail "status: '$status'"
ego=$(echo "$status" | sed -n 's/.*ego pixels \([0-9]*\).*/\1/p')
[ "${ego:-0}" -gt 100 ] || fail "the ego is not drawn (ego pixels: '$ego')"

# A screenshot at a fixed frame.
browse --window-size=1320,900 --screenshot="$T/shot.png" "file://$page#frame=18" > /dev/null \
  || fail "screenshot: $(tail -5 "$T/chromium.log")"
[ "$(stat -c %s "$T/shot.png")" -gt 20000 ] || fail "the screenshot is (nearly) empty"

# The run's report links its replays.
grep -q 'href="replays/episode-' "$T/run/index.html" || [ ! -d "$T/run/replays" ] || fail "the report does not link replays/"
echo "replay_browser_test: all checks passed"
