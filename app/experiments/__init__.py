"""The experiment protocols as commands run them: `pushlab experiment paper` (``paper.py``) and
`pushlab experiment inject` (``inject.py``), their jobs on a backend, their figures and reports."""

# What makes a folder an experiment's. Here rather than in paper.py, so that the command line
# can check a folder without importing matplotlib.
EXPERIMENT_FILE = "results.json"
