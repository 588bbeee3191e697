#!/usr/bin/env bash
# A soak of `seadock track`: a rendered approach replayed for N frames (a
# directory of links to its images), tracked with a fixed generation budget,
# its resident memory sampled every few seconds. Prints the RSS at the start
# (after the first 1,000 frames, or tenth of a shorter run) and at the end, and the summary line.
#
#   scripts/soak.sh [FRAMES=100000] [DIR=soak] [GENERATIONS=10]
#
# Writes DIR/track.jsonl (the records), DIR/rss.csv (t_s, frames done, RSS in
# KiB) and DIR/stderr.txt. Needs a built `seadock` (SEADOCK=path, default
# target/release/seadock).
set -euo pipefail
frames=${1:-100000}
dir=${2:-soak}
generations=${3:-10}
seadock=${SEADOCK:-target/release/seadock}
period=${SOAK_SAMPLE_S:-5}

[ -x "$seadock" ] || { echo "soak: $seadock not built (cargo build --release)" >&2; exit 2; }
mkdir -p "$dir"
if [ ! -d "$dir/approach" ]; then
    "$seadock" render --out "$dir/approach" --frames 90 --seed 11 >/dev/null
fi
# Forwards, then backwards without repeating the ends, and again: the marker
# approaches and recedes, and no frame is the one before it (which the camera
# watch would call frozen). Python makes the 2N links at once.
python3 - "$dir" "$frames" <<'PY'
import os, sys
root, frames = sys.argv[1], int(sys.argv[2])
for side in ("left", "right"):
    src = os.path.realpath(os.path.join(root, "approach", side))
    names = sorted(os.listdir(src))
    n = len(names)
    dst = os.path.join(root, "replay", side)
    if os.path.isdir(dst) and len(os.listdir(dst)) == frames:
        continue
    os.makedirs(dst, exist_ok=True)
    for old in os.listdir(dst):
        os.remove(os.path.join(dst, old))
    for k in range(frames):
        i = k % (2 * (n - 1))
        if i >= n:
            i = 2 * (n - 1) - i
        os.symlink(os.path.join(src, names[i]), os.path.join(dst, "%07d.png" % k))
PY

rm -f "$dir/track.jsonl"
start=$(date +%s)
"$seadock" track --left "$dir/replay/left" --right "$dir/replay/right" \
    --generations "$generations" --out "$dir/track.jsonl" 2>"$dir/stderr.txt" &
pid=$!
echo "t_s,frames,rss_kib" >"$dir/rss.csv"
while kill -0 "$pid" 2>/dev/null; do
    rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
    done_frames=0
    [ -f "$dir/track.jsonl" ] && done_frames=$(wc -l <"$dir/track.jsonl")
    [ -n "$rss" ] && echo "$(( $(date +%s) - start )),$done_frames,$rss" >>"$dir/rss.csv"
    sleep "$period"
done
wait "$pid"
tail -n 1 "$dir/stderr.txt"
awk -F, -v total="$frames" 'BEGIN { warm = total < 10000 ? total / 10 : 1000 }
    NR > 1 { if (!first && $2 >= warm) { first = $3; at = $2 } last = $3; lf = $2 }
    END { printf "soak: %d frames; RSS %d KiB at frame %d, %d KiB at frame %d (of %d)\n", lf, first, at, last, lf, total }' "$dir/rss.csv"
