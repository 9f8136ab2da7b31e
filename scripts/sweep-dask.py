#!/usr/bin/env python3
"""Run `harness sweep` on a Dask cluster: one task per shard, merged by `harness merge`.

    .venv/bin/python scripts/sweep-dask.py --scheduler tcp://HOST:8786 -- \\
        --base 3 --lffc 2 --reference 2 -n 20 --grid gamma=0.02,0.05 --grid tau=0,5 --out DIR

Everything after `--` is `harness sweep`'s arguments. The driver checks them with
`harness sweep --dry-run` (nothing runs on the cluster for a bad grid), submits shard K of N
as one task per shard (`harness sweep ... --shard K/N` run by the task on its worker), gathers
the part files, and writes with `harness merge` the same files as the unsplit sweep.
`--local N` starts a LocalCluster of N worker processes instead of joining a scheduler.

A task runs the harness binary on its worker in the driver's folder, so the workers need the
binary (`--worker-harness`) and the FMUs, scenario and `target/tune/pistar.json` at the driver's
paths: a shared filesystem, as on a Slurm cluster. A worker that dies while it runs a shard
(its harness dies with it) has the shard rescheduled by Dask on another worker.

Errors are one line on stderr, exit status 1, and nothing written.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


class Refused(Exception):
    """A message for the one error line."""


def run_shard(harness: str, cwd: str, args: list[str], index: int, count: int):
    """The task: `harness sweep ARGS --shard index/count` on this worker; the part file's bytes,
    the harness's wall time and the worker."""
    import ctypes
    import os
    import shutil
    import signal
    import subprocess
    import sys
    import tempfile
    import time

    where, tmp_root = "here", None
    try:
        from distributed import get_worker

        w = get_worker()
        where, tmp_root = w.address, w.local_directory
    except (ImportError, ValueError):
        pass
    exe = harness if os.sep in harness else shutil.which(harness)
    if exe is None or not (os.path.isfile(exe) and os.access(exe, os.X_OK)):
        place = f"at {harness}" if os.sep in harness else f"`{harness}` on its PATH"
        raise RuntimeError(
            f"worker {where}: no harness binary {place} (build it there or give --worker-harness)"
        )
    if not os.path.isdir(cwd):
        raise RuntimeError(
            f"worker {where}: no folder {cwd} (the workers run in the driver's folder and need "
            "its files at the same paths)"
        )
    preexec = None
    if sys.platform.startswith("linux"):
        prctl = ctypes.CDLL(None, use_errno=True).prctl

        # PR_SET_PDEATHSIG: a killed worker takes its harness with it, no orphan runs on
        def preexec():
            prctl(1, signal.SIGKILL)

    with tempfile.TemporaryDirectory(prefix="harness-shard-", dir=tmp_root) as d:
        part = os.path.join(d, "part.json")
        t0 = time.perf_counter()
        p = subprocess.run(
            [exe, "sweep", *args, "--shard", f"{index}/{count}", "--out", part],
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            preexec_fn=preexec,
        )
        seconds = time.perf_counter() - t0
        if p.returncode != 0:
            lines = [line for line in p.stderr.splitlines() if line.strip()]
            last = lines[-1] if lines else f"the harness exited with status {p.returncode}"
            last = last.removeprefix("error: ")
            raise RuntimeError(f"shard {index}/{count} on worker {where}: {last}")
        with open(part, "rb") as f:
            return index, f.read(), seconds, where


def split_args(argv: list[str]) -> tuple[list[str], list[str] | None]:
    if "--" not in argv:
        return argv, None
    i = argv.index("--")
    return argv[:i], argv[i + 1 :]


class Parser(argparse.ArgumentParser):
    def error(self, message):
        raise Refused(message)


def sweep_args(args: list[str]) -> tuple[list[str], str | None]:
    """The harness sweep arguments without `--out DIR`, and DIR."""
    rest, out = [], None
    it = iter(args)
    for a in it:
        if a in ("--shard", "--dry-run") or a.startswith("--shard="):
            raise Refused(f"{a}: the driver sets it (one task per shard)")
        if a == "--out":
            out = next(it, None)
            if out is None:
                raise Refused("--out: give the folder to write")
        elif a.startswith("--out="):
            out = a.removeprefix("--out=")
        else:
            rest.append(a)
    return rest, out


def local_harness(given: str | None) -> str:
    if given:
        exe = given if os.sep in given else shutil.which(given)
        if exe is None or not os.access(exe, os.X_OK):
            raise Refused(f"--harness {given}: no such executable")
        return os.path.abspath(exe)
    built = ROOT / "target" / "release" / "harness"
    if built.is_file():
        return str(built)
    found = shutil.which("harness")
    if found is None:
        raise Refused(
            f"no harness binary: {built} is missing (cargo build --release -p harness) "
            "and none is on PATH; or give --harness"
        )
    return found


def plan(harness: str, args: list[str], out: str | None) -> dict:
    """`harness sweep --dry-run`: the arguments checked, and the number of arms."""
    cmd = [harness, "sweep", *args, "--dry-run"] + (["--out", out] if out else [])
    p = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL)
    if p.returncode != 0:
        lines = [line for line in p.stderr.splitlines() if line.strip()]
        raise Refused((lines[-1] if lines else "harness sweep --dry-run failed").removeprefix("error: "))
    return json.loads(p.stdout.strip().splitlines()[-1])


