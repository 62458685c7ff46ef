"""The dataset QA report: integrity checks (checks.py), figures (plots.py, the only module
that imports matplotlib) and the page (report.py): `scenegen qa OUT`."""
