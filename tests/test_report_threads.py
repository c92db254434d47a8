"""The report's worker processes run one OpenMP and one OpenBLAS thread each (six processes share
two cores; a second BLAS thread only spins), unless the user set OPENBLAS_NUM_THREADS."""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os

import pytest

from codesign.study.report.parallel import one_thread_per_worker


def _child_env():
    return os.environ.get("OMP_NUM_THREADS"), os.environ.get("OPENBLAS_NUM_THREADS")


@pytest.mark.subprocess
@pytest.mark.parametrize("user", [None, "2"])
def test_workers_get_one_thread_each_and_the_environment_is_restored(user, monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    if user is None:
        monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    else:
        monkeypatch.setenv("OPENBLAS_NUM_THREADS", user)
    with one_thread_per_worker():
        # a spawned worker, as the sweeps and lanes start theirs, reads the variables at its start
        with cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as ex:
            omp, blas = ex.submit(_child_env).result(timeout=120)
    assert omp == "1"
    assert blas == ("1" if user is None else user)
    assert "OMP_NUM_THREADS" not in os.environ
    assert os.environ.get("OPENBLAS_NUM_THREADS") == user


def test_inactive_leaves_the_environment_alone(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    with one_thread_per_worker(active=False):
        assert "OMP_NUM_THREADS" not in os.environ and "OPENBLAS_NUM_THREADS" not in os.environ
