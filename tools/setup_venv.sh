#!/usr/bin/env bash
# Create .venv (if missing) with the pinned dependencies and the six packages installed editable.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=.venv
STAMP=$VENV/.installed
inputs=(requirements.txt tools/setup_venv.sh dog_common/setup.py sim_bridge/setup.py joint_executor/setup.py dqn_decision/setup.py
        dog_tools/setup.py dog_learning/setup.py dog_learning/dog_learning/csrc/pd_substeps.c
        tools/ros2cli_shim/ros2 tools/ros2cli_shim/ros2_shim.py)
if [ -f "$STAMP" ]; then
  fresh=1
  for f in "${inputs[@]}"; do [ ! -e "$f" ] || [ "$f" -ot "$STAMP" ] || fresh=0; done
  # the env's C kernel, built by the editable install of dog_learning (gone after a `git clean`)
  if command -v cc >/dev/null && ! ls dog_learning/dog_learning/_pd_substeps*.so >/dev/null 2>&1; then fresh=0; fi
  [ "$fresh" = 1 ] && exit 0
fi

# Offscreen rendering (figures, videos) needs OSMesa from Debian.
if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "setup: installing libosmesa6 for offscreen rendering"
    (apt-get install -y -q libosmesa6 >/dev/null 2>&1 || { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q libosmesa6 >/dev/null 2>&1; }) \
      || echo "setup: could not install libosmesa6; offscreen rendering (dog-video) will not work"
  else
    echo "setup: libosmesa6 is missing and cannot be installed here (need root + apt-get); offscreen rendering (dog-video) will not work"
  fi
fi

[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
echo "setup: installing pinned dependencies into $VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip 2>&1 | { grep -v "is ignored: it is neither" || true; }
"$VENV/bin/python" -m pip install -q -r requirements.txt 2>&1 | { grep -v "is ignored: it is neither" || true; }
PYTHONWARNINGS=ignore "$VENV/bin/python" -m pip install -q --no-deps --no-build-isolation --config-settings editable_mode=compat -e dog_common -e sim_bridge -e joint_executor -e dqn_decision -e dog_tools -e dog_learning 2>&1 \
  | { grep -v "is ignored: it is neither" || true; }
if [ -f tools/ros2cli_shim/ros2 ]; then
  install -m 755 tools/ros2cli_shim/ros2 "$VENV/bin/ros2"
  install -m 644 tools/ros2cli_shim/ros2_shim.py "$VENV/bin/ros2_shim.py"
fi
touch "$STAMP"
echo "setup: $VENV is ready"
