"""scripts/sweep-dask.py on a real Dask cluster on this machine (issue 16).

Each cluster is a `dask scheduler` and two `dask worker` processes (no nanny: one process a
worker, so killing it loses the worker) on 127.0.0.1, on ports the system picks, started and
torn down by the test within bounded waits. C5's tuning sweep (PI* + LPF against C2, as
campaign.rs's C5_GAMMA search runs it) on a small grid runs through the cluster and locally;
the three files must be the same bytes.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT, require_fmu

HARNESS = ROOT / "target" / "release" / "harness"
DRIVER = ROOT / "scripts" / "sweep-dask.py"
DASK = Path(sys.executable).parent / "dask"
FILES = ["sweep.csv", "sweep.json", "j_iterations.svg"]
# every wait of these tests is bounded
START_TIMEOUT = 60
RUN_TIMEOUT = 120


def sweep_args() -> list[str]:
    """C5's gamma/tau search, small: 6 combinations of 3 iterations and the reference."""
    return [
        "--plant", str(require_fmu("RefrigerationPlant")),
        "--controller", str(require_fmu("PidLffcController")),
        "--base", "3", "--lffc", "2", "--reference", "2", "-n", "3",
        "--grid", "gamma=0.02,0.05", "--grid", "tau=0,5,10",
    ]


def worker_env() -> dict:
    # no harness on the workers' PATH: a task must be told where the binary is
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}:/usr/bin:/bin"
    return env


class Cluster:
    def __init__(self, address: str, workers: list[subprocess.Popen]):
        self.address, self.workers = address, workers


@contextlib.contextmanager
def cluster(tmp: Path, n_workers: int = 2):
    """A scheduler and `n_workers` worker processes, killed however the test ends."""
    if not HARNESS.is_file():
        pytest.fail(f"{HARNESS} is missing: cargo build --release -p harness")
    tmp.mkdir(parents=True, exist_ok=True)
    procs: list[subprocess.Popen] = []

    def spawn(args: list[str], log: str) -> subprocess.Popen:
        with open(tmp / log, "w") as f:
            p = subprocess.Popen(
                [str(DASK), *args], stdout=f, stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL, env=worker_env(), cwd=tmp,
            )
        procs.append(p)
        return p

    try:
        info = tmp / "scheduler.json"
        spawn(
            ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(info)],
            "scheduler.log",
        )
        deadline = time.monotonic() + START_TIMEOUT
        address = None
        while address is None:
            if time.monotonic() > deadline or procs[0].poll() is not None:
                pytest.fail(f"the scheduler did not start: {(tmp / 'scheduler.log').read_text()}")
            with contextlib.suppress(OSError, ValueError):
                address = json.loads(info.read_text())["address"]
            time.sleep(0.1)
        workers = [
            spawn(
                ["worker", address, "--nthreads", "1", "--no-nanny", "--host", "127.0.0.1",
                 "--no-dashboard", "--name", f"w{i}", "--local-directory", str(tmp / f"w{i}"),
                 "--death-timeout", str(START_TIMEOUT)],
                f"worker{i}.log",
            )
            for i in range(n_workers)
        ]
        from distributed import Client

        with Client(address, timeout=START_TIMEOUT) as c:
            c.wait_for_workers(n_workers, timeout=START_TIMEOUT)
        yield Cluster(address, workers)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        for p in procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=10)


def driver(tmp: Path, *opts: str, out: str = "dask") -> list[str]:
    return [sys.executable, str(DRIVER), *opts, "--harness", str(HARNESS), "--",
            *sweep_args(), "--out", str(tmp / out)]


def local_sweep(tmp: Path) -> Path:
    """The unsplit sweep, run in the folder the driver runs in (the scenario's name is kept)."""
    out = tmp / "local"
    p = subprocess.run(
        [str(HARNESS), "sweep", *sweep_args(), "--out", str(out)],
        cwd=tmp, capture_output=True, text=True, timeout=RUN_TIMEOUT,
    )
    assert p.returncode == 0, p.stderr
    return out


def assert_same_files(a: Path, b: Path):
    for f in FILES:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f"{f} differs"


