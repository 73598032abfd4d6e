# phongref — the two commands of the quick start. Each does all the set-up it needs.
#   make validate   set-up, then the default validation suite -> reports/latest/index.html
#   make test       set-up, then the test suite
PY := .venv/bin/python

.PHONY: setup setup-test validate test bench clean

setup:
	@bash scripts/setup.sh

# the tests also need a headless browser for the report check
setup-test:
	@PHONGREF_BROWSER=1 bash scripts/setup.sh

validate: setup
	$(PY) -m phongref validate --out reports/latest

test: setup-test
	$(PY) -m pytest -q $(PYTEST_ARGS)

bench: setup
	$(PY) -m phongref bench --quick --out reports/bench

clean:
	rm -rf reports/latest reports/bench .pytest_cache
