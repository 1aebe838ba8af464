#!/bin/sh
# jackson2d addition: copy the small per-run CSVs from the raw run directories into data/
# (a = 2 runs use LDOMAIN = 8: their files are named with the Gerris level of the LDOMAIN = 8 box)
WORK=${1:-${GERRIS_RUNS:-$HOME/gerris_runs}}
HERE=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$HERE/data"
for R in "$WORK"/a0.5_L* "$WORK"/a1_L* "$WORK"/a2_LD8_L*; do
  [ -f "$R/post_front.csv" ] || continue
  N=$(basename "$R" | sed 's/_LD8//')
  for f in front profile_tstop; do
    s=$(wc -c < "$R/post_$f.csv")
    if [ "$s" -lt 51200 ]; then cp "$R/post_$f.csv" "$HERE/data/${N}_$f.csv"; else echo "skip $R/post_$f.csv ($s bytes)"; fi
  done
done
ls -l "$HERE/data"
