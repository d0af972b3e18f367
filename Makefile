# tomatodem: everything a bare Debian 12 machine (as root) needs, then tests or a calibration.
# `make setup` is idempotent: each step is skipped when its result is already there.

SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Debian's python3.11 runs the YADE scripts (the venv's interpreter cannot import yade);
# valgrind: the cache simulation of benchmarks/bench_memory.py.
APT_PACKAGES := liggghts libliggghts-dev libopenmpi-dev openmpi-bin yade python3.11 python3-vtk9 g++ make valgrind
LAUNCHER := build/liggghts-tomatodem
JOBS ?= $(shell nproc)
# The whole measured test (Fig. 9's two peaks) on ensembles of 2 packings, starting from the
# single-number calibration's optimum (already re-centred, so no step 0), screening the bond
# radius and the three that set the travel to failure (x22 contact modulus on log10, x23, x24)
# in 8 points (resolution IV); 2 factors go on; validated on 10 held-out packings of a 25 mm
# segment (docs/campaign.md; the second campaign of docs/journal.md, issue 19).
CALIBRATE_ARGS := --case paper-enhanced-calibrated --no-recentre --targets fig9 --solver liggghts --fidelity quick \
	--factors x21,x22,x23,x24 --screen-runs 8 --packings 2 --max-factors 2 --ascent-points 4 \
	--validation-packings 10 --validation-length 0.025

.PHONY: setup apt venv launcher test calibrate bench decks clean

setup: apt venv launcher

apt:
	@missing=$$(for p in $(APT_PACKAGES); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q '^install ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:" $$missing; \
	  if [ "$$(id -u)" != 0 ]; then echo "error: need root to install $$missing (or install them yourself)" >&2; exit 1; fi; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing >/dev/null; \
	fi

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $@

launcher: apt
	$(MAKE) -s -C liggghts-fix

test: setup
	$(PY) -m pytest -q -n 2 --dist loadfile tests

calibrate: setup
	$(VENV)/bin/tomatodem calibrate $(CALIBRATE_ARGS) --jobs $(JOBS)

bench: setup
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

# The built-in paper cases' LIGGGHTS decks at their preset, written afresh (tests/test_decks.py
# checks that the committed ones are what the tool writes, byte for byte).
DECK_CASES := paper-enhanced paper-traditional
decks: setup
	@for c in $(DECK_CASES); do rm -rf decks/liggghts/$$c; \
	  $(VENV)/bin/tomatodem deck --solver liggghts --case $$c --out decks/liggghts/$$c --store decks/.store >/dev/null || exit 1; done
	rm -rf decks/.store

clean:
	rm -rf build
