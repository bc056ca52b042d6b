# Sourced by the GPU scripts here (study.sh, ratio.sh, ...), from the repository root.
# OUT: the results folder; the remote-GPU tool sets it, elsewhere it defaults to
# runs/device/SCRIPT. A staged machine (one reached through size-limited copies, README.md
# "Hosts reached through size-limited copies") installs from .device/b/install.sh; any other
# host runs in the current environment, which must import ahc and mujoco.
OUT=${OUT:-runs/device/$(basename "${BASH_SOURCE[1]:-device}" .sh)}
mkdir -p "$OUT" && OUT=$(cd "$OUT" && pwd) || exit 9
export OUT
# STAGED=0 uses the current environment even where .device/b exists (this repo's tests do).
if [ "${STAGED:-}" != 0 ] && [ -f .device/b/install.sh ]; then
  STAGED=1
  source .device/b/install.sh || exit 9
else
  STAGED=0
  python3 -c "import ahc.cli, mujoco" 2> /dev/null \
    || { echo "error: python3 cannot import ahc and mujoco: activate their environment"; exit 9; }
fi
export PYTHONUNBUFFERED=1
# The last table sim_gpu.py printed to log $1 (it prints one after each env count), to the end.
last_table() { awk '/MuJoCo Warp on/ {buf = ""} {buf = buf $0 "\n"} END {printf "%s", buf}' "$1"; }
