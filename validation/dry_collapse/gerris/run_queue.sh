#!/bin/sh
# jackson2d addition: run the cases listed in a queue file one at a time (serial), then post-process.
# queue file lines: A LEVEL LDOMAIN TEND      (# comments allowed)
# usage: sh run_queue.sh QUEUEFILE [WORKDIR]
Q=$1; WORK=${2:-${GERRIS_RUNS:-$HOME/gerris_runs}}
HERE=$(cd "$(dirname "$0")" && pwd)
grep -v '^#' "$Q" | while read A LEVEL LD TEND; do
  [ -z "$A" ] && continue
  echo "$(date +%FT%T) start a=$A L=$LEVEL LD=$LD TEND=$TEND"
  if [ "$LD" = 4 ]; then R=$WORK/a${A}_L${LEVEL}; else R=$WORK/a${A}_LD${LD}_L${LEVEL}; fi
  sh "$HERE/run_case.sh" $A $LEVEL $LD $TEND "$WORK"
  python3 "$HERE/post.py" "$R" $A $LEVEL $LD "$R/post" "$HERE/results.jsonl" > "$R/post.json" 2> "$R/post.err"
  echo "$(date +%FT%T) done a=$A L=$LEVEL post_rc=$?"
done
