"""A whole report in a worker process beside this one's (codesign.study.report.beside, the
--fidelity preset run): its result comes back, its error is raised here, and a stop ends it and
the processes it started; `codesign report --fidelity` starts it before the default report and
stops it when the default one fails."""
import os
import time

import pytest

from codesign.infra import interrupt
from codesign.study.report.beside import ReportBeside

pytestmark = pytest.mark.subprocess


def _where(out_dir, run):
    return {"pid": os.getpid(), "out": out_dir, "run": run}


def _fails(out_dir, run):
    raise ValueError(f"the report into {out_dir} failed")


def _sleep_with_a_worker(out_dir, run):
    """Like a report: a worker process of its own, stopped on Interrupted (SIGTERM) before it ends."""
    import concurrent.futures as cf
    import multiprocessing
    with interrupt.handling():
        ex = cf.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
        try:
            child = ex.submit(os.getpid).result()
            with open(os.path.join(out_dir, "pids.tmp"), "w") as fh:
                fh.write(f"{os.getpid()} {child}")
            os.replace(os.path.join(out_dir, "pids.tmp"), os.path.join(out_dir, "pids"))
            ex.submit(time.sleep, 300)
            time.sleep(300)
        finally:
            for p in list(ex._processes.values()):
                p.terminate()
            ex.shutdown(wait=True)


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_the_report_runs_in_another_process_and_its_error_comes_back(tmp_path):
    rec = ReportBeside(tmp_path / "out", {"readings": "paper"}, target=_where).result()
    assert rec["pid"] != os.getpid() and rec["out"] == str(tmp_path / "out") and rec["run"] == {"readings": "paper"}
    with pytest.raises(ValueError, match="failed"):
        ReportBeside(tmp_path / "x", None, target=_fails).result()


def test_a_stop_ends_the_worker_and_the_processes_it_started(tmp_path):
    b = ReportBeside(tmp_path, None, target=_sleep_with_a_worker)
    marker = tmp_path / "pids"
    deadline = time.monotonic() + 60
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    worker, child = (int(x) for x in marker.read_text().split())
    assert _alive(worker) and _alive(child)
    t = time.monotonic()
    b.stop()
    while (_alive(worker) or _alive(child)) and time.monotonic() - t < 30:
        time.sleep(0.1)
    assert not _alive(worker) and not _alive(child)
    assert time.monotonic() - t < 30


class _FakeBeside:
    started = []

    def __init__(self, out_dir, run, target=None):
        self.out_dir, self.run, self.stopped = str(out_dir), run, False
        _FakeBeside.started.append(self)

    def result(self):
        return {"preset": True}

    def stop(self):
        self.stopped = True


def test_cli_fidelity_starts_the_preset_report_first_and_stops_it_on_an_error(monkeypatch, tmp_path, run_cli):
    import codesign.study.report as report_pkg
    import codesign.study.report.beside as beside
    import codesign.study.report.fidelity as fidelity
    from codesign.records.readings_file import base_overrides
    order, pages = [], []
    monkeypatch.setattr(beside, "ReportBeside", _FakeBeside)
    monkeypatch.setattr(fidelity, "write_fidelity", lambda path, d, p, r, cmd, also: pages.append((path, d, p)))

    def default_report(out, run):
        order.append(("default", len(_FakeBeside.started)))
        return {"default": True}
    monkeypatch.setattr(report_pkg, "build_report", default_report)
    _FakeBeside.started.clear()
    out = tmp_path / "rep"
    rc, _, _ = run_cli("report", "--out", out, "--samples", "3000", "--quiet", "--fidelity", tmp_path / "f.md")
    assert rc == 0 and order == [("default", 1)]          # the preset's report was running before the default one
    (b,) = _FakeBeside.started
    assert b.out_dir == str(out / "preset_paper") and b.run.readings == base_overrides("paper")
    assert b.run.progress is False and b.run.sample.n_raw == 3000 and not b.stopped
    assert pages == [(str(tmp_path / "f.md"), {"default": True}, {"preset": True})]

    def failing(out, run):
        raise RuntimeError("the default report failed")
    monkeypatch.setattr(report_pkg, "build_report", failing)
    _FakeBeside.started.clear()
    rc, _, err = run_cli("report", "--out", tmp_path / "rep2", "--quiet", "--fidelity", tmp_path / "g.md")
    assert rc != 0 and "default report failed" in err
    assert _FakeBeside.started[0].stopped and not (tmp_path / "g.md").exists()
