#!/usr/bin/env bash
# The cost of clipping (issue #20): bonsai 512², step 0.5, CPU, best of 5 frames, each frame
# beside the same frame without a clip, one after the other. `far` is a plane that keeps the
# whole volume (what the clip costs per ray: the segment test and nothing removed); `half` cuts
# the volume through its centre along x (fewer samples, and the passes see the cut); `crop` a
# crop box (six half-spaces) around the centre. The passes' times (LAO, GLP) are the JSON's
# illum_ms. Prints the machine load, then one JSON line (the CLI's --timings) per row, prefixed
# by its name. Usage: bench/clip.sh [lumivol]
set -euo pipefail
cd "$(dirname "$0")/.."
L="${1:-${CARGO_TARGET_DIR:-target}/release/lumivol}"
D="${LUMIVOL_DATA:-../shared/data}"
V="$D/ct/bonsai.nii.gz"
echo "# $(date -u +%FT%TZ) commit $(git rev-parse --short HEAD) uptime:$(uptime | sed 's/.*load/ load/') $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2) $(nproc) cores"
# The volume's world centre, from `lumivol info` (origin + D·diag(spacing)·(n − 1)/2).
C=$("$L" info "$V" | python3 -c '
import re, sys
t = sys.stdin.read()
num = r"([-+0-9.e]+)"
dims = [int(x) for x in re.search(r"dims\s+(\d+) x (\d+) x (\d+)", t).groups()]
sp = [float(x) for x in re.search(r"spacing\s+" + " ".join([num] * 3), t).groups()]
o = [float(x) for x in re.search(r"origin\s+" + " ".join([num] * 3), t).groups()]
ax = [[float(x) for x in m] for m in re.findall(r"axis [ijk]\s+\(" + ", ".join([num] * 3) + r"\)", t)]
c = [o[r] + sum(ax[k][r] * sp[k] * (dims[k] - 1) / 2 for k in range(3)) for r in range(3)]
print(",".join("%.3f" % v for v in c))')
IFS=, read -r CX CY CZ <<< "$C"
echo "# world centre $C"
row() {
    local name=$1; shift
    echo "$name $("$L" render "$V" --tf bench/tf/bonsai.json --size 512x512 --step 0.5 \
        --azimuth 30 --elevation 20 --backend cpu --timings --repeat 5 --out "/tmp/clip-$name.png" "$@" 2>/dev/null)"
}
FAR="1,0,0,1e6"
HALF="1,0,0,$CX"
CROP="$(python3 -c "print(','.join(str(v) for v in [$CX-60,$CY-60,$CZ-60,$CX+60,$CY+60,$CZ+60]))")"
for shading in none phong; do
    row "${shading}" --shading "$shading"
    row "${shading}_far" --shading "$shading" --clip "$FAR"
    row "${shading}_half" --shading "$shading" --clip "$HALF"
    row "${shading}_crop" --shading "$shading" --crop "$CROP"
done
row lao --shading lao --lao-backend cpu
row lao_far --shading lao --lao-backend cpu --clip "$FAR"
row lao_half --shading lao --lao-backend cpu --clip "$HALF"
row glp --shading glp --lao-backend cpu --glp-backend cpu
row glp_far --shading glp --lao-backend cpu --glp-backend cpu --clip "$FAR"
row glp_half --shading glp --lao-backend cpu --glp-backend cpu --clip "$HALF"
