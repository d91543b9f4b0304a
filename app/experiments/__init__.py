"""The experiment protocols as commands run them: `pushlab experiment paper` (``paper.py``) and
`pushlab experiment inject` (``inject.py``), their jobs on a backend, their figures and reports."""
