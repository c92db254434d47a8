"""Workspace metrics: the pose sample, smoothing, compiled per-pose programs, the evaluator,
the metric registry and the reported metric set of a design."""
