# rollsim: the two commands a fresh machine needs (README):
#   make demo   - install what is missing, then run the default (demo) scene end to end
#   make test   - install what is missing, then run the whole test suite
# Both are idempotent: installed pieces are detected and skipped.
SHELL := /bin/bash
.DEFAULT_GOAL := help
PYTHON ?= python3
VENV := .venv
CORES ?= 2
SCENE ?= demo
APT_PACKAGES := liggghts freefem++ libfreefem++ libfreefem++-dev g++ openmpi-bin
export FF_LOADPATH := /usr/lib/freefem++

.PHONY: help setup system-packages venv demo scene-file run test test-fast validate lint bench clean-results

help:
	@echo "make demo     install what is missing, run the '$(SCENE)' scene (results/$(SCENE)/)"
	@echo "make test     install what is missing, run the whole test suite"
	@echo "make run SCENE=<name> CORES=<n>   run any scene in config/scenes/"
	@echo "make validate SCENE=<name>        check a scene's config, run nothing"
	@echo "make lint     snakemake --lint, snakefmt --check, ruff (part of make test)"
	@echo "make bench    run time against error: the knob ladders (docs/knobs.md; LADDERS=<base>/<ladder> ...)"

setup: system-packages venv

# Debian packages: LIGGGHTS 3.8, FreeFEM (+ its plugins in libfreefem++, its headers in libfreefem++-dev
# and g++ for the compiled DPC return map freefem/plugins/dpc_return.cpp), OpenMPI.
system-packages:
	@missing=""; \
	command -v liggghts >/dev/null || missing="$$missing liggghts"; \
	command -v FreeFem++ >/dev/null || missing="$$missing freefem++"; \
	test -e /usr/lib/freefem++/MUMPS_seq.so || missing="$$missing libfreefem++"; \
	test -e /usr/include/freefem++/ff++.hpp || missing="$$missing libfreefem++-dev"; \
	command -v g++ >/dev/null || missing="$$missing g++"; \
	command -v mpirun >/dev/null || missing="$$missing openmpi-bin"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing Debian packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(APT_PACKAGES) >/dev/null; \
	  else \
	    echo "missing Debian packages:$$missing. Run as root:"; \
	    echo "  sudo apt-get update && sudo apt-get install -y $(APT_PACKAGES)"; exit 1; \
	  fi; \
	fi

venv: $(VENV)/.installed

$(VENV)/.installed: envs/requirements.txt envs/requirements.lock pyproject.toml
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -r envs/requirements.txt -c envs/requirements.lock
	$(VENV)/bin/pip install -q --no-deps -e .
	@touch $@

demo: scene-file setup
	$(MAKE) run SCENE=$(SCENE)

# An unknown SCENE is refused in one line before anything is installed or run.
scene-file:
	@test -f config/scenes/$(SCENE).yaml || { echo "unknown scene '$(SCENE)': no config/scenes/$(SCENE).yaml (scenes: $$(ls config/scenes | sed 's/\.yaml$$//' | tr '\n' ' '))" >&2; exit 1; }

run: scene-file setup
	$(VENV)/bin/snakemake --configfile config/scenes/$(SCENE).yaml --cores $(CORES) --printshellcmds

# The test files run in TEST_WORKERS parallel processes (pytest-xdist), a file per worker at a time
# (--dist loadfile: a module's shared fixture, e.g. a DEM run, is made once), in collection order
# (--no-loadscope-reorder; tests/conftest.py collects the longest files first). pytest exits 5 when
# it collects no tests: report that as a failure, never as a pass.
TEST_WORKERS ?= $(CORES)
test: setup lint
	@$(VENV)/bin/python -m pytest -ra -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests" >&2; exit 1; fi; exit $$rc

validate: scene-file venv
	$(VENV)/bin/python -m workflow_scripts.common.validation $(SCENE)

# Run time against error (docs/knobs.md): each ladder is a sweep scene overlaid on its base scene,
# <base>/<ladder>; its table, recommendation and Pareto plot are copied to docs/knobs/. Not part of
# make test (the demo ladder runs seven DEMs); the suite runs the analytical ladder as its tiny form.
LADDERS ?= analytical/knobs-analytical uniform-feed/knobs-uniform uniform-feed-dpc/knobs-uniform-dpc uniform-feed-3d/knobs-uniform-3d ci/knobs-ci demo/knobs-demo
bench: setup
	@set -e; for pair in $(LADDERS); do base=$${pair%%/*}; ladder=$${pair##*/}; \
	  echo "make bench: $$ladder (on $$base)"; \
	  $(VENV)/bin/snakemake --configfile config/scenes/$$base.yaml config/scenes/$$ladder.yaml --cores $(CORES); \
	  mkdir -p docs/knobs; \
	  cp results/$$ladder/knobs/knob_table.csv docs/knobs/$$ladder.csv; \
	  cp results/$$ladder/knobs/recommended.md docs/knobs/$$ladder.md; \
	  cp results/$$ladder/knobs/pareto.png docs/knobs/$$ladder.png; \
	done

# The workflow's own lint, the Snakemake formatter and ruff (pyflakes, import order): see pyproject.toml.
lint: venv
	$(VENV)/bin/snakemake --lint --configfile config/scenes/$(SCENE).yaml
	$(VENV)/bin/snakefmt --check Snakefile rules/
	$(VENV)/bin/ruff check workflow_scripts tests bench scripts

clean-results:
	rm -rf results/$(SCENE) .snakemake/metadata
