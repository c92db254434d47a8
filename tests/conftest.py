import os
import tempfile

import pytest

# Compiled artefacts of the test session go to a private cache.
os.environ.setdefault("CODESIGN_CACHE", tempfile.mkdtemp(prefix="codesign-cache-"))


@pytest.fixture(scope="session")
def small_sample():
    from codesign.model import ArmModel
    from codesign.metric.sampling import SampleSpec, draw
    return draw(ArmModel(), SampleSpec(n_raw=3000, seed=1))
