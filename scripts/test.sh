#!/usr/bin/env bash
# Set up everything and run the whole test suite: the README's second quick-start command,
# and exactly what .ci/run runs. Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
# ecospy (interop tests) links against Intel TBB 12, which pip cannot install.
if ! ldconfig -p | grep -q 'libtbb\.so\.12'; then
    SUDO=""
    [ "$(id -u)" = 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq && $SUDO apt-get install -y -qq libtbb12
fi
python3 -m venv .venv
.venv/bin/pip install -q -e '.[test,interop]'
# ecospy's wheel ships its ecos/proxyfmu binaries without the run bit.
.venv/bin/python -c "from master.interop.hosts import ensure_executable; ensure_executable()"
exec .venv/bin/python -m pytest "$@"
