#!/usr/bin/env bash
# Out of core (issue #18, BENCHMARKS.md "Out of core"): a generated OME-Zarr store larger than
# this machine's memory (default 4096×4096×1024 u16, 32 GiB of voxels, zstd), rendered with
# `lumivol render --stream` under a 2 GiB memory budget at 512² and 1024²: open, time to the
# first picture, time to the complete selection, blocks read, resident bytes and the process's
# peak RSS (/usr/bin/time). The store is written once (examples/big_store.rs) and kept.
#
#   bench/out_of_core.sh                      # DIMS=4096,4096,1024 STORE=/var/tmp/lumivol-big/big.ome.zarr
#   DIMS=1024,1024,512 STORE=/tmp/s.ome.zarr bench/out_of_core.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/lumivol-target}"
DIMS="${DIMS:-4096,4096,1024}"
STORE="${STORE:-/var/tmp/lumivol-big/big.ome.zarr}"
MEMORY="${MEMORY:-2GiB}"
OUT="${OUT:-bench/runs/out_of_core-$(date +%F).txt}"
cargo build -q --release -p lumivol-cli --no-default-features
cargo build -q --release -p lumivol-zarr --example big_store
BIN="$CARGO_TARGET_DIR/release"
{
    echo "# bench/out_of_core.sh, $(date -Is), commit $(git rev-parse --short HEAD)"
    echo "machine: $(nproc) cores, $(lscpu | sed -n 's/^Model name: *//p'), $(free -g | awk '/Mem:/{print $2}') GiB; load $(cut -d' ' -f1-3 /proc/loadavg)"
    if [ ! -d "$STORE" ]; then
        mkdir -p "$(dirname "$STORE")"
        echo "## writing $DIMS to $STORE"
        /usr/bin/time -f "write: %e s, peak RSS %M KiB" "$BIN/examples/big_store" "$DIMS" "$STORE" 2>&1 | grep -v '%'
    fi
    echo "store: $(du -sh "$STORE" | cut -f1) on disk"
    "$BIN/lumivol" info "$STORE" | grep -E '^(levels|level 0|  shape|  bytes)' | head -6
    for size in 512x512 1024x1024; do
        sync; echo 3 > /proc/sys/vm/drop_caches 2>/dev/null || true
        echo "## render --stream --memory $MEMORY --size $size (page cache dropped: $( [ -w /proc/sys/vm/drop_caches ] && echo yes || echo no))"
        /usr/bin/time -f "process: %e s, peak RSS %M KiB" "$BIN/lumivol" render "$STORE" --stream --memory "$MEMORY" \
            --tf bench/tf/big_store.json --size "$size" --timings --out "/tmp/out_of_core-$size.png" 2>&1 | grep -v '^\s*$'
    done
    # The same over HTTP: Python's file server on 127.0.0.1 (no range requests: a chunk is one
    # GET of its file).
    PORT="${PORT:-8765}"
    python3 -m http.server --bind 127.0.0.1 "$PORT" --directory "$(dirname "$STORE")" >/dev/null 2>&1 &
    SERVER=$!
    trap 'kill $SERVER 2>/dev/null || true' EXIT
    sleep 1
    URL="http://127.0.0.1:$PORT/$(basename "$STORE")"
    sync; echo 3 > /proc/sys/vm/drop_caches 2>/dev/null || true
    echo "## render $URL --stream --memory $MEMORY --size 512x512 (Python http.server)"
    /usr/bin/time -f "process: %e s, peak RSS %M KiB" "$BIN/lumivol" render "$URL" --stream --memory "$MEMORY" \
        --tf bench/tf/big_store.json --size 512x512 --timings --out /tmp/out_of_core-http.png 2>&1 | grep -v '^\s*$'
    kill $SERVER 2>/dev/null || true
    echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
} | tee "$OUT"
