"""The README and the docs pages work as printed: their runnable shell and Python blocks
run from a fresh copy.

Marker convention: every fenced block tagged as shell (bash, sh, shell, zsh, console) or
Python (python, py, python3) carries one marker on the nearest non-blank line above its
opening fence:

    <!-- runnable -->                      the test runs it
    <!-- runnable, needs: TOOL -->         the test runs it where the third-party TOOL is
                                           found (TOOLS below), else skips it and says so
    <!-- not-runnable: REASON -->          it cannot run here, and REASON says why

An unmarked shell or Python block fails the test, so a new block must be classified.

How the runnable blocks run: as a reader at one terminal who follows the README from the
top, then the docs pages in the order of mkdocs.yml's nav (DOCS). A fresh copy of the
repository (the files git tracks or would track: no .venv, build/ or results/) is the
working directory; the shell blocks run in that reading order in one bash session (so
`cd`, `source .venv/bin/activate` or `eval "$(...)"` in one block holds for the next),
each top-level command checked for a non-zero exit status (pipefail); a Python block runs
with the copy's own `.venv/bin/python`. The environment is the test's, minus any
virtualenv (PATH, VIRTUAL_ENV, PYTHONPATH, PYTHONHOME), with MPLBACKEND=Agg: whatever the
blocks need (the venv, FMUs, extras) the README and the pages must set up.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from master.interop.hosts import shared_tool
from tests.paths import ROOT

README = ROOT / "README.md"
_NAV_PAGE = re.compile(r"^\s*-\s*(?:[^:]+:\s*)?([\w./-]+\.md)\s*$")


def doc_files() -> list[Path]:
    """README.md, then every page of mkdocs.yml's nav in its order."""
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8").split("\nnav:", 1)[1]
    pages = [m.group(1) for line in nav.splitlines() if (m := _NAV_PAGE.match(line))]
    return [README] + [ROOT / "docs" / name for name in pages]


DOCS = doc_files()
SHELL = {"bash", "sh", "shell", "zsh", "console"}
PYTHON = {"python", "py", "python3"}
TIMEOUT = 1800  # [s] for all runnable blocks together (a venv, FMU builds and runs)

_FENCE = re.compile(r"^( {0,3})(`{3,}|~{3,})\s*([^\s`]*)")
_RUNNABLE = re.compile(r"^<!--\s*runnable\s*(?:,\s*needs:\s*([\w-]+)\s*)?-->$")
# third-party tools a block may need: name -> (environment variable, path under
# ../shared/tools); the driver gets the variable set to where the tool was found
TOOLS = {"omsimulator": ("SFTC_OMSIMULATOR", "omsimulator"),
         "fmucheck": ("SFTC_FMUCHECK", "fmi-checkers/fmuCheck.linux64"),
         "fmusim": ("SFTC_FMUSIM", "fmi-checkers/fmusim")}
_NOT_RUNNABLE = re.compile(r"^<!--\s*not-runnable\s*:(.*)-->$")


@dataclass
class Block:
    line: int  # 1-based line of the opening fence
    lang: str
    code: str
    marker: str | None  # "runnable", "not-runnable" or None
    reason: str = ""
    needs: str | None = None  # a third-party tool of TOOLS the block needs
    doc: str = "README.md"  # the file it is in, relative to the repository root

    @property
    def kind(self) -> str | None:
        return "shell" if self.lang in SHELL else "python" if self.lang in PYTHON else None


