"""One ArmModel per configuration, shared by the test modules (building one costs ~20 ms)."""
from functools import lru_cache

from codesign.model import ArmModel


@lru_cache(maxsize=None)
def get_model(technologies="hd", wrist_delocalised=False):
    return ArmModel(technologies=technologies, wrist_delocalised=wrist_delocalised)
