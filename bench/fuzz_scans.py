"""Hostile-input run of ``substrate check`` over genuine instrument files: every file of a
folder (e.g. SurfaceTopography's ``test/file_format_examples``, LGPL/MIT as its LICENSE.md
says; not copied into this repository) against each preset design, each run in a fresh
child process under an address-space limit.

    .venv/bin/python bench/fuzz_scans.py FOLDER [--as-gb 4] [--timeout 60] [--preset 1.0mm]

A run passes when it ends within the timeout with an exit code of 0-3 (the verdicts and
"invalid input") or 70 (an internal error, reported as such) and prints no traceback.
Printed: one Markdown row per file and preset (file, preset, exit, wall s, peak RSS MB,
the first line of stderr), then the failures. The exit status is 1 when any run failed.
Not part of pytest.
"""

from __future__ import annotations

import argparse
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OK_EXITS = {0, 1, 2, 3, 70}


def _limit(as_bytes: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (as_bytes, as_bytes))
        os.setsid()  # its own group: a timeout kills it and anything it started
    return apply


#: the child runs ``substrate`` as ``-m substrate`` does and, at exit, writes its own peak
#: RSS (``VmHWM``: ru_maxrss of a forked child keeps the size of the image it was forked
#: from, here this runner's) as the last line of stderr
_CHILD = ("import atexit, runpy, sys\n"
          "def hwm():\n"
          "    for ln in open('/proc/self/status'):\n"
          "        if ln.startswith('VmHWM:'):\n"
          "            sys.stderr.write('\\n' + _MARK + ln.split()[1] + '\\n')\n"
          "atexit.register(hwm)\n"
          "sys.argv = ['substrate', *sys.argv[1:]]\n"
          "runpy.run_module('substrate', run_name='__main__', alter_sys=True)\n")
_MARK = "fuzz-vmhwm-kb "


def run_one(scan: Path, design: Path, *, as_bytes: int, timeout: float) -> dict:
    cmd = [sys.executable, "-c", f"_MARK = {_MARK!r}\n" + _CHILD, "check", str(scan),
           "--design", str(design)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                         preexec_fn=_limit(as_bytes), cwd=tempfile.gettempdir())
    try:
        out, err = p.communicate(timeout=timeout)
        hung = False
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        hung = True
    wall = time.perf_counter() - t0
    # run_one runs in a forked helper (_peak) with this one child: its RUSAGE_CHILDREN
    # peak is the child's
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    text = err.decode("utf-8", "replace")
    if _MARK in text:  # the child's own figure (a hung child killed writes none)
        text, _, kb = text.rpartition(_MARK)
        rss = int(kb.split()[0]) / 1024
        text = text.rstrip("\n")
    said = out.decode("utf-8", "replace")  # a verdict: the report's verdict and reason
    verdict = " / ".join(" ".join(ln.split()) for ln in said.splitlines()
                         if ln.startswith(("verdict", "reason")))
    lines = [ln for ln in text.splitlines() if ln.startswith("substrate:")] or \
        ([verdict] if verdict else []) or \
        [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("[")][-1:] or [""]
    return {"exit": "hang" if hung else p.returncode, "wall": wall, "rss_mb": rss,
            "first": lines[0][:160], "traceback": "Traceback" in text + said, "hung": hung}


def _peak(fn):
    """Run ``fn`` in a forked helper so that RUSAGE_CHILDREN holds only its child's peak."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        out = fn()
        os.write(w, repr(out).encode())
        os._exit(0)
    os.close(w)
    data = b""
    while chunk := os.read(r, 65536):
        data += chunk
    os.close(r)
    os.waitpid(pid, 0)
    import ast

    return ast.literal_eval(data.decode())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--as-gb", type=float, default=4.0, help="address-space limit (GB)")
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--preset", action="append", help="preset(s), default 1.0mm and 2.3mm")
    ap.add_argument("--only", help="only files whose name contains this")
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from substrate import preset

    presets = a.preset or ["1.0mm", "2.3mm"]
    tmp = Path(tempfile.mkdtemp(prefix="fuzz-scans-"))
    designs = {p: preset(p).save(tmp / f"{p}.toml") for p in presets}
    files = sorted(f for f in a.folder.iterdir() if f.is_file()
                   and (a.only is None or a.only in f.name))
    bad = []
    print("| file | preset | exit | wall s | peak RSS MB | first line |")
    print("|---|---|---|---|---|---|")
    for f in files:
        for p in presets:
            r = _peak(lambda f=f, p=p: run_one(f, designs[p], as_bytes=int(a.as_gb * 1e9),
                                               timeout=a.timeout))
            first = r["first"].replace("|", "\\|").replace(str(a.folder) + "/", "")
            print(f"| {f.name} | {p} | {r['exit']} | {r['wall']:.1f} | {r['rss_mb']:.0f} | "
                  f"{first} |", flush=True)
            if r["hung"] or r["traceback"] or r["exit"] not in OK_EXITS:
                bad.append((f.name, p, r["exit"], r["first"]))
    print(f"\n{len(files)} files x {len(presets)} presets; {len(bad)} failures")
    for b in bad:
        print("FAIL", *b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
