#!/usr/bin/env bash
# napari's 3D view of multiscale OME-Zarr stores (issue "Volumes larger than memory").
# Needs the venv:  python3 -m venv /var/tmp/napari-venv &&
#   /var/tmp/napari-venv/bin/pip install "napari[pyqt5]" ome-zarr zarr dask napari-ome-zarr
# and on a headless Debian 12: apt-get install -y xvfb libxcb-icccm4 libxcb-keysyms1 \
#   libxcb-xinerama0 libxcb-image0 libxcb-render-util0 libxkbcommon-x11-0
# Usage: bench/napari_compare.sh [BIG_SHAPE]   (default 1024,2048,2048 = z,y,x, 8 GiB u16)
set -u
cd "$(dirname "$0")/.."
PY=${PY:-/var/tmp/napari-venv/bin/python}
STORES=${STORES:-/var/tmp/napari-stores}
DATE=${DATE:-$(date +%F)}
OUT=bench/runs/napari_compare-$DATE.json
LOG=bench/runs/napari_compare-$DATE.txt
BIG=${1:-1024,2048,2048}
XV=(xvfb-run -a -s "-screen 0 1280x1024x24")
mkdir -p "$STORES" bench/runs
log() { echo "$*" | tee -a "$LOG"; }
run() { log "\$ $*"; log "  uptime: $(uptime)"; "$@" 2>&1 | grep -v 'theme_type\|get_system_theme\|XDG_RUNTIME\|PyQt5 backend is deprecated' | tee -a "${FULL:-/var/tmp/napari_compare.full.log}" | tail -3; }

log "# napari_compare $(date -Is)  nproc=$(nproc)  $(lscpu | grep 'Model name' | tr -s ' ')"
log "# df: $(df -h /var/tmp | tail -1)"

run "$PY" bench/napari_compare.py --make 512,512,512 "$STORES/s512.ome.zarr" --json "$OUT"
run "${XV[@]}" "$PY" bench/napari_compare.py "$STORES/s512.ome.zarr" --lock-level 0 --json "$OUT"
run "${XV[@]}" "$PY" bench/napari_compare.py "$STORES/s512.ome.zarr" --how dask --lock-level 1 --json "$OUT"

run "$PY" bench/napari_compare.py --make "$BIG" "$STORES/big.ome.zarr" --json "$OUT"
log "# store on disk: $(du -sh "$STORES/big.ome.zarr")"
run "${XV[@]}" "$PY" bench/napari_compare.py "$STORES/big.ome.zarr" --lock-level 2 --json "$OUT"
run "${XV[@]}" "$PY" bench/napari_compare.py "$STORES/big.ome.zarr" --how dask --lock-level 1 --json "$OUT"

rm -rf "$STORES"
log "# done $(date -Is); stores deleted"
