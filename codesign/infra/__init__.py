"""Infrastructure written once: atomic writes, provenance (versions, code fingerprint), cache location."""
