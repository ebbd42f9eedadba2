# jetgen: `make demo` and `make test` each set up everything they need first.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.jetgen-installed
OUT    ?= out/demo

.PHONY: setup venv debs demo test lint clean

setup: venv debs

venv: $(STAMP)

# Re-installs only when pyproject.toml changes; the package is editable.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -e '.[test]'
	touch $@

debs:
	@bash tools/setup-debian.sh

demo: setup
	$(PY) -m jetgen.demo $(OUT)

test: setup lint
	$(PY) -m pytest -q

lint: venv
	$(VENV)/bin/ruff check jetgen tests

clean:
	rm -rf build out .pytest_cache .ruff_cache
