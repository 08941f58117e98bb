# Sourced by scripts/demo and scripts/serve: make .venv ready without redoing work.
# Creates .venv when it is missing; installs the package (and upgrades pip) only when the
# venv is new or pyproject.toml changed since the last install, so a second run starts at
# once. The install is editable: source changes need no reinstall.
cd "$(dirname "$0")/.."
stamp=.venv/.commserver-installed
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
if ! cmp -s pyproject.toml "$stamp"; then
    echo "installing commserver into .venv (once, and again when pyproject.toml changes)" >&2
    .venv/bin/python -m pip install --quiet --upgrade pip >/dev/null
    .venv/bin/python -m pip install --quiet -e .
    cp pyproject.toml "$stamp"
fi
