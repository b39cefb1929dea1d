"""`mechc sample` in child processes: killed with SIGKILL at a random moment and run again,
a dataset equals an uninterrupted run's byte for byte in its arrays, its measures included
(unfiltered, and filtered with its staging and compaction); and the memory a run takes is
bounded by its chunk size, not by N (traced with tracemalloc in a child).
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_sample import FAMILY, arrays, same

from mechc.cli import main


def _child(args: list[str]) -> subprocess.Popen:
    env = dict(os.environ, NO_COLOR="1")
    return subprocess.Popen([sys.executable, "-m", "mechc", "sample", "-q", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)


def _kill_when_writing(p: subprocess.Popen, out: Path, delay: float) -> bool:
    """SIGKILL ``p`` ``delay`` s after its store appears; False if it ended first."""
    deadline = time.monotonic() + 120
    while not (out / "zarr.json").exists():
        if p.poll() is not None or time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    time.sleep(delay)
    if p.poll() is not None:
        return False
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    return True


def _writing_time(p: subprocess.Popen, out: Path) -> float:
    """How long ``p`` runs after its store appears (it is waited for)."""
    deadline = time.monotonic() + 120
    while not (out / "zarr.json").exists() and p.poll() is None \
            and time.monotonic() < deadline:
        time.sleep(0.005)
    start = time.monotonic()
    p.wait()
    return time.monotonic() - start


@pytest.mark.parametrize("filtered", [False, True])
def test_kill_9_then_the_same_command_equals_an_uninterrupted_run(tmp_path, filtered):
    f = tmp_path / "family.mech"  # (with measures: `M`, and the velocities one needs)
    f.write_text(FAMILY.replace("    simulate {", "    measure b_speed = B.vx\n"
                                                 "    measure reach = dist(O2, P)\n"
                                                 "    simulate {"))
    args = [str(f), "-n", "240", "--chunk", "8", "--method", "uniform", "--workers", "1",
            "--steps", "12"] + (["--keep", "valid"] if filtered else [])
    ref = tmp_path / "ref.zarr"
    # the uninterrupted run, in a child as the killed ones: how long it writes (from its
    # store's appearing to its end) bounds the moments a kill can land inside the writing
    p = _child([*args, "-o", str(ref)])
    writing = _writing_time(p, ref)
    assert p.returncode == 0, p.stderr.read() if p.stderr else ""
    rng = random.Random()
    killed = 0
    for trial in range(2):
        out = tmp_path / f"k{trial}.zarr"
        delay = rng.uniform(0.0, 0.8 * writing)
        p = _child([*args, "-o", str(out)])
        was_killed = _kill_when_writing(p, out, delay)
        killed += was_killed
        if was_killed and trial == 0:  # killed twice in a row: the second run resumes too
            q = _child([*args, "-o", str(out)])
            _kill_when_writing(q, out, rng.uniform(0.0, 0.5))
        assert main(["sample", "-q", *args, "-o", str(out)]) == 0, f"delay {delay:.3f} s"
        same(arrays(out), arrays(ref))
    assert killed, "the child finished before every kill: make the run longer"


def _peak(tmp_path: Path, n: int) -> int:
    f = tmp_path / "family.mech"
    f.write_text(FAMILY)
    out = tmp_path / f"m{n}.zarr"
    code = ("import tracemalloc, sys\n"
            "from mechc.cli import main\n"
            "tracemalloc.start()\n"
            f"rc = main(['sample', '-q', {str(f)!r}, '-n', '{n}', '--chunk', '50', '--steps', "
            f"'90', '--method', 'uniform', '--workers', '1', '-o', {str(out)!r}])\n"
            "print(rc, tracemalloc.get_traced_memory()[1])\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       check=True)
    rc, peak = r.stdout.split()
    assert rc == "0", r.stderr
    return int(peak)


def test_memory_is_bounded_by_the_chunk_not_by_n(tmp_path):
    small, large = _peak(tmp_path, 100), _peak(tmp_path, 2000)
    positions = 2000 * 90 * 5 * 2 * 8  # what the large run's P alone would take at once
    assert large < small + positions / 4, (small, large)
