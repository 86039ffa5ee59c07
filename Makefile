# The README's two commands: `make plan` (the main job) and `make test`.
# Both create or reuse .venv at the repository root.
PY := .venv/bin/python
STAMP := .venv/.installed

.PHONY: venv plan test lint bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e ".[rl,marl,dev]"
	touch $(STAMP)

# Plan academic (T-RRT + GCM shooting), smooth (NEB, 10 sweeps), time-parameterise, plot.
plan: $(STAMP)
	.venv/bin/gcm plan academic --seed 0 --time-limit 60 --neb-iters 10 --out out/academic/plan.json
	.venv/bin/gcm plot out/academic/plan.json --out out/academic

# -n 2: pytest-xdist runs the suite on both cores of the CI machine (about half the time).
test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m pytest -q -n 2

lint: $(STAMP)
	$(PY) -m ruff check . && $(PY) -m ruff format --check .

clean:
	rm -rf .venv out
