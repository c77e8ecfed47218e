#!/usr/bin/env bash
# The Python publisher library against vfslam-lcm-bridge --key, over udpm:// in a private network
# namespace (python_publisher.py says what it asserts).
#   usage: python_publisher.sh BIN_DIR WORK_DIR
# Outside the namespace (it has no network): the venv and the generated Python types
# (common.sh, python_lcm_env).
. "$(dirname "$0")/common.sh"
if [ "${VFSLAM_IN_NETNS:-}" != 1 ]; then
  netns_check
  python_lcm_env
fi
netns_enter "$@"
cd "$WORK"
exec "$VFSLAM_PY" "$HERE/python_publisher.py" "$BIN" "$WORK"
