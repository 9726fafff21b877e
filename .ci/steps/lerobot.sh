#!/usr/bin/env bash
# LeRobot's own code against handctl's plugins (issue 25; docs/lerobot.md, "CI"): a venv of its own
# (.venv-lerobot, Python 3.11) with LeRobot 0.4.4, torch 2.14.1 and handctl and both plugins installed
# editable, then the tests of tests/lerobot with pytest (in the main venv they skip: no LeRobot there).
# Re-run: the venv is kept while its inputs (this script, the requirements, the pyproject files) are
# unchanged, so a second run only runs the tests. LEROBOT_VENV and LEROBOT_PYTHON override the defaults.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=${LEROBOT_VENV:-.venv-lerobot}
python=${LEROBOT_PYTHON:-$(command -v python3.11 || command -v python3)}
requirements=.ci/steps/lerobot-requirements.txt
lerobot=lerobot==0.4.4
started=$(date +%s)

pip() {   # pip in the venv, without the lines about local index folders this machine does not have.
    # --no-compile: byte-compiling every file of torch's 5 GB takes longer than unpacking them; Python
    # compiles what the tests import, once.
    "$venv/bin/python" -m pip --disable-pip-version-check "$@" \
        2> >(grep -v -e 'is neither a file nor a directory' -e "pip's dependency resolver does not" \
                     -e '^lerobot 0.4.4 requires' >&2)
}

inputs=$(cat "$0" "$requirements" pyproject.toml plugins/*/pyproject.toml | sha256sum | cut -d' ' -f1)
stamp="$venv/.handctl-inputs"
if [ -x "$venv/bin/python" ] && [ "$(cat "$stamp" 2>/dev/null)" = "$inputs" ]; then
    echo "lerobot step: $venv is up to date"
else
    echo "lerobot step: building $venv ($lerobot, torch from $requirements)"
    rm -f "$stamp"
    "$python" -m venv --clear "$venv"     # inputs changed (or a first run): from scratch
    pip install -q --no-compile $(grep -E '^(torch|torchvision)==' "$requirements")     # from disk where it lies there
    echo "lerobot step: torch installed after $(( $(date +%s) - started )) s"
    pip install -q --no-compile -r "$requirements"
    pip install -q --no-compile --no-deps "$lerobot"
    pip install -q --no-compile --no-deps -e . -e plugins/lerobot_robot_handctl -e plugins/lerobot_teleoperator_handctl
    echo "$inputs" > "$stamp"
    echo "lerobot step: $venv built in $(( $(date +%s) - started )) s"
fi
# pyproject's addopts ask for pytest-xdist, which this venv does not have: one process, in order.
# pytest's summary is the step's last line.
HANDCTL_REQUIRE_LEROBOT=1 "$venv/bin/python" -m pytest tests/lerobot -o addopts="" -p no:cacheprovider -q -rs
