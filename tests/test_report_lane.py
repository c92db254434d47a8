"""The report's lane (codesign.study.report.lane): steps in a worker process of their own, their
records and timing rows back in this run's context, an error raised here, and a stopped lane
leaves no process behind."""
import os
import time

import pytest

from codesign.metric.sampling import SampleSpec
from codesign.study.report.context import ReportContext
from codesign.study.report.lane import Lane

pytestmark = pytest.mark.subprocess


def _where(ctx):
    """A step: what the lane's context is (its process, folder, sample and readings)."""
    return {"pid": os.getpid(), "out": str(ctx.out), "n_raw": ctx.spec.n_raw, "readings": dict(ctx.readings),
            "prefix": ctx.log_prefix}


def _count(ctx):
    ctx.count_solve(resumed=False, n=2)
    return 7


def _fail(ctx):
    raise ValueError("a step of the lane failed")


def _sleep(ctx):
    (ctx.out / "sleeping").write_text(str(os.getpid()))
    time.sleep(120)


def _ctx(tmp_path):
    return ReportContext(tmp_path / "out", SampleSpec(n_raw=1234, seed=3), progress=False,
                         readings={"collision_model": "paper_eq1"})


def test_steps_run_in_another_process_on_the_same_run_and_their_rows_follow_the_lane(tmp_path):
    ctx = _ctx(tmp_path)
    with ctx.timed("before"):
        pass
    lane = Lane(ctx, "two steps", [("where", _where), ("count", _count)])
    with ctx.timed("beside the lane"):
        pass
    where, seven = lane.result()
    assert where["pid"] != os.getpid() and seven == 7
    assert where["out"] == str(ctx.out) and where["n_raw"] == 1234 and where["prefix"] == "[report lane]"
    assert where["readings"] == {"collision_model": "paper_eq1"}
    names = [r["analysis"] for r in ctx.timings]
    assert names[0] == "before" and names[1].startswith("lane: two steps")
    assert names[2:4] == ["where (in the lane)", "count (in the lane)"] and names[4] == "beside the lane"
    count = ctx.timings[3]
    assert count["solves_computed"] == 2 and count["fresh_time_s"] == count["time_s"] and not count["resumed"]
    assert ctx.timings[1]["time_s"] >= count["time_s"]
    # the lane's fresh times are kept by this process alone, under the lane's row names
    assert "count (in the lane)" in (ctx.out / "timings_fresh.json").read_text()


def test_then_runs_more_steps_in_the_same_process_listed_as_a_lane_of_their_own(tmp_path):
    ctx = _ctx(tmp_path)
    lane = Lane(ctx, "first", [("where", _where)])
    (first,) = lane.result(keep=True)
    with pytest.raises(RuntimeError, match="have not been collected"):
        lane.then("second", [("count", _count)]).then("third", [("where", _where)])
    (seven,) = lane.result()
    assert seven == 7
    names = [r["analysis"] for r in ctx.timings]
    assert names[0].startswith("lane: first") and names[1] == "where (in the lane)"
    assert names[2].startswith("lane: second") and names[3] == "count (in the lane)"
    # the process is kept for then() and ended by the last result(): a later then() has no process
    lane2 = Lane(ctx, "again", [("where", _where)])
    (a,) = lane2.result(keep=True)
    (b,) = lane2.then("again, then", [("where", _where)]).result()
    assert a["pid"] == b["pid"] != os.getpid() and first["pid"] != os.getpid()
    with pytest.raises(RuntimeError, match="process has ended"):
        lane2.then("after the end", [("where", _where)])


def test_an_error_in_a_step_is_raised_by_result(tmp_path):
    ctx = _ctx(tmp_path)
    lane = Lane(ctx, "failing", [("fail", _fail)])
    with pytest.raises(ValueError, match="a step of the lane failed"):
        lane.result()


def test_a_stopped_lane_leaves_no_process(tmp_path):
    ctx = _ctx(tmp_path)
    Lane(ctx, "sleeping", [("sleep", _sleep)])
    marker = ctx.out / "sleeping"
    deadline = time.monotonic() + 60
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    pid = int(marker.read_text())
    t = time.monotonic()
    ctx.stop_backgrounds()
    assert time.monotonic() - t < 15
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_a_signal_while_waiting_for_a_lane_ends_its_process_at_once(tmp_path):
    """Ctrl-C or SIGTERM (interrupt.Interrupted) during result(): the lane's process is ended
    then, not when its solve would have ended (the shutdown waited for it; stop() saw no future)."""
    import signal

    from codesign.infra.interrupt import Interrupted

    def _raise(signum, frame):
        raise Interrupted(signum)

    for keep in (False, True):
        ctx = _ctx(tmp_path / str(keep))
        lane = Lane(ctx, "sleeping", [("sleep", _sleep)])
        marker = ctx.out / "sleeping"
        deadline = time.monotonic() + 60
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        pid = int(marker.read_text())
        old = signal.signal(signal.SIGALRM, _raise)
        try:
            signal.setitimer(signal.ITIMER_REAL, 0.5)
            t = time.monotonic()
            with pytest.raises(Interrupted):
                lane.result(keep=keep)
            ctx.stop_backgrounds()                     # what the report does next
            assert time.monotonic() - t < 15           # the step sleeps for 120 s
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
        with pytest.raises(RuntimeError, match="process has ended"):
            lane.then("after the signal", [("where", _where)])
