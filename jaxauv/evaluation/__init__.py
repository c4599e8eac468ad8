"""Playing and scoring policies: rollouts, the paper's metrics, learning curves and their figures.

Pure of run directories: :mod:`jaxauv.training` records runs with these, :mod:`jaxauv.study`
reports them.
"""
