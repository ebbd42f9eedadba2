# jetgen: `make demo` and `make test` each set up everything they need first.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.jetgen-installed
OUT    ?= out/demo

.PHONY: setup venv debs demo test lint clean generate check-generated sil sil-all bench count \
	firmware pil mutate long fuzz property campaigns figures

setup: venv debs

venv: $(STAMP)

# Re-installs only when pyproject.toml changes; the package is editable.  --no-compile: the
# modules a run imports are compiled as it imports them (12 of the 39 s the set-up took).
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check --no-compile -e '.[test]'
	touch $@

debs:
	@bash tools/setup-debian.sh

demo: setup
	$(PY) -m jetgen.demo $(OUT)

# (tests/test_codegen.py regenerates the whole tree and compares it with generated/, as
# make check-generated does, in parallel with the other tests.)
test: setup lint
	$(PY) -m pytest -q -n auto --dist loadfile

# The committed C, regenerated from the current code.
generate: venv
	$(VENV)/bin/jetgen generate --all

# Regenerate into a temporary directory; any difference from generated/ fails.
check-generated: venv
	@tmp=$$(mktemp -d) && $(VENV)/bin/jetgen generate --all --root $$tmp > /dev/null && \
	for d in $$(cd $$tmp/generated && ls); do \
	  diff -r generated/$$d $$tmp/generated/$$d > /dev/null || { echo "generated/$$d differs from a fresh generation: run make generate"; \
	    diff -r generated/$$d $$tmp/generated/$$d | head -20; rm -rf $$tmp; exit 1; }; \
	done; \
	extra=$$(cd generated && ls -d */ 2>/dev/null | tr -d / | while read d; do [ -d $$tmp/generated/$$d ] || echo $$d; done); \
	rm -rf $$tmp; \
	[ -z "$$extra" ] || { echo "generated/ holds systems no longer generated: $$extra"; exit 1; }; \
	echo "generated/ is up to date"

# make sil SYSTEM=unicycle CONTROLLER=jsc VARIANT=float SCENARIO=table4.9
SYSTEM ?= unicycle
CONTROLLER ?= jsc
VARIANT ?= double
SCENARIO ?= table4.1
sil: setup
	$(VENV)/bin/jetgen sil $(SYSTEM) --controller $(CONTROLLER) --variant $(VARIANT) --scenario $(SCENARIO)

sil-all: setup
	$(VENV)/bin/jetgen sil --all

# x86 ns per step against CasADi's codegen, exact Cortex-M0 counts on every scenario, the
# robot's NMPC (CasADi + IPOPT), SIL speed and code generation time, side by side in one run
# (about 10 min on 2 cores): build/bench/report.md and report.json.
bench: setup
	$(PY) -m jetgen.bench

# The robot's Cortex-M0 firmware (fixed-point jsc) and its lockstep run under QEMU.
firmware: setup
	$(VENV)/bin/jetgen firmware

pil: setup
	$(VENV)/bin/jetgen pil

# make count SYSTEM=unicycle CONTROLLER=jsc VARIANT=float: exact instructions on the Cortex-M0
count: setup
	$(VENV)/bin/jetgen count $(SYSTEM) --controller $(CONTROLLER) --variant $(VARIANT)

# A curated mutation run over the code that decides results (about 40 min on 2 cores; not
# part of make test): every surviving mutant is listed in out/mutate/.
mutate: setup
	$(PY) tools/mutate.py

# Long closed loops (about 4 min): SpiderCrane's 10-minute fixed-point circle, in lockstep
# and as two closed loops, an hour on a circle for the robot's jsc and the example car in
# fixed point and float, and the car's hour on the emulated Cortex-M0 in lockstep (jetgen
# pil); figures in out/long/report.md.
long: setup
	$(PY) tools/long.py

# libFuzzer with ASan and UBSan over every generated controller, 10^6 executions each
# (about 15 min on one core); figures in out/fuzz/report.md.  make test runs a short pass.
fuzz: setup
	$(PY) -m jetgen.fuzz

# The thesis's robustness studies through jetgen sweep (Fig. 3.8, the robot under delta and
# noise, the crane over m2, dchi2(0) and friction): out/campaigns/*.csv, *.png, summary.md.
campaigns: setup
	$(PY) -m jetgen.campaigns out/campaigns

# The thesis's figures from the project's own runs, and their gallery: docs/figures/*.png and
# docs/README.md, and docs/REPRODUCTION.md, every claim of chapters 3-5 measured (about two minutes
# on 2 cores).
figures: setup
	$(PY) -m jetgen.figures docs

# The emitters' property tests (tests/test_emitters.py) with 2000 random graphs each instead of
# make test's 60, from a fresh seed (about 10 min on 2 cores).
property: setup
	JETGEN_PROPERTY_EXAMPLES=2000 $(PY) -m pytest -q -n 2 -p no:cacheprovider tests/test_emitters.py

# The generated C under gcc and clang (-Wpedantic -Wshadow -Wcast-qual -Werror ...), gcc
# -fanalyzer, the Cortex-M0 stack bound and cppcheck's MISRA addon against docs/MISRA.md, for
# every controller (about 12 min on 2 cores).  make test runs all but MISRA on every controller
# and MISRA on one of each kind (tests/test_check_c.py).  After changing what is generated:
# make check-c RECORD=1 rewrites the record's counts (the reasons are kept).
check-c: setup
	$(PY) -m jetgen.checkc $(if $(RECORD),--write-record)

lint: venv
	$(VENV)/bin/ruff check jetgen tests examples tools

clean:
	rm -rf build out .pytest_cache .ruff_cache
