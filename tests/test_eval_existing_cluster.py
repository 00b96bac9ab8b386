"""arcnav eval on clusters it did not start: the README's SLURM set-up (dask-jobqueue) run as written, with
``sbatch``/``scancel`` stand-ins that run each batch job's script on this machine, and a scheduler and a worker
started from the command line with a scheduler file, the worker joining after the sweep began. Both must give
the rows of the same tasks run one by one in this process."""
from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from eval_fixtures import cli, write_tiny_map

from arcnav.eval.spec import expand, load_spec
from arcnav.eval.table import outcome, read_rows
from arcnav.eval.task import TaskCache, run_task

ROOT = Path(__file__).resolve().parents[1]

SBATCH = """#!/usr/bin/env bash
# sbatch stand-in: keep the job script (dask-jobqueue deletes it), run it in its own session, print the job id
set -e
d="{jobs}"
j=$(mktemp "$d/job-XXXXXX")   # unique: dask-jobqueue submits several jobs at once
cp "$1" "$j.sh"
setsid bash "$j.sh" > "$j.log" 2>&1 < /dev/null &
echo $! > "$j.pid"
echo "Submitted batch job $!"
"""
SCANCEL = """#!/usr/bin/env bash
# scancel stand-in: end the job's session
for id in "$@"; do echo "$id" >> "{jobs}/cancelled"; kill -TERM -- "-$id" 2>/dev/null || true; done
"""


def _spec(d: Path, seeds: str) -> tuple[Path, dict[str, dict]]:
    write_tiny_map(d)
    spec = d / "sweep.yaml"
    spec.write_text(f"kind: run\nmaps: [tiny.yaml]\nseeds: {seeds}\nturn_scale: [1.3]\n")
    tasks = expand(load_spec(spec))
    cache = TaskCache()
    return spec, {t.key: outcome(run_task(t, cache).row) for t in tasks}


def _readme_slurm_snippet() -> str:
    text = (ROOT / "docs" / "sweeps.md").read_text()
    m = re.search(r"```python\n(# slurm_cluster\.py.*?)```", text, re.S)
    assert m, "docs/sweeps.md's SLURM snippet (```python # slurm_cluster.py ...```) is missing"
    return m.group(1)


def _kill_jobs(jobs: Path) -> None:
    for f in jobs.glob("*.pid"):
        with contextlib.suppress(ProcessLookupError, ValueError, PermissionError):
            os.killpg(int(f.read_text()), signal.SIGKILL)


def test_the_readme_slurm_setup_runs_a_sweep(tmp_path, capsys):
    import dask_jobqueue  # noqa: F401  (the test extra installs it: a missing one fails here, never skips)
    spec, expected = _spec(tmp_path, "0-3")
    jobs = tmp_path / "jobs"
    jobs.mkdir()
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for name, body in (("sbatch", SBATCH.format(jobs=jobs)), ("scancel", SCANCEL.format(jobs=jobs))):
        (bin_dir / name).write_text(body)
        (bin_dir / name).chmod(0o755)
    snippet = _readme_slurm_snippet()
    # as written, except: any free port (not 8786), this environment's activate script, 2 jobs here
    for old, new in (('{"port": 8786}', '{"port": 0, "host": "127.0.0.1"}'),
                     ("/shared/arcnav/.venv/bin/activate", f"{sys.prefix}/bin/activate"),
                     ("scale(jobs=200)", "scale(jobs=2)")):
        assert old in snippet, f"the README's SLURM snippet no longer has {old}"
        snippet = snippet.replace(old, new)
    script = tmp_path / "slurm_cluster.py"
    script.write_text(snippet)
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=tmp_path)
    try:
        assert proc.stdout is not None
        addr = proc.stdout.readline().strip()
        assert addr.startswith("tcp://"), (addr, proc.stderr.read() if proc.poll() is not None else "")
        code, out, err = cli(["eval", spec, "--scheduler", addr, "--no-figures", "--no-logs"], capsys)
        assert code == 0, err
        rows = read_rows(tmp_path / "sweep.parquet")
        assert {r["key"]: outcome(r) for r in rows} == expected
        scripts = sorted(jobs.glob("job-*.sh"))
        assert scripts, "no batch job was submitted"
        job = scripts[0].read_text()
        assert "#SBATCH" in job and f"source {sys.prefix}/bin/activate" in job and "--nthreads 1" in job
        proc.send_signal(signal.SIGINT)   # as the README says: Ctrl-C on the script cancels the jobs
        proc.wait(timeout=30)
        cancelled = (jobs / "cancelled").read_text().split() if (jobs / "cancelled").exists() else []
        assert sorted(cancelled) == sorted(p.read_text().strip() for p in jobs.glob("job-*.pid"))
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
        _kill_jobs(jobs)


def test_a_scheduler_file_cluster_whose_worker_joins_after_the_sweep_began(tmp_path, capsys):
    spec, expected = _spec(tmp_path, "0-2")
    sched_file = tmp_path / "sched.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--scheduler-file",
                               str(sched_file), "--host", "127.0.0.1", "--port", "0", "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        for _ in range(300):
            if sched_file.exists() and sched_file.stat().st_size > 0:
                break
            time.sleep(0.1)
        else:
            pytest.fail("the scheduler did not write its scheduler file")

        def late_worker() -> None:
            time.sleep(2.0)
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file",
                                           str(sched_file), "--nthreads", "1", "--no-dashboard"],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))

        threading.Thread(target=late_worker, daemon=True).start()
        code, out, err = cli(["eval", spec, "--scheduler-file", sched_file, "--no-figures", "--no-logs"], capsys)
        assert code == 0, err
        assert "0 workers now" in err or "0 workers now" in out
        rows = read_rows(tmp_path / "sweep.parquet")
        assert {r["key"]: outcome(r) for r in rows} == expected
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
