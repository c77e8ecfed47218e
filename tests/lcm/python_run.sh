#!/usr/bin/env bash
# One Python test of the LCM bridge, tests/lcm/NAME.py (its docstring says what it asserts), with
# the PyPI lcm package in a venv and the Python types its lcm-gen generates (common.sh,
# python_lcm_env), both made outside any namespace (it has no network).  WHERE is netns: the test
# runs over udpm:// inside a private network namespace (udpm never leaves it); or memq: it uses
# only LCM's in-process provider and needs none.
#   usage: python_run.sh NAME netns|memq BIN_DIR WORK_DIR
name=${1:?usage: $0 NAME netns|memq BIN_DIR WORK_DIR}
where=${2:?usage: $0 NAME netns|memq BIN_DIR WORK_DIR}
shift 2
. "$(dirname "$0")/common.sh"
if [ "${VFSLAM_IN_NETNS:-}" != 1 ]; then
  [ "$where" = memq ] || netns_check
  python_lcm_env
fi
[ "$where" = memq ] || netns_enter "$name" "$where" "$BIN" "$WORK"
cd "$WORK"
exec "$VFSLAM_PY" "$HERE/$name.py" "$BIN" "$WORK"
