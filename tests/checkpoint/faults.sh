#!/bin/bash
# Failed steps. Usage: faults.sh SABLE PRM MODE
#   nan-once    a NaN in step 5 (first try only): the step is repeated from
#               the last good state with dt x 0.25 and the run ends normally;
#               the retried step's dt is a quarter of the clean run's and the
#               solid volume is conserved to 1e-12 across the retry.
#   nan-always  a NaN in every try of step 5: after 4 retries the run ends
#               with a message, a non-zero exit, an output and a checkpoint
#               of step 4; resuming from it (without the NaN) finishes.
#   collapse    the first retry would go below Minimum time step: the run
#               ends at once with the collapse named.
#   qp          a QP that cannot converge (Ipopt cut to 2 iterations):
#               retries, then the message naming the QP.
set -u
sable=$1 prm=$2 mode=$3
work=$(mktemp -d "${TMPDIR:-/tmp}/sable-faults.XXXXXX")
trap 'rm -rf "$work"' EXIT
common=(--set "Time stepping/End time=0.03" --set "Output directory=run"
        --set "Solid pressure/Solver name=active set"
        --set "Checkpointing/Steps between checkpoints=0"
        --set "Output/Format=vtu" --set "Output/Output interval=0.01")
fail() { echo "FAIL: $*"; tail -30 "$work"/*/log; exit 1; }
run() { # dir [args]: the exit code of sable
  local dir=$1; shift; mkdir -p "$dir"
  (cd "$dir" && "$sable" "$prm" "${common[@]}" "$@" > log 2>&1)
}
column() { # file step column
  /usr/bin/python3 -c '
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
print(next(r[sys.argv[3]] for r in rows if int(float(r["step"])) == int(sys.argv[2])))' "$@"; }
flat() { tr -s ' \n\t' '   ' < "$1"; }

case "$mode" in
  nan-once)
    run "$work/clean" || fail "the clean run failed"
    SABLE_TEST_NAN_AT_STEP=5 run "$work/nan" || fail "the run with one NaN failed"
    flat "$work/nan/log" | grep -Eq "step 5 failed: a NaN or Inf appeared in phi_s, v_s or p_s at step 5 .*; retry 1 of 4 with dt x 0.25" ||
      fail "no retry message"
    s="$work/nan/run/statistics.csv"; c="$work/clean/run/statistics.csv"
    [ "$(column "$s" 5 step_retries)" = 1 ] || fail "step 5 shows no retry"
    /usr/bin/python3 - "$s" "$c" <<'PY' || fail "dt or volume wrong"
import csv, sys
nan, clean = (list(csv.DictReader(open(f))) for f in sys.argv[1:])
step = lambda rows, n: next(r for r in rows if int(float(r["step"])) == n)
ratio = float(step(nan, 5)["dt"]) / float(step(clean, 5)["dt"])
v0, v1 = float(nan[0]["solid_volume"]), float(nan[-1]["solid_volume"])
print(f"retried dt / clean dt = {ratio:.12g}; relative solid volume change {abs(v1 - v0) / v0:.3g}")
sys.exit(0 if abs(ratio - 0.25) < 1e-12 and abs(v1 - v0) <= 1e-12 * v0 else 1)
PY
    ;;
  nan-always)
    SABLE_TEST_NAN_AT_STEP=5 SABLE_TEST_NAN_ALWAYS=1 run "$work/nan" &&
      fail "the run ended normally despite a NaN in every try"
    flat "$work/nan/log" | grep -Eq "a NaN or Inf appeared in phi_s, v_s or p_s at step 5 .* and in each of 4 retries with a smaller time step. The run stops at t = [0-9.e-]+ s \(step 4\); the output holds this last good state; a checkpoint of it is in run/checkpoints" ||
      fail "the message does not name the NaN, the retries and the last good state"
    [ -f "$work/nan/run/checkpoints/step-000004/run.bin" ] || fail "no checkpoint of step 4"
    t4=$(column "$work/nan/run/statistics.csv" 4 time)
    last=$(grep -o 'timestep="[^"]*"' "$work/nan/run/solution.pvd" | tail -1 | cut -d'"' -f2)
    /usr/bin/python3 -c "import sys; sys.exit(abs($t4 - $last) > 1e-12 * $t4)" ||
      fail "the last output ($last s) is not the last good state ($t4 s)"
    [ "$(tail -1 "$work/nan/run/statistics.csv" | cut -d, -f1)" = 4 ] ||
      fail "the statistics go past the last good step"
    run "$work/nan" --set "Checkpointing/Resume computation=true" ||
      fail "resuming from the last good state failed"
    grep -q "resumed from run/checkpoints/step-000004 at step 4" "$work/nan/log" ||
      fail "did not resume from step 4"
    echo "stopped at step 4 (t = $t4 s) with an output and a checkpoint; resumed to the end"
    ;;
  collapse)
    SABLE_TEST_NAN_AT_STEP=5 SABLE_TEST_NAN_ALWAYS=1 run "$work/c" \
      --set "Time stepping/Minimum time step=0.001" &&
      fail "the run ended normally"
    flat "$work/c/log" | grep -Eq "the time step collapsed to 0.0005 s < Minimum time step = 0.001 s at step 5 .*The run stops at t = [0-9.e-]+ s \(step 4\)" ||
      fail "the message does not name the collapse"
    ;;
  qp)
    # Ipopt cut to 2 iterations without the active-set polish cannot reach
    # the tolerance once the column lands (near t = 0.1 s).
    run "$work/q" --set "Time stepping/End time=0.2" \
      --set "Solid pressure/Solver name=ipopt" \
      --set "Solid pressure/Fallback solver=none" \
      --set "Solid pressure/Ipopt/Polish=false" \
      --set "Solid pressure/Ipopt/Maximum iterations=2" &&
      fail "the run ended normally"
    # It gives up either in one step's retries or, when a smaller step gets
    # through, once the retries have driven dt below the minimum.
    flat "$work/q/log" | grep -Eq "Solid pressure: the QP did not converge at step [0-9]+ .*residual [0-9.e+-]+ > tolerance 1e-06.*The run stops at t = " ||
      fail "the message does not name the QP"
    ;;
  *) fail "unknown mode $mode";;
esac
grep -E "failed|stops" "$work"/*/log | head -3
echo "OK: $mode"
