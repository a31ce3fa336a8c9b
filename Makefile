# musclegui — set-up, tests and launch. Every target creates .venv on first use.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
SAMPLE ?= resources/samples/two_head

.PHONY: all venv test lint test-core test-widgets run samples bench clean

all: test

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# compat: the editable install is a path in a .pth, not an import hook that Python runs at every start
	# (a Ctrl-C in those milliseconds could only be Python's traceback; musclegui/_start.py).
	$(PY) -m pip install --quiet -e ".[test,gui,bench,batch]" --config-settings editable_mode=compat
	touch $(STAMP)

venv: $(STAMP)

# Without the xcb libraries or Xvfb the GUI tests are skipped with one line naming the packages
# (tests/conftest.py); the core and logic tests still run. CI sets MUSCLEGUI_REQUIRE_GUI=1 (.ci/run).
test: lint $(STAMP)
	$(PY) -m pytest --doctest-modules musclegui/core -q
	$(PY) -m pytest tests

# The guards: ruff's rules (pyproject.toml) and the import contracts between the layers (import-linter).
lint: $(STAMP)
	$(VENV)/bin/ruff check musclegui tests benchmarks
	$(VENV)/bin/lint-imports

test-core: $(STAMP)
	$(PY) -m pytest tests/core

test-widgets: $(STAMP)
	$(PY) -m pytest tests/widgets

# musclegui itself names missing system packages before Qt would abort (musclegui/gui_check.py).
run: $(STAMP)
	$(VENV)/bin/musclegui $(SAMPLE)

# The iliacus needs the BodyParts3D meshes: ../shared/data/bodyparts3d, or MUSCLEGUI_BODYPARTS3D=DIR.
samples: $(STAMP)
	MUSCLEGUI_BODYPARTS3D="$(MUSCLEGUI_BODYPARTS3D)" $(PY) -m musclegui.samples.generate resources/samples

bench: $(STAMP)
	$(PY) benchmarks/thesis_tables.py

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
