"""Per-process stores of the most recently used items (built NLPs, derivatives, per-point functions,
evaluators, yardsticks): an OrderedDict with the newest last, bounded by a count."""
from __future__ import annotations

from collections import OrderedDict


def kept_newest(store: OrderedDict, key, make, limit: int):
    """store[key], or make() stored under key if absent (an error in make() stores nothing); either
    way key becomes the newest, and the oldest beyond `limit` items are dropped."""
    value = store.pop(key, None)
    if value is None:
        value = make()
    store[key] = value
    while len(store) > limit:
        store.popitem(last=False)
    return value
