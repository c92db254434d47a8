"""`codesign evaluate` answers an evaluation made before from the cache (codesign.cli.stored_evaluations):
the same JSON, without building an evaluator; anew on --recompute, on any option or content that
decides the result, and after damage."""
import json

import pytest

from codesign.cli import build_parser
from codesign.cli.options import _catalogue, _readings_of
from codesign.cli.stored_evaluations import KIND, stored_evaluation
from codesign.infra.cache import cache_root
from codesign.metric.evaluator_cache import EvaluatorCache, arm_record
from codesign.metric.sampling import SampleSpec

# The tests share ARGS' one record of the shared cache, and one damages it on purpose: one worker runs
# them in turn (two at once raced in a fresh-clone .ci/run: one read the other's damaged record)
pytestmark = pytest.mark.xdist_group("stored_evaluations")

ARGS = ("evaluate", "--tech", "gen2", "--ratio", "57", "--samples", "3000", "--seed", "4", "--json")


@pytest.fixture
def evaluations(monkeypatch):
    """A list that grows by one per evaluator an evaluate builds (or finds in its EvaluatorCache)."""
    made = []
    real = EvaluatorCache.evaluator

    def counted(self, *a, **k):
        made.append(a[1])
        return real(self, *a, **k)
    monkeypatch.setattr(EvaluatorCache, "evaluator", counted)
    return made


def _record(*args):
    a = build_parser().parse_args(list(args))
    arm = arm_record(a.arm)
    store = stored_evaluation(a, arm, _catalogue(a), _readings_of(a), SampleSpec(n_raw=a.samples, seed=a.seed))
    return cache_root() / KIND / f"{store.key}.json"


def _region(m_H):
    """A catalogue file of one body region (the default region, with the effective mass m_H, kg)."""
    return f"[regions.hands_and_fingers]\nk = 75e3\nm_H = {m_H}\nF_quasi_static = 140.0\nF_transient = 280.0\n"


def test_a_stored_evaluation_is_the_same_json_without_an_evaluator(run_cli, evaluations):
    rc, fresh, _ = run_cli(*ARGS, "--recompute")
    assert rc == 0 and evaluations                     # evaluated: the design's and the reference's
    assert _record(*ARGS).exists()
    evaluations.clear()
    rc, again, _ = run_cli(*ARGS)
    assert rc == 0 and again == fresh and evaluations == []
    rc, text, _ = run_cli(*ARGS[:-1])                  # the text form is another key (--json is not)
    assert rc == 0 and evaluations == [] and "M_gm" in text


def test_what_decides_the_result_is_in_the_key(run_cli, evaluations, tmp_path):
    run_cli(*ARGS)
    base = _record(*ARGS)
    assert base.exists()
    cat = tmp_path / "cat.toml"
    cat.write_text(_region(0.6))
    for extra in (("--ratio", "58"), ("--seed", "5"), ("--region", "chest"), ("--set", "mechanical_efficiency=0.8"),
                  ("--no-baseline",), ("--catalogue", str(cat))):
        args = [*ARGS, *extra]
        if extra[0] == "--ratio":
            args = [*ARGS[:4], "58", *ARGS[5:]]
        assert _record(*args) != base, extra
    key_one = _record(*ARGS, "--catalogue", str(cat))
    cat.write_text(_region(0.7))                       # the same file, other content
    assert _record(*ARGS, "--catalogue", str(cat)) != key_one


def test_a_damaged_record_is_quarantined_and_the_evaluation_made_anew(run_cli, evaluations):
    rc, fresh, _ = run_cli(*ARGS, "--recompute")
    path = _record(*ARGS)
    rec = json.loads(path.read_text())
    rec["value"]["M_gm_kg"] *= 1.5                     # valid JSON, a plausible mass, wrong
    path.write_text(json.dumps(rec))
    evaluations.clear()
    rc, again, err = run_cli(*ARGS)
    assert rc == 0 and json.loads(again) == json.loads(fresh) and evaluations
    assert f"cache entry {path}" in err and "recomputing" in err
    assert (path.parent / "corrupt" / path.name).exists()
    evaluations.clear()
    rc, third, err = run_cli(*ARGS)                    # stored again, whole
    assert rc == 0 and third == fresh and evaluations == [] and "warning" not in err


def test_a_stored_small_sample_still_warns(run_cli, evaluations, monkeypatch):
    from codesign.metric import sampling
    small = (*ARGS[:6], "200", *ARGS[7:])
    run_cli(*small)
    evaluations.clear()
    monkeypatch.setattr(sampling, "_warned", set())    # the warning is once per process: a new command's
    rc, _, err = run_cli(*small)
    assert rc == 0 and evaluations == [] and "poses kept of 200 sampled" in err
