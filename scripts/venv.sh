# Sourced by scripts/demo and scripts/serve: make .venv ready without redoing work.
# Creates .venv when it is missing; installs the package (and upgrades pip) only when the
# venv is new or pyproject.toml, setup.py or the C draws (_draws.c) changed since the last
# install, so a second run starts at once. The install is editable: Python source changes
# need no reinstall.
cd "$(dirname "$0")/.."
stamp=.venv/.commserver-installed
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
if ! cat pyproject.toml setup.py src/commserver/core/_draws.c | cmp -s - "$stamp"; then
    echo "installing commserver into .venv (again when pyproject.toml or the C draws change)" >&2
    .venv/bin/python -m pip install --quiet --upgrade pip >/dev/null
    .venv/bin/python -m pip install --quiet -e .
    cat pyproject.toml setup.py src/commserver/core/_draws.c >"$stamp"
fi
