# bench/peers_venv.sh: sourced by bench/outliers.sh and bench/vertigo.sh.  Sets $py to a Python
# that has numpy and, when $peers is 1, GTSAM: the peers venv from ../shared/tools/peers-venv.sh
# (VFSLAM_PEERS_VENV, default ~/.cache/vfslam-peers; /work/peers-venv when that one cannot import
# gtsam and it can; created with VFSLAM_PEERS_TOOLS/peers-venv.sh when neither can), else
# python3 for the numpy-only scoring.  Needs the caller's note, die, run and $work.
venv=${VFSLAM_PEERS_VENV:-$HOME/.cache/vfslam-peers}
tools=${VFSLAM_PEERS_TOOLS:-../shared/tools}
if ! "$venv/bin/python" -c 'import gtsam' 2>/dev/null; then
  if [ -z "${VFSLAM_PEERS_VENV:-}" ] && /work/peers-venv/bin/python -c 'import gtsam' 2>/dev/null; then
    venv=/work/peers-venv
  elif [ "$peers" = 1 ]; then
    [ -x "$tools/peers-venv.sh" ] || die "no $tools/peers-venv.sh (set VFSLAM_PEERS_TOOLS)"
    note "creating the peers venv in $venv (a few minutes)"
    run "$work/venv.log" "$tools/peers-venv.sh" "$venv"
  fi
fi
py=$venv/bin/python
if [ "$peers" = 1 ]; then
  "$py" -c 'import gtsam, numpy' || die "the peers venv in $venv cannot import gtsam"
elif ! "$py" -c 'import numpy' 2>/dev/null; then
  py=$(command -v python3)
  "$py" -c 'import numpy' 2>/dev/null || die "the scoring needs numpy (the peers venv or python3)"
fi