class Progress:
    """Shards done, on stderr: one updating line on a terminal, else a line a tenth."""

    def __init__(self, total: int):
        self.total, self.done, self.t0 = total, 0, time.perf_counter()
        self.tty = sys.stderr.isatty()

    def step(self):
        self.done += 1
        line = f"{self.done}/{self.total} shards done, {time.perf_counter() - self.t0:.1f} s"
        if self.tty:
            print(f"\r{line}", end="" if self.done < self.total else "\n", file=sys.stderr, flush=True)
        elif self.done * 10 // self.total != (self.done - 1) * 10 // self.total:
            print(line, file=sys.stderr, flush=True)


def finished(client, futures, patience: float):
    """Each shard's result as it ends; refused when the cluster has had no worker for
    `patience` seconds (Dask would wait for one for ever)."""
    from distributed import wait

    pending, alone_since = list(futures), None
    while pending:
        try:
            done, rest = wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done, rest = [], pending
        pending = list(rest)
        for f in done:
            yield f.result()
        if done or client.scheduler_info()["workers"]:
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since > patience:
            raise Refused(
                f"no worker left on the scheduler for {patience:g} s ({len(pending)} shards not run)"
            )


def connect(opts):
    """A client on the scheduler, or on a LocalCluster of `--local` workers; and the cluster."""
    from distributed import Client, LocalCluster

    if opts.local is not None:
        if opts.local < 1:
            raise Refused(f"--local {opts.local}: at least one worker")
        cluster = LocalCluster(
            n_workers=opts.local,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        return Client(cluster), cluster
    try:
        client = Client(opts.scheduler, timeout=opts.connect_timeout)
    except Exception as e:  # distributed raises OSError, ValueError, TimeoutError...
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise Refused(f"--scheduler {opts.scheduler}: cannot reach the Dask scheduler ({first})")
    try:
        client.wait_for_workers(1, timeout=opts.connect_timeout)
    except Exception:
        client.close()
        raise Refused(
            f"--scheduler {opts.scheduler}: no worker joined within {opts.connect_timeout:g} s"
        )
    return client, None


def main(argv: list[str]) -> int:
    mine, rest = split_args(argv)
    ap = Parser(
        prog="sweep-dask.py",
        description="harness sweep on a Dask cluster, one task per shard",
        usage="%(prog)s (--scheduler ADDR | --local N) [options] -- HARNESS_SWEEP_ARGS",
    )
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--scheduler", help="address of a running Dask scheduler, tcp://HOST:PORT")
    where.add_argument("--local", type=int, metavar="N", help="start a LocalCluster of N worker processes")
    ap.add_argument("--shards", type=int, help="number of tasks (default: one per arm of the sweep)")
    ap.add_argument("--harness", help="the harness binary here (default: this repository's target/release/harness)")
    ap.add_argument("--worker-harness", help="the harness binary on the workers, a path or a name on their PATH (default: --harness)")
    ap.add_argument("--connect-timeout", type=float, default=10.0, help="seconds to reach the scheduler and to wait for a worker when none is left (default 10)")
    opts = ap.parse_args(mine)
    if rest is None:
        raise Refused("give the harness sweep arguments after `--`")
    args, out = sweep_args(rest)
    harness = local_harness(opts.harness)
    p = plan(harness, args, out)
    shards = min(opts.shards or p["arms"], p["arms"])
    if shards < 1:
        raise Refused(f"--shards {opts.shards}: at least 1")
    # the cluster's own chatter (lost workers, retries) is not the driver's output
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    client, cluster = connect(opts)
    try:
        workers = len(client.scheduler_info()["workers"])
        tag = uuid.uuid4().hex[:8]
        cwd = os.getcwd()
        t0 = time.perf_counter()
        futures = [
            client.submit(
                run_shard,
                opts.worker_harness or harness,
                cwd,
                args,
                k,
                shards,
                key=f"harness-shard-{k}-of-{shards}-{tag}",
            )
            for k in range(shards)
        ]
        progress, parts, busy, ran = Progress(shards), {}, 0.0, {}
        try:
            for k, data, seconds, worker in finished(client, futures, opts.connect_timeout):
                parts[k], busy = data, busy + seconds
                ran[worker] = ran.get(worker, 0) + 1
                progress.step()
        except BaseException:
            client.cancel(futures)
            raise
        wall = time.perf_counter() - t0
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    with tempfile.TemporaryDirectory(prefix="sweep-dask-") as d:
        files = []
        for k in range(shards):
            f = Path(d) / f"part-{k}-of-{shards}.json"
            f.write_bytes(parts[k])
            files.append(str(f))
        rc = subprocess.run([harness, "merge", *files] + (["--out", out] if out else [])).returncode
    counts = ", ".join(f"{w} {n}" for w, n in sorted(ran.items()))
    print(
        f"dask: {shards} shards on {workers} workers ({counts}), {wall:.2f} s from the first submit to the "
        f"last part; the shards' harness runs {busy:.2f} s in all; driver overhead "
        f"{max(wall * workers - busy, 0.0) / shards * 1000:.0f} ms a task "
        "((wall x workers - harness time) / shards)",
        file=sys.stderr,
    )
    return rc


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except Refused as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        print("\ninterrupted: nothing written", file=sys.stderr)
        sys.exit(130)
    except Exception as e:  # a task's error, a lost cluster: one line, not a traceback
        msg = " ".join(str(e).split()) or type(e).__name__
        print(f"error: {msg}", file=sys.stderr)
        sys.exit(1)