def shards_running(pid: int) -> list[int]:
    """Running `harness sweep --shard` processes whose parent is `pid` (Linux /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        with contextlib.suppress(OSError):
            stat = (d / "stat").read_text()
            # the command name may hold spaces: the fields after it are state, ppid
            state, ppid = stat[stat.rindex(")") + 2 :].split()[:2]
            if int(ppid) == pid and state not in "ZX" and b"--shard" in (d / "cmdline").read_bytes():
                out.append(int(d.name))
    return out


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] not in "ZX"


def test_a_sweep_through_two_workers_writes_the_local_sweeps_bytes(tmp_path):
    with cluster(tmp_path / "cluster") as c:
        t0 = time.monotonic()
        p = subprocess.run(
            driver(tmp_path, "--scheduler", c.address), cwd=tmp_path,
            capture_output=True, text=True, timeout=RUN_TIMEOUT,
        )
        took = time.monotonic() - t0
    assert p.returncode == 0, p.stderr
    assert "7/7 shards done" in p.stderr, p.stderr
    # both workers ran shards: the summary names each with its count
    summary = [line for line in p.stderr.splitlines() if line.startswith("dask: ")]
    assert len(summary) == 1 and summary[0].count("tcp://127.0.0.1:") == 2, p.stderr
    assert "J against C2, 6 combinations x 3 iterations" in p.stdout
    assert_same_files(local_sweep(tmp_path), tmp_path / "dask")
    assert took < RUN_TIMEOUT


def test_a_worker_killed_while_it_runs_a_shard_loses_nothing(tmp_path):
    with cluster(tmp_path / "cluster") as c:
        victim = c.workers[1]
        run = subprocess.Popen(
            driver(tmp_path, "--scheduler", c.address), cwd=tmp_path,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        try:
            # a shard in flight on the victim: its harness process is running
            deadline = time.monotonic() + RUN_TIMEOUT
            shard = []
            while not shard:
                assert time.monotonic() < deadline, "no shard ever ran on the second worker"
                assert run.poll() is None, "the sweep ended before the second worker ran a shard"
                shard = shards_running(victim.pid)
                time.sleep(0.005)
            os.kill(victim.pid, signal.SIGKILL)
            victim.wait(timeout=10)
            stdout, stderr = run.communicate(timeout=RUN_TIMEOUT)
        finally:
            if run.poll() is None:
                run.kill()
                run.wait()
    assert run.returncode == 0, stderr
    assert_same_files(local_sweep(tmp_path), tmp_path / "dask")
    # the victim was killed in its first shard: the other worker ran all seven, that one again
    summary = [line for line in stderr.splitlines() if line.startswith("dask: ")]
    assert len(summary) == 1 and summary[0].count("tcp://") == 1, stderr
    assert " 7), " in summary[0], stderr
    # the killed worker's harness died with it (no orphan left running)
    deadline = time.monotonic() + 10
    while any(alive(pid) for pid in shard) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(pid) for pid in shard), f"orphaned harness {shard}"


def one_error_line(p: subprocess.CompletedProcess) -> str:
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert p.returncode == 1, p.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    return lines[0]


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_bad_scheduler_or_a_worker_without_the_harness_is_one_error_line(tmp_path):
    def run(*opts: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            driver(tmp_path, *opts), cwd=tmp_path, capture_output=True, text=True,
            timeout=RUN_TIMEOUT,
        )

    # nothing listens there
    line = one_error_line(
        run("--scheduler", f"tcp://127.0.0.1:{free_port()}", "--connect-timeout", "3")
    )
    assert "cannot reach the Dask scheduler" in line, line
    line = one_error_line(run("--scheduler", "nonsense://x", "--connect-timeout", "3"))
    assert "--scheduler nonsense://x" in line, line
    # a bad grid is refused before anything is submitted
    p = subprocess.run(
        [*driver(tmp_path, "--scheduler", "tcp://127.0.0.1:1"), "--grid", "nope=1,2"],
        cwd=tmp_path, capture_output=True, text=True, timeout=RUN_TIMEOUT,
    )
    assert "no parameter `nope`" in one_error_line(p)
    with cluster(tmp_path / "cluster") as c:
        line = one_error_line(run("--scheduler", c.address, "--worker-harness", "harness"))
        assert "no harness binary `harness` on its PATH" in line, line
        line = one_error_line(
            run("--scheduler", c.address, "--worker-harness", "/nonexistent/harness")
        )
        assert "no harness binary at /nonexistent/harness" in line, line
        # every worker lost in the middle: an error after --connect-timeout, not a hang
        t0 = time.monotonic()
        lost = subprocess.Popen(
            driver(tmp_path, "--scheduler", c.address, "--connect-timeout", "3"), cwd=tmp_path,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        try:
            while not any(shards_running(w.pid) for w in c.workers):
                assert time.monotonic() - t0 < RUN_TIMEOUT and lost.poll() is None
                time.sleep(0.005)
            for w in c.workers:
                w.kill()
            _, err = lost.communicate(timeout=RUN_TIMEOUT)
        finally:
            if lost.poll() is None:
                lost.kill()
                lost.wait()
        p = subprocess.CompletedProcess(lost.args, lost.returncode, "", err)
        assert "no worker left on the scheduler for 3 s" in one_error_line(p), err
    assert not (tmp_path / "dask").exists()
