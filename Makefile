# phongref — the two commands of the quick start. Each does all the set-up it needs.
#   make validate   set-up, then the default validation suite -> reports/latest/index.html
#   make test       set-up, then the test suite
#   make upgrade    re-resolve to the newest allowed versions, run the suite, re-pin only if it passes
PY := .venv/bin/python

.PHONY: setup setup-test validate test upgrade bench clean

setup:
	@bash scripts/setup.sh

# the same set-up: the peers (three.js in Chromium, VTK, OpenGL's fixed function) serve both
setup-test: setup

validate: setup
	$(PY) -m phongref validate --out reports/latest

test: setup-test
	$(PY) -m pytest -q $(PYTEST_ARGS)

# the pins move only through here: newest allowed versions -> whole suite -> new pins if it passed
upgrade:
	@bash scripts/upgrade.sh

bench: setup
	$(PY) -m phongref bench --quick --out reports/bench

clean:
	rm -rf reports/latest reports/bench .pytest_cache