def parse_blocks(text: str, doc: str = "README.md") -> list[Block]:
    """Every fenced block of a Markdown text with the marker above it (if any)."""
    lines = text.splitlines()
    blocks, i = [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, fence, lang = len(m.group(1)), m.group(2), m.group(3).lower()
        start, body = i, []
        i += 1
        while i < len(lines):
            close = lines[i].strip()
            if close.startswith(fence[0] * len(fence)) and not close.strip(fence[0]):
                break
            body.append(lines[i][indent:] if lines[i][:indent].isspace() else lines[i])
            i += 1
        i += 1
        prev = next((lines[j].strip() for j in range(start - 1, -1, -1) if lines[j].strip()),
                    "")
        marker, reason, needs = None, "", None
        if m1 := _RUNNABLE.match(prev):
            marker, needs = "runnable", m1.group(1)
        elif m2 := _NOT_RUNNABLE.match(prev):
            marker, reason = "not-runnable", m2.group(1).strip()
        blocks.append(Block(start + 1, lang, "\n".join(body) + "\n", marker, reason, needs,
                            doc))
    return blocks


def classification_problems(blocks: list[Block]) -> list[str]:
    out = []
    for b in blocks:
        if b.kind is None:
            continue
        if b.marker is None:
            out.append(f"{b.doc}:{b.line}: {b.lang} block has no marker: put "
                       "'<!-- runnable -->' or '<!-- not-runnable: REASON -->' above it")
        elif b.marker == "not-runnable" and not b.reason:
            out.append(f"{b.doc}:{b.line}: 'not-runnable' needs a reason")
        elif b.needs is not None and b.needs not in TOOLS:
            out.append(f"{b.doc}:{b.line}: unknown tool {b.needs!r}; known: {sorted(TOOLS)}")
    return out


def find_tools(blocks: list[Block]) -> tuple[dict[str, str], dict[str, str]]:
    """The tools the blocks need: (variable -> path of each tool found, tool -> where it
    was looked for, for each tool absent)."""
    found, absent = {}, {}
    for name in sorted({b.needs for b in blocks if b.needs}):
        var, relative = TOOLS[name]
        path, where = shared_tool(var, relative)
        if path is None:
            absent[name] = where
        else:
            found[var] = str(path)
    return found, absent


def commands(code: str) -> list[tuple[int, str]]:
    """The block split into top-level shell commands: (0-based line offset, text). A chunk
    ends at the first line where the text so far parses (bash -n) and does not continue."""
    out, chunk, first = [], [], 0
    for k, line in enumerate(code.splitlines()):
        if not chunk:
            first = k
        chunk.append(line)
        text = "\n".join(chunk) + "\n"
        if line.rstrip().endswith("\\"):
            continue
        ok = subprocess.run(["bash", "-n"], input=text, text=True,
                            capture_output=True).returncode == 0
        if ok:
            if text.strip() and not all(s.strip().startswith("#") or not s.strip()
                                        for s in chunk):
                out.append((first, text))
            chunk = []
    if chunk:  # never parsed: let bash report the syntax error when it runs
        out.append((first, "\n".join(chunk) + "\n"))
    return out


def _fresh_copy(dest: Path) -> None:
    """The repository as a fresh clone would have it (tracked and not-ignored files, as
    they are in the working tree)."""
    r = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z", "--cached", "--others",
                        "--exclude-standard"], capture_output=True, check=True)
    for name in sorted(set(filter(None, r.stdout.decode().split("\0")))):
        src = ROOT / name
        if not src.exists() and not src.is_symlink():
            continue  # deleted in the working tree
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, target, follow_symlinks=False)


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME", "LD_PRELOAD")}
    venv_bins = {str(Path(sys.executable).parent)}
    path = [p for p in env.get("PATH", "").split(os.pathsep)
            if p and p not in venv_bins and not (Path(p).parent / "pyvenv.cfg").exists()]
    env["PATH"] = os.pathsep.join(path)
    env["MPLBACKEND"] = "Agg"
    return env


def driver_script(blocks: list[Block], repo: Path, scripts: Path,
                  absent: frozenset[str] = frozenset()) -> str:
    """One bash session that runs the runnable blocks in order and stops at the first
    command that fails, naming its file and line; a block whose tool is in ``absent`` is
    not run (a line says so)."""
    out = ["set -o pipefail", f"cd {_q(repo)}"]
    for n, b in enumerate(blocks):
        if b.marker != "runnable" or b.kind is None:
            continue
        if b.needs in absent:
            out.append(f"echo '@@ {b.doc}:{b.line + 1}: skipped, needs {b.needs}' >&2")
            continue
        if b.kind == "python":
            f = scripts / f"block{n:03d}_{b.line:04d}.py"
            f.write_text(b.code)
            out += [f"echo '@@ {b.doc}:{b.line + 1}: python block' >&2",
                    f'{_q(repo)}/.venv/bin/python {_q(f)} </dev/null',
                    f"rc=$?; [ $rc -eq 0 ] || {{ echo '@@ FAILED (exit '$rc') {b.doc}:"
                    f"{b.line + 1}' >&2; exit $rc; }}"]
            continue
        for offset, text in commands(b.code):
            line = b.line + 1 + offset
            f = scripts / f"block{n:03d}_{b.line:04d}_{offset:03d}.sh"
            f.write_text(text)
            first = text.strip().splitlines()[0][:70].replace("'", "")
            out += [f"echo '@@ {b.doc}:{line}: {first}' >&2",
                    f"source {_q(f)} </dev/null",
                    f"rc=$?; [ $rc -eq 0 ] || {{ echo '@@ FAILED (exit '$rc') {b.doc}:"
                    f"{line}' >&2; exit $rc; }}"]
    out.append("echo '@@ all runnable blocks passed' >&2")
    return "\n".join(out) + "\n"


def _q(p: Path) -> str:
    return "'" + str(p).replace("'", "'\\''") + "'"


# -- the harness itself ------------------------------------------------------------------
SAMPLE = """\
text
<!-- runnable -->
```bash
echo one && \\
  echo two
for i in 1 2; do
  echo $i
done
# a comment
```

<!-- not-runnable: needs a GPU -->

```python
print(1)
```

```sh
echo unmarked
```

<!-- not-runnable: -->
~~~console
$ ls
~~~

```text
not code
```
"""


