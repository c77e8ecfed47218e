#!/usr/bin/env bash
# bridge/python/vfslam_lcm_publisher.py without a bridge, over memq:// in one process
# (python_publisher_unit.py says what it asserts).  memq:// sends nothing to any network, so no
# namespace is needed: only the venv and the generated types (common.sh, python_lcm_env).
#   usage: python_publisher_unit.sh BIN_DIR WORK_DIR
. "$(dirname "$0")/common.sh"
python_lcm_env
cd "$WORK"
exec "$VFSLAM_PY" "$HERE/python_publisher_unit.py" "$HERE/../.." "$WORK"
