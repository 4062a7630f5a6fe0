#!/usr/bin/env bash
# Set up everything and run the whole test suite: the README's second quick-start command,
# and exactly what .ci/run runs. Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
step() { printf '[test.sh %s] %s\n' "$(date +%H:%M:%S)" "$*" >&2; }  # progress of the set-up
# Debian run-time libraries pip cannot install: Intel TBB 12 (ecospy) and libxml2 +
# libminizip1 (the reference simulator fmusim of tests/interop/test_fmi_checkers.py); gcc builds
# the FMUs' loader (fmus/loader/).
missing=()
ldconfig -p | grep -q 'libtbb\.so\.12' || missing+=(libtbb12)
ldconfig -p | grep -q 'libxml2\.so\.2' || missing+=(libxml2)
ldconfig -p | grep -q 'libminizip\.so\.1' || missing+=(libminizip1)
command -v gcc >/dev/null || missing+=(gcc)
# Debian's own python3.11 (libpython linked into the executable) is one of the Python
# hosts tests/loader/test_loader.py runs the FMUs in, from a venv made from it.
if [ -x /usr/bin/python3.11 ] && ! /usr/bin/python3.11 -c "import ensurepip" 2>/dev/null; then
    missing+=(python3.11-venv)
fi
if [ ${#missing[@]} -gt 0 ]; then
    SUDO=""
    [ "$(id -u)" = 0 ] || SUDO="sudo"
    step "installing Debian packages: ${missing[*]}"
    $SUDO apt-get update -qq && $SUDO apt-get install -y -qq "${missing[@]}"
fi
step "creating .venv and installing the project with its test, interop and docs extras (versions of constraints.txt)"
python3 -m venv .venv
.venv/bin/pip install -q -c constraints.txt -e '.[test,interop,docs]'
if [ -x /usr/bin/python3.11 ]; then
    step "creating .venv-system (Debian's python3.11 with fmpy and numpy)"
    /usr/bin/python3.11 -m venv .venv-system
    .venv-system/bin/pip install -q \
        "$(.venv/bin/python -c 'import fmpy; print("fmpy==" + fmpy.__version__)')" \
        "$(.venv/bin/python -c 'import numpy; print("numpy==" + numpy.__version__)')"
    # a Python host with a numpy other than the project's: tests/loader/test_portable.py checks that
    # a portable FMU runs in the host's own Python and numpy there
    step "creating .venv-other-numpy (Debian's python3.11 with fmpy and numpy 2.2.6)"
    /usr/bin/python3.11 -m venv .venv-other-numpy
    .venv-other-numpy/bin/pip install -q \
        "$(.venv/bin/python -c 'import fmpy; print("fmpy==" + fmpy.__version__)')" numpy==2.2.6
fi
# ecospy's wheel ships its ecos/proxyfmu binaries without the run bit.
.venv/bin/python -c "from master.interop.hosts import ensure_executable; ensure_executable()"
step "running the test suite (about 10 minutes on an idle 2-core machine)"
exec .venv/bin/python -m pytest "$@"
