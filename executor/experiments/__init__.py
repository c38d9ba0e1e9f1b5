"""The paper's experiments, one command each (``tumble experiment NAME --out DIR``).

``base`` (Trial, Experiment), ``registry`` (name -> module, imported lazily), ``runner`` (trials
in worker processes or on a Dask cluster, a progress bar), ``report`` (DIR/<name>.json and
DIR/report.md), ``backends`` (the in-process simulator through the ``tumble.backends`` entry
point), ``trial`` (the shared trial helper: a world, a planner, the Runner and the sim; one
goal run measured) and one module per experiment. docs/experiments.md says what each measures.
"""
