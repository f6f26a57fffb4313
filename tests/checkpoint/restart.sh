#!/bin/bash
# Checkpoint/restart checks. Usage:
#   restart.sh SABLE PRM RANKS MODE [TOL|exact [SABLE ARGS...]]
#   kill-in-write  the run dies (SIGKILL) while writing its 3rd checkpoint;
#                  the two before it must be intact, and the run resumed from
#                  the newest must end with the statistics (all but the
#                  timings) and the test output of an uninterrupted run.
#   kill-anytime   the same with kill -9 from outside at an arbitrary moment.
#   other-ranks    a checkpoint written on RANKS ranks resumed on 1: it must
#                  run to the end (the friction warm start comes from its
#                  cell means).
#   wall-time      checkpoints by wall time only (every 0.05 s): some are
#                  written before the end, and only the newest two are kept.
#   A 5th argument TOL compares the statistics with numdiff to that relative
#   tolerance (absolute 1e-12) instead of exactly (the fluid: see
#   doc/theory.md, Checkpoints and restarts); "exact" or empty: exactly.
#   Further arguments go to every run of Sable (e.g. --set ENTRY=VALUE).
set -u
sable=$1 prm=$2 ranks=$3 mode=$4 tol=${5:-}
shift $(( $# < 5 ? $# : 5 ))
extra=("$@")
[ "$tol" = exact ] && tol=
work=$(mktemp -d "${TMPDIR:-/tmp}/sable-restart.XXXXXX")
trap 'rm -rf "$work"' EXIT
run() { # dir ranks [sable args...]
  local dir=$1 n=$2; shift 2
  mkdir -p "$dir"
  (cd "$dir" && mpirun --oversubscribe -np "$n" "$sable" "$prm" \
     ${extra[@]+"${extra[@]}"} "$@" >> log 2>&1)
}
fail() { echo "FAIL: $*"; for l in "$work"/*/log; do echo "== $l"; tail -20 "$l"; done; exit 1; }
# Statistics without the timings (wall_time, time_*: the only columns that
# may differ).
strip() { /usr/bin/python3 -c '
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
keep = [i for i, c in enumerate(rows[0])
        if c != "wall_time" and not c.startswith("time_")]
for r in rows: print(",".join(r[i] for i in keep))' "$1"; }

if [ "$mode" = wall-time ]; then
  run "$work/wall" "$ranks" --set "Checkpointing/Steps between checkpoints=0" \
    --set "Checkpointing/Wall time between checkpoints=0.05" ||
    fail "the run with wall-time checkpoints failed"
  n=$(grep -c "checkpoint: run/checkpoints/step-" "$work/wall/log")
  kept=$(ls "$work/wall/run/checkpoints" | tr '\n' ' ')
  [ "$n" -ge 3 ] || fail "only $n checkpoint(s) written"
  [ "$(ls "$work/wall/run/checkpoints" | wc -l)" = 2 ] || fail "kept: $kept"
  [ -d "$work/wall/run/checkpoints/step-000100" ] || fail "no final checkpoint: $kept"
  echo "OK: $n checkpoints by wall time, kept $kept"
  exit 0
fi

run "$work/whole" "$ranks" || fail "the uninterrupted run failed"

case "$mode" in
  kill-in-write)
    SABLE_TEST_KILL_IN_CHECKPOINT=3 run "$work/cut" "$ranks" &&
      fail "the run was to be killed in its 3rd checkpoint but ended normally"
    c="$work/cut/run/checkpoints"
    [ -d "$c/step-000030.tmp" ] || fail "no half-written step-000030.tmp: $(ls "$c")"
    for s in 10 20; do
      [ -f "$c/step-0000$s/run.bin" ] || fail "step-0000$s was lost: $(ls "$c")"
    done
    ;;
  kill-anytime)
    mkdir -p "$work/cut"
    (cd "$work/cut" && exec "$sable" "$prm" ${extra[@]+"${extra[@]}"} > log 2>&1) &
    pid=$!
    # Wait for the first complete checkpoint, then somewhere in the run.
    for i in $(seq 1 600); do
      ls "$work/cut/run/checkpoints" 2>/dev/null | grep -qx 'step-[0-9]*' && break
      sleep 0.05
    done
    sleep 0.$((RANDOM % 5))
    kill -9 $pid 2>/dev/null; wait $pid 2>/dev/null
    echo "killed after: $(ls "$work/cut/run/checkpoints" | tr '\n' ' ')"
    ;;
  other-ranks)
    run "$work/cut" "$ranks" --set "Time stepping/Maximum number of steps=50" ||
      fail "the first part failed"
    run "$work/cut" 1 --set "Checkpointing/Resume computation=true" ||
      fail "resuming on 1 rank failed"
    grep -q "friction warm start is taken from its cell means" "$work/cut/log" ||
      fail "no message about the warm start's cell means"
    grep -q "resumed from run/checkpoints/step-000050 at step 50" "$work/cut/log" ||
      fail "did not resume from step 50"
    echo "resumed on 1 rank from a $ranks-rank checkpoint"
    exit 0
    ;;
esac

run "$work/cut" "$ranks" --set "Checkpointing/Resume computation=true" ||
  fail "the resumed run failed"
grep -o "resumed from .*" "$work/cut/log" || fail "the run did not resume"
strip "$work/whole/run/statistics.csv" > "$work/whole.csv"
strip "$work/cut/run/statistics.csv" > "$work/cut.csv"
if [ -n "$tol" ]; then
  numdiff -q -s ', \t\n' -r "$tol" -a 1e-12 "$work/whole.csv" "$work/cut.csv" > "$work/diff" ||
    { numdiff -s ', \t\n' -r "$tol" -a 1e-12 "$work/whole.csv" "$work/cut.csv" | head -20
      fail "statistics differ from the uninterrupted run by more than $tol"; }
else
  diff "$work/whole.csv" "$work/cut.csv" > "$work/diff" ||
    { head -20 "$work/diff"; fail "statistics differ from the uninterrupted run"; }
fi
# The output index, but for the date deal.II writes in it. (The .vtu files
# list the same cells in another order: the triangulation's internal cell
# order after a load differs from the one refinement left.)
for f in solution.pvd solution_00005.pvtu; do
  diff <(grep -v 'generated by the deal.II library' "$work/whole/run/$f") \
       <(grep -v 'generated by the deal.II library' "$work/cut/run/$f") > /dev/null ||
    fail "the output $f differs"
done
diff "$work/whole/output" "$work/cut/output" ||
  fail "the test output (postprocessor summaries) differs"
echo "resumed run identical to the uninterrupted one${tol:+ within $tol} ($(wc -l < "$work/whole/run/statistics.csv") statistics rows)"
