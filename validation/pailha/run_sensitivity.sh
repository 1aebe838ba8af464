#!/bin/sh
# The Pailha & Pouliquen incline: the dense layer (phi_0 = 0.592) for K_dil in a range, the loose
# layer at the scene's K_dil, then the table and the figure (validation/pailha/README.md).
#   sh validation/pailha/run_sensitivity.sh [OUT_DIR] [JOBS]        (about 15 CPU minutes)
# Every run starts from scratch (--overwrite replaces the run of an earlier call).
set -eu
out=${1:-out/pailha}
jobs=${2:-2}
here=$(dirname "$0")
bin=${JACKSON2D:-target/release/jackson2d}
[ -x "$bin" ] || cargo build --release
mkdir -p "$out"
t_end=${T_END:-1500}
for k in 2 4 5.5 7 10 14 20 40; do
    echo "$k"
done | xargs -P "$jobs" -I K sh -c "\"$bin\" run \"$here/dense.toml\" --out \"$out/dense_K\" --progress lines --overwrite \
    --set time.t_end=$t_end --set two_phase.rheology.dilatancy.k_dil=K > \"$out/dense_K.log\" 2>&1"
"$bin" run "$here/loose.toml" --out "$out/loose_5.5" --progress lines --overwrite > "$out/loose_5.5.log" 2>&1
"$bin" run "$here/loose.toml" --out "$out/loose_40" --progress lines --overwrite \
    --set two_phase.rheology.dilatancy.k_dil=40 > "$out/loose_40.log" 2>&1
python3 "$here/analyse.py" "$out"/dense_2 "$out"/dense_4 "$out"/dense_5.5 "$out"/dense_7 \
    "$out"/dense_10 "$out"/dense_14 "$out"/dense_20 "$out"/dense_40 "$out"/loose_5.5 "$out"/loose_40 \
    --out "$out/pailha.png" --table "$out/table.md"
