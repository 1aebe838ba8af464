#!/bin/sh
# The jackson2d runs of the dry-collapse convergence and speed-against-error study
# (validation/dry_collapse/README.md). Run from the repository root:
#
#   sh validation/dry_collapse/run_convergence.sh [OUT] [REFINES] [COUPLINGS] [ASPECTS]
#
# OUT        output root (default out/dry_collapse); one run directory per case,
#            OUT/<coupling>_a<a>_r<refine>, with its summary.json, diagnostics.csv, snapshots
#            and <dir>.time (GNU time -v, when /usr/bin/time exists)
# REFINES    mesh refinements (default "1 2 4"; 1, 2, 4, 8 = 16, 32, 64, 128 cells over H_i)
# COUPLINGS  numerics.viscous_coupling values (default "coupled split")
# ASPECTS    a = H_i/L_i (default "0.5 1 2")
# EXTRA      (environment) more arguments of every run, e.g.
#            EXTRA='--set numerics.phi_flux="plic"' (the geometric flux: README finding 9)
#
# Runs are serial and single-threaded (CPU time = the cost of one core), niced; a case whose
# summary.json exists is skipped, so an interrupted study resumes where it stopped (an
# interrupted case is run again from the start: --overwrite). Then:
#   python3 validation/dry_collapse/speed_error.py OUT
set -eu
OUT=${1:-out/dry_collapse}
REFINES=${2:-"1 2 4"}
COUPLINGS=${3:-"coupled split"}
ASPECTS=${4:-"0.5 1 2"}
cargo build --release --quiet
BIN=target/release/jackson2d
mkdir -p "$OUT"
TIME=""
[ -x /usr/bin/time ] && TIME="/usr/bin/time -v -o"
for r in $REFINES; do for a in $ASPECTS; do for c in $COUPLINGS; do
  dir=$OUT/${c}_a${a}_r$r
  [ -f "$dir/summary.json" ] && continue
  echo "$(date +%T) $dir"
  if [ -n "$TIME" ]; then
    nice -n 2 $TIME "$dir.time" $BIN run validation/dry_collapse/collapse_a$a.toml --out "$dir" \
      --set mesh.refine=$r --set numerics.viscous_coupling=$c --set output.every=0.5 \
      --threads 1 --progress lines --overwrite ${EXTRA:-} > "$dir.log" 2>&1
  else
    nice -n 2 $BIN run validation/dry_collapse/collapse_a$a.toml --out "$dir" \
      --set mesh.refine=$r --set numerics.viscous_coupling=$c --set output.every=0.5 \
      --threads 1 --progress lines --overwrite ${EXTRA:-} > "$dir.log" 2>&1
  fi
done; done; done
