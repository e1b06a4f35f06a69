#!/usr/bin/env bash
# Bonsai 512², step 0.5, CPU, best of 5: the full-resolution frames beside the multiresolution
# ones of BENCHMARKS.md "Cells and baked borders", one after the other; prints one JSON line
# (the CLI's --timings) per row, prefixed by its name. Usage: bench/multires_cells.sh [lumivol]
set -euo pipefail
cd "$(dirname "$0")/.."
L="${1:-${CARGO_TARGET_DIR:-target}/release/lumivol}"
D="${LUMIVOL_DATA:-../shared/data}"
echo "# $(date -u +%FT%TZ) commit $(git rev-parse --short HEAD) load $(cut -d' ' -f1-3 /proc/loadavg) $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2) $(nproc) cores"
row() {
    local name=$1; shift
    echo "$name $("$L" render "$D/ct/bonsai.nii.gz" --tf bench/tf/bonsai.json --size 512x512 --step 0.5 \
        --azimuth 30 --elevation 20 --backend cpu --timings --repeat 5 --out "/tmp/mrc-$name.png" "$@" 2>/dev/null)"
}
row full_central --shading phong --gradient central
row full_precomputed --shading phong
row full_none --shading none
row blend8 --shading phong --lod-ratio 8
row blend8_none --shading none --lod-ratio 8
row baked8 --shading phong --lod-ratio 8 --interblock baked
row baked5 --shading phong --lod-ratio 5 --interblock baked
row lao_full_res --shading lao
row lao8_full --shading lao --lod-ratio 8
row lao8_blocks --shading lao --lod-ratio 8 --lod-illum blocks
for n in blend8 baked8 baked5; do echo "psnr $n vs full_central $("$L" compare /tmp/mrc-$n.png /tmp/mrc-full_central.png)"; done
for n in lao8_full lao8_blocks; do echo "psnr $n vs lao_full_res $("$L" compare /tmp/mrc-$n.png /tmp/mrc-lao_full_res.png)"; done
