#!/usr/bin/env bash
# The CPU illumination passes' stand-alone figures of README.md and BENCHMARKS.md, into one
# stored run: LAO (lao_bench: bonsai, bench/tf/bonsai.json; per direction, K = 16 sets, and
# the marginal cost of a direction, the slope of the whole pass's time over K = 4…64),
# vicinity (vicinity_bench: bonsai; 312 and 1272 directions, and the slope over D = 32…1272)
# and DAO (dao_bench: CT_AVM, r = 16; preprocessing and τ changes).
#
#   bench/cpu_passes.sh [lao|vicinity|dao ...]    # default: all three
#
# Builds the examples (release), then writes bench/runs/cpu_passes-<UTC date and time>.txt:
# the date, commit, load average before and after each benchmark, then each one's output
# (a JSON line; dao_bench a table too), each line prefixed by the benchmark's name.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-target}"
D="${LUMIVOL_DATA:-../shared/data}"
which=("$@")
[ ${#which[@]} -eq 0 ] && which=(lao vicinity dao)
ex=()
for w in "${which[@]}"; do ex+=(--example "${w}_bench"); done
cargo build -q --release -p lumivol-cpu "${ex[@]}"
mkdir -p bench/runs
out="bench/runs/cpu_passes-$(date -u +%Y-%m-%dT%H%M).txt"
load() { cut -d' ' -f1-3 /proc/loadavg; }
{
    echo "# $(date -u +%FT%TZ) commit $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- crates bench || echo " (modified: $(git diff --name-only HEAD -- crates bench | tr '\n' ' '))") $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //') $(nproc) cores"
    echo "# command: bench/cpu_passes.sh ${which[*]}"
    for w in "${which[@]}"; do
        case $w in
            lao) args=("$D/ct/bonsai.nii.gz" --tf bench/tf/bonsai.json --ks 4,8,16,32,64) ;;
            vicinity) args=("$D/ct/bonsai.nii.gz" --ds 32,96) ;;
            dao) args=("$D/ct/CT_AVM.nii.gz") ;;
            *) echo "unknown benchmark $w" >&2; exit 2 ;;
        esac
        echo "# ${w}_bench ${args[*]}: load before $(load)"
        "$CARGO_TARGET_DIR/release/examples/${w}_bench" "${args[@]}" | sed "s/^/$w /"
        echo "# load after $(load)"
    done
} | tee "$out"
echo "stored: $out" >&2
