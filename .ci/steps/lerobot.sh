#!/usr/bin/env bash
# LeRobot's own code against handctl's plugins (issue 25; docs/lerobot.md, "CI"): a venv of its own
# (.venv-lerobot, Python 3.12) with LeRobot 0.6.1 as pip resolves it (lerobot[core-scripts], the extra
# LeRobot names for its record/replay/teleoperate/calibrate scripts; torch 2.11.0), handctl and both
# plugins installed editable, every version frozen in lerobot-constraints.txt; then the tests of
# tests/lerobot with pytest (in the main venv they skip: no LeRobot there).
# Re-run: the venv is kept while its inputs (this script, the constraints, the pyproject files) are
# unchanged, so a second run only runs the tests. LEROBOT_VENV and LEROBOT_PYTHON override the defaults.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=${LEROBOT_VENV:-.venv-lerobot}
python=${LEROBOT_PYTHON:-}
if [ -z "$python" ]; then     # LeRobot 0.6.1 needs Python >= 3.12: python3.12, else pyenv's newest 3.12
    for candidate in python3.12 $(ls -d "$(pyenv root 2>/dev/null || echo /root/.pyenv)"/versions/3.12*/bin/python3.12 \
                                  2>/dev/null | sort -V | tail -n 1); do
        if "$candidate" -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null; then
            python=$candidate
            break
        fi
    done
fi
if [ -z "$python" ]; then
    echo "lerobot step: no Python 3.12 here (LeRobot 0.6.1 needs it); set LEROBOT_PYTHON" >&2
    exit 1
fi
constraints=.ci/steps/lerobot-constraints.txt
lerobot="lerobot[core-scripts]==0.6.1"
started=$(date +%s)

pip() {   # pip in the venv, without the lines about local index folders this machine does not have.
    # --no-compile: byte-compiling every file of torch's 5 GB takes longer than unpacking them; Python
    # compiles what the tests import, once.
    "$venv/bin/python" -m pip --disable-pip-version-check "$@" 2> >(grep -v 'is neither a file nor a directory' >&2)
}

inputs=$(cat "$0" "$constraints" pyproject.toml plugins/*/pyproject.toml | sha256sum | cut -d' ' -f1)
stamp="$venv/.handctl-inputs"
if [ -x "$venv/bin/python" ] && [ "$(cat "$stamp" 2>/dev/null)" = "$inputs" ]; then
    echo "lerobot step: $venv is up to date"
else
    echo "lerobot step: building $venv ($lerobot, versions from $constraints)"
    rm -f "$stamp"
    "$python" -m venv --clear "$venv"     # inputs changed (or a first run): from scratch
    pip install -q --no-compile -c "$constraints" "$lerobot" pytest pytest-timeout \
        -e . -e plugins/lerobot_robot_handctl -e plugins/lerobot_teleoperator_handctl
    pip check
    echo "$inputs" > "$stamp"
    echo "lerobot step: $venv built in $(( $(date +%s) - started )) s"
fi
# pyproject's addopts ask for pytest-xdist, which this venv does not have: one process, in order.
HANDCTL_REQUIRE_LEROBOT=1 "$venv/bin/python" -m pytest tests/lerobot -o addopts="" -p no:cacheprovider -q -rs
# `--units lerobot` against LeRobot's own MotorsBus arithmetic (tools/lerobot_units_check.py; a slow test of
# the main suite, skipped there without a Python that has LeRobot): handctl's side in the main venv
# (HANDCTL_PYTHON, default .venv, which .ci/run builds first), LeRobot's in this one. pytest's summary is the
# step's last line.
main_python=${HANDCTL_PYTHON:-.venv/bin/python}
if [ ! -x "$main_python" ]; then
    echo "lerobot step: no main venv at $main_python for the units check; set HANDCTL_PYTHON" >&2
    exit 1
fi
HANDCTL_LEROBOT_PYTHON="$(cd "$venv" && pwd)/bin/python" "$main_python" -m pytest \
    tests/hands/test_hands_lerobot_units_check.py -m slow -n 0 -p no:cacheprovider -q -rs