def test_parser_finds_blocks_markers_and_languages():
    blocks = parse_blocks(SAMPLE)
    assert [(b.line, b.lang, b.marker) for b in blocks] == [
        (3, "bash", "runnable"), (14, "python", "not-runnable"), (18, "sh", None),
        (23, "console", "not-runnable"), (27, "text", None)]
    assert blocks[1].reason == "needs a GPU"
    assert blocks[1].code == "print(1)\n"
    problems = classification_problems(blocks)
    assert len(problems) == 2
    assert "README.md:18" in problems[0] and "no marker" in problems[0]
    assert "README.md:23" in problems[1] and "needs a reason" in problems[1]


def test_commands_split_at_complete_top_level_commands():
    code = parse_blocks(SAMPLE)[0].code
    assert [off for off, _ in commands(code)] == [0, 2]  # the comment is no command
    assert commands(code)[1][1].startswith("for i in 1 2; do")


def test_driver_stops_at_the_failing_command_and_keeps_state(tmp_path):
    text = ("<!-- runnable -->\n```bash\nexport GREETING=hi\ncd sub\n```\n"
            "<!-- runnable -->\n```bash\ntest \"$GREETING\" = hi && test \"${PWD##*/}\" = sub\n"
            "false && echo never\necho not reached\n```\n")
    (tmp_path / "repo" / "sub").mkdir(parents=True)
    (tmp_path / "s").mkdir()
    script = driver_script(parse_blocks(text), tmp_path / "repo", tmp_path / "s")
    r = subprocess.run(["bash", "-c", script], capture_output=True, text=True)
    assert r.returncode == 1
    assert "@@ FAILED (exit 1) README.md:9" in r.stderr
    assert "not reached" not in r.stdout


# -- the README and the docs pages ----------------------------------------------------------
def _all_blocks() -> list[Block]:
    """The blocks of README.md and of every docs page, in reading order."""
    return [b for doc in DOCS for b in parse_blocks(doc.read_text(encoding="utf-8"),
                                                    str(doc.relative_to(ROOT)))]


def test_every_docs_page_is_read():
    """Every Markdown page of docs/ is in mkdocs.yml's nav, so its blocks are run here."""
    assert set(DOCS[1:]) == set((ROOT / "docs").glob("*.md")), "page missing from the nav"


def test_every_shell_and_python_block_is_classified():
    blocks = _all_blocks()
    problems = classification_problems(blocks)
    assert not problems, "\n".join(problems)
    readme = [b for b in blocks if b.doc == "README.md"]
    assert any(b.marker == "runnable" for b in readme), "the README has no runnable block"


@pytest.mark.slow
def test_runnable_blocks_work_from_a_fresh_copy(tmp_path):
    """Every runnable block of the README and then of the docs pages, those of absent
    third-party tools left out (the next test reports them as skipped)."""
    blocks = _all_blocks()
    repo, scripts = tmp_path / "repo", tmp_path / "blocks"
    scripts.mkdir()
    _fresh_copy(repo)
    found, absent = find_tools(blocks)
    script = driver_script(blocks, repo, scripts, frozenset(absent))
    try:
        r = subprocess.run(["bash", "-c", script], capture_output=True, text=True,
                           env={**_clean_env(), **found}, timeout=TIMEOUT)
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"the blocks did not finish in {TIMEOUT} s:\n{(e.stderr or '')[-4000:]}")
    log = r.stderr.strip().splitlines()
    assert r.returncode == 0, ("a block failed as printed:\n"
                               + "\n".join(log[-40:]) + "\nstdout tail:\n" + r.stdout[-3000:])
    assert log[-1] == "@@ all runnable blocks passed"


@pytest.mark.needs_tools
@pytest.mark.parametrize("tool", sorted({b.needs for b in _all_blocks() if b.needs}))
def test_blocks_of_third_party_tools_ran(tool):
    """A block that needs a third-party tool ran above only where the tool was found:
    skipped, with where it was looked for, where it is absent; where it is found, the path
    the blocks run it from is an executable file or a folder holding one."""
    blocks = [b for b in _all_blocks() if b.needs == tool]
    found, absent = find_tools(blocks)
    if tool in absent:
        pytest.skip(f"{', '.join(f'{b.doc}:{b.line}' for b in blocks)} need {tool}, not "
                    f"found ({absent[tool]}); docs/tools.md says where to get it")
    (path,) = [Path(found[var]) for var in found if var == TOOLS[tool][0]]
    assert (os.access(path, os.X_OK) and path.is_file()) or any(
        os.access(f, os.X_OK) and f.is_file() for f in path.rglob("*")), path


def test_driver_skips_a_block_whose_tool_is_absent(tmp_path):
    text = ("<!-- runnable, needs: omsimulator -->\n```bash\nfalse\n```\n"
            "<!-- runnable -->\n```bash\ntrue\n```\n")
    blocks = parse_blocks(text)
    assert blocks[0].needs == "omsimulator" and blocks[1].needs is None
    (tmp_path / "s").mkdir()
    script = driver_script(blocks, tmp_path, tmp_path / "s", frozenset({"omsimulator"}))
    r = subprocess.run(["bash", "-c", script], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "README.md:3: skipped, needs omsimulator" in r.stderr
