#!/usr/bin/env bash
# Refresh constraints.txt, the lock of every dependency (direct and transitive) of the
# project with its test and interop extras: resolve them afresh in a new venv, as pip does
# on a new machine today, and write the exact versions. Then re-run the synthesis in a
# venv made from the new lock and review what changed (CONTRIBUTING.md, "The lock").
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python3}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$PY" -m venv "$tmp/venv"
"$tmp/venv/bin/pip" install -q '.[test,interop,docs]'
{
    echo "# The lock: exact versions of every dependency of semiactive-ftc and its test,"
    echo "# interop and docs extras, resolved by pip in a fresh venv (Python $("$tmp/venv/bin/python" -c 'import platform; print(platform.python_version())'), $(uname -s) $(uname -m))."
    echo "# Used as a pip constraints file by the README's quick start and scripts/test.sh:"
    echo "#   pip install -c constraints.txt -e '.[test,interop,docs]'"
    echo "# Refresh with: bash scripts/lock.sh (then see CONTRIBUTING.md, \"The lock\")."
    # --all: setuptools too (osqp needs it at run time); pip itself stays the venv's own
    "$tmp/venv/bin/pip" freeze --all --exclude-editable --exclude semiactive-ftc --exclude pip \
        | LC_ALL=C sort -f
} > constraints.txt.new
mv constraints.txt.new constraints.txt
echo "constraints.txt: $(grep -c '==' constraints.txt) pins" >&2
