#!/bin/sh
# from ../shared/peers/gerris (../shared/peers/gerris/run_case.sh), adapted:
#  - OMPI_MCA_ess_singleton_isolated=1: the Debian gerris2D is linked with Open MPI 4.1 but the
#    openmpi-bin package (orted) is not installed; without this the MPI singleton init aborts
#    with "ORTE_ERROR_LOG ... orte_init:startup:internal-failure".
#  - runs under `nice -n ${NICE:-5}` (shared machine); default WORKDIR $GERRIS_RUNS or ~/gerris_runs.
#  - the run directory is a<A>_LD<LDOMAIN>_L<LEVEL> when LDOMAIN != 4 (a = 2 needs LDOMAIN = 8).
# usage: sh run_case.sh A LEVEL LDOMAIN TEND [WORKDIR]
# runs one serial Gerris case under /usr/bin/time -v; raw output goes to WORKDIR/a<A>_L<LEVEL>
A=$1; LEVEL=$2; LDOMAIN=$3; TEND=$4; WORK=${5:-${GERRIS_RUNS:-$HOME/gerris_runs}}
HERE=$(cd "$(dirname "$0")" && pwd)
if [ "$LDOMAIN" = 4 ]; then OUT=$WORK/a${A}_L${LEVEL}; else OUT=$WORK/a${A}_LD${LDOMAIN}_L${LEVEL}; fi
export OMPI_MCA_ess_singleton_isolated=1
rm -rf "$OUT"; mkdir -p "$OUT"
cd "$OUT" && nice -n ${NICE:-5} /usr/bin/time -v -o "$OUT/time-v.txt" \
  gerris2D -DA=$A -DLEVEL=$LEVEL -DLDOMAIN=$LDOMAIN -DTEND=$TEND -DOUTDIR=$OUT \
  "$HERE/column_muI.gfs" > /dev/null 2> "$OUT/stderr.txt"
echo "rc=$? $OUT"
