"""Fault probe of reproduce's runs: worker processes killed or stopped, locally and on a cluster.

:func:`probe` runs ``python -m bayes_featsel reproduce fig2`` (small sizes) as a subprocess and,
once ``k`` of its runs are kept in ``OUT/runs`` (``k`` drawn per trial), hits one worker
process:

- ``local kill``: ``--workers 2``, one worker process SIGKILLed.  Expected: exit status 1
  with one line saying how many runs were kept (``RunsLost``), no traceback, no process left;
  then the same command resumes and exits 0;
- ``local stop``: ``--workers 2 --run-timeout T``, one worker SIGSTOPped.  Expected: as
  above, the line saying that no run finished in T s, the stopped process gone;
- ``cluster kill``: ``--scheduler ADDRESS`` against a real ``dask scheduler`` and ``dask worker
  --nworkers 2`` (started once), one dask worker process SIGKILLed (its nanny starts
  another).  Expected: exit status 0, dask having run the dead worker's run again;
- ``cluster stop``: the same with ``--run-timeout T`` and one dask worker SIGSTOPped.
  Expected: exit status 1 with the one line; the stopped worker is then killed (its nanny
  starts another) and the same command resumes and exits 0.

Every finished ``fig2.nc`` must be the reference's (the same command run serially, before the
trials): its Dataset (``load_figure``) and, for the cluster, its bytes.

Columns: ``tried``; ``ok``; ``crashes`` (another exit status, a traceback, more than one line
of error, or a worker process left behind); ``hangs`` (no exit within the deadline);
``lost_runs`` (runs kept before the fault and gone after it, summed over trials);
``silent_wrong`` (a ``fig2.nc`` that is not the reference's); ``no_fault`` (the command
finished before the fault could land: no fault was tried).

    python benchmarks/_probe_workers.py [--trials 3] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

KINDS = ("local kill", "local stop", "cluster kill", "cluster stop")
COLUMNS = ("tried", "ok", "crashes", "hangs", "lost_runs", "silent_wrong", "no_fault")
RUNS = 6
SIZES = ["--runs", str(RUNS), "--training-policies", "6", "--episodes", "40", "--no-progress"]
#: Seconds a command may take before it is a hang.
DEADLINE = 300.0
#: The --run-timeout of the stop trials: longer than the workers' start (they import the
#: package) and a run, on a loaded machine.
RUN_TIMEOUT = 20.0


def _command(out: Path, *flags: str) -> list[str]:
    return [sys.executable, "-m", "bayes_featsel", "reproduce", "fig2", "--out", str(out),
            *SIZES, *flags]  # fmt: skip


def _workers(pid: int) -> list[Any]:
    """The multiprocessing worker processes below ``pid`` (not its resource tracker)."""
    import psutil

    try:
        children = psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    found = []
    for child in children:
        try:
            if any("spawn_main" in part for part in child.cmdline()):
                found.append(child)
        except psutil.NoSuchProcess:
            continue
    return found


def _kept(out: Path) -> int:
    folder = out / "runs"
    return len(list(folder.glob("run-*.nc"))) if folder.is_dir() else 0


def _wait(proc: subprocess.Popen, deadline: float) -> tuple[int | None, str]:
    try:
        _, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return None, ""
    return proc.returncode, err


def _one_line(err: str, expect: str) -> bool:
    lines = [line for line in err.splitlines() if line.strip()]
    return len(lines) == 1 and "Traceback" not in err and expect in lines[0]


def _gone(processes: list[Any], seconds: float = 20.0) -> bool:
    import psutil

    end = time.monotonic() + seconds
    def alive(process: Any) -> bool:
        try:
            return process.is_running() and process.status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return False

    while time.monotonic() < end:
        if not any(alive(p) for p in processes):
            return True
        time.sleep(0.1)
    return False


def _same(out: Path, reference: Path, *, exact_bytes: bool) -> bool:
    from bayes_featsel.experiments import load_figure

    mine, ref = out / "fig2.nc", reference / "fig2.nc"
    if not mine.is_file():
        return False
    if exact_bytes and mine.read_bytes() != ref.read_bytes():
        return False
    return load_figure(mine, "fig2").identical(load_figure(ref, "fig2"))


def _trial(kind: str, k: int, work: Path, reference: Path, cluster: dict) -> dict:
    """One trial; the outcome row's cells for it."""
    out = work / "out"
    shutil.rmtree(out, ignore_errors=True)
    local = kind.startswith("local")
    stop = kind.endswith("stop")
    flags = ["--workers", "2"] if local else ["--scheduler", cluster["address"],
                                              "--scheduler-timeout", "60"]  # fmt: skip
    if stop:
        flags += ["--run-timeout", f"{RUN_TIMEOUT:g}"]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    start = time.monotonic()
    proc = subprocess.Popen(_command(out, *flags), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    deadline = start + DEADLINE
    victim = None
    while time.monotonic() < deadline and proc.poll() is None:
        if _kept(out) >= k:
            pool = _workers(proc.pid if local else cluster["worker"].pid)
            if pool:
                victim = pool[int(np.random.default_rng(k).integers(len(pool)))]
                before = _kept(out)
                try:
                    victim.send_signal(signal.SIGSTOP if stop else signal.SIGKILL)
                except Exception:  # noqa: BLE001 - it finished meanwhile
                    victim = None
                break
        time.sleep(0.05)
    if victim is None:
        code, err = _wait(proc, deadline)
        if code is None:
            return {"hangs": 1}
        if code == 0:
            return {"no_fault": 1}
        return {"crashes": 1, "detail": f"{kind}: exit {code} before the fault: {err}"}
    pool = _workers(proc.pid) if local else []
    code, err = _wait(proc, deadline)
    row: dict[str, int] = {}
    if code is None:
        row["hangs"] = 1
    if not local and stop:
        victim.kill()  # its nanny starts another
    after = _kept(out)
    expect_fail = local or stop
    if code is not None:
        if expect_fail:
            expect = "no run finished in" if stop else "died"
            if code != 1 or not _one_line(err, expect) or not _gone([victim, *pool]):
                row["crashes"] = 1
                row["detail"] = f"{kind}: exit {code}, gone {_gone([victim, *pool], 0)}: {err}"
            row["lost_runs"] = max(0, before - after)
            again, err2 = _wait(subprocess.Popen(
                _command(out, *([] if local else flags[:4])), stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE, text=True, env=env), time.monotonic() + DEADLINE)
            if again is None:
                row["hangs"] = 1
            elif again != 0:
                row["crashes"] = 1
                row["detail"] = f"{kind}: the resume exited {again}: {err2}"
        elif code != 0 or "Traceback" in err:
            row["crashes"] = 1
            row["detail"] = f"{kind}: exit {code}: {err}"
    if not row.get("hangs") and not row.get("crashes"):
        if not _same(out, reference, exact_bytes=not local):
            row["silent_wrong"] = 1
        else:
            row["ok"] = 1
    return row


def _start_cluster(work: Path) -> dict:
    dask = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))
    info = work / "scheduler.json"
    common = {"cwd": work, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL,
              "env": {**os.environ, "DASK_TEMPORARY_DIRECTORY": str(work)}}  # fmt: skip
    scheduler = subprocess.Popen([dask, "scheduler", "--scheduler-file", str(info), "--port",
                                  "0", "--no-dashboard"], **common)  # fmt: skip
    end = time.monotonic() + 60
    while True:  # the scheduler creates its file before it writes it: wait for it whole
        try:
            address = json.loads(info.read_text(encoding="utf-8"))["address"]
            break
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            if scheduler.poll() is not None or time.monotonic() > end:
                raise RuntimeError(f"no dask scheduler address in {info}") from None
            time.sleep(0.1)
    worker = subprocess.Popen([dask, "worker", address, "--nworkers", "2", "--nthreads", "1",
                               "--no-dashboard"], **common)  # fmt: skip
    return {"address": address, "scheduler": scheduler, "worker": worker}


