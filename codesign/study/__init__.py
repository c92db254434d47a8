"""Studies over many designs: checkpointed sweeps and the paper's report."""
