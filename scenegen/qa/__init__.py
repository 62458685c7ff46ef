"""The dataset QA report: integrity checks (checks.py), figures (plots.py, the only module
that imports matplotlib) and the page (report.py): `scenegen qa OUT`; label_math.py
recomputes labels (the allocentric rotation, the view labels) the checks compare with."""
