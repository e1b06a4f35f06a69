#!/usr/bin/env bash
# Frames per second of `lumivol animate` on the CPU at 512² (issue #20): a 24-frame turntable
# of bonsai (bench/tf/bonsai.json, step 0.5) with Phong and with LAO (its pass once, then the
# frames), to GIF, APNG and a PNG folder, beside `lumivol render --repeat` of the same view (the
# frame alone). Writes bench/runs/animate-DATE.txt.
#
#   bench/animate.sh            # after cargo build --release -p lumivol-cli --no-default-features
set -euo pipefail
cd "$(dirname "$0")/.."
BIN="${LUMIVOL:-${CARGO_TARGET_DIR:-target}/release/lumivol}"
DATA=../shared/data/ct/bonsai.nii.gz
OUT="bench/runs/animate-$(date +%F).txt"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
LOOK=(--tf bench/tf/bonsai.json --size 512x512 --step 0.5 --backend cpu --lao-backend cpu)
{
    echo "# bench/animate.sh, $(date -Is), commit $(git rev-parse --short HEAD)"
    echo "# $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, load before: $(cut -d' ' -f1-3 /proc/loadavg)"
    for shading in phong lao; do
        echo "## render --repeat 5, shading $shading"
        "$BIN" render "$DATA" "${LOOK[@]}" --shading "$shading" --repeat 5 --timings -o "$TMP/one.png" \
            | python3 -c 'import json,sys; d=json.load(sys.stdin); print("render_median_ms", round(d["render_median_ms"],1), "illum_ms", round(d["illum_ms"],1))'
        for out in turn.gif turn.png frames/; do
            echo "## animate 24 frames, shading $shading, -o $out"
            "$BIN" animate "$DATA" "${LOOK[@]}" --shading "$shading" --frames 24 --timings -o "$TMP/$out" \
                | python3 -c 'import json,sys; d=json.load(sys.stdin); print("frames_per_s", round(d["frames_per_s"],2), "frame_mean_ms", round(d["frame_mean_ms"],1), "prepare_ms", round(d["prepare_ms"],1), "passes", [p["pass"] for p in d["passes"]], "passes_during_frames", d["passes_during_frames"])'
            du -sh "$TMP/$out" | cut -f1 | sed 's/^/size /'
        done
    done
    echo "# load after: $(cut -d' ' -f1-3 /proc/loadavg)"
} | tee "$OUT"