def probe(*, trials: int = 3, seed: int = 0, kinds: tuple[str, ...] = KINDS) -> list[dict]:
    """Run ``trials`` trials of each kind; one row per kind (module docstring for the columns)."""
    rng = np.random.default_rng(seed)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bfs_probe_workers_") as tmp:
        work = Path(tmp)
        reference = work / "reference"
        subprocess.run(_command(reference, "--workers", "1"), check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        cluster = _start_cluster(work) if any(k.startswith("cluster") for k in kinds) else {}
        try:
            for kind in kinds:
                row = {"kind": kind, **dict.fromkeys(COLUMNS, 0)}
                for _ in range(trials):
                    row["tried"] += 1
                    outcome = _trial(kind, int(rng.integers(1, RUNS - 1)), work, reference,
                                     cluster)  # fmt: skip
                    if "detail" in outcome:
                        print(f"probe: {outcome.pop('detail')}"[:2000], file=sys.stderr)
                    for key, value in outcome.items():
                        row[key] += value
                rows.append(row)
        finally:
            for name in ("worker", "scheduler"):
                if name in cluster:
                    cluster[name].terminate()
                    cluster[name].wait(timeout=60)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    t0 = time.perf_counter()
    rows = probe(trials=args.trials, seed=args.seed)
    print(f"{'kind':14s}" + "".join(f"{c:>14s}" for c in COLUMNS))
    for row in rows:
        print(f"{row['kind']:14s}" + "".join(f"{row[c]:>14d}" for c in COLUMNS))
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
