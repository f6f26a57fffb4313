#!/bin/bash
# Usage: expect_failure.sh REGEX COMMAND [ARGS...]
# Succeeds when COMMAND exits non-zero and its output matches REGEX (grep -E):
# the check that bad input is refused with a message that names the problem.
regex="$1"
shift
out=$("$@" 2>&1)
rc=$?
# Match on one line: messages are wrapped.
flat=$(tr -s ' \n\t' '   ' <<<"$out")
if [ $rc -eq 0 ]; then
  echo "expected a non-zero exit from: $*"
  echo "$out"
  exit 1
fi
if ! grep -Eq -- "$regex" <<<"$flat"; then
  echo "exit code $rc, but the output does not match <$regex>:"
  echo "$out"
  exit 1
fi
echo "refused as expected (exit $rc): $(grep -Eo -- "$regex" <<<"$flat" | head -1)"
