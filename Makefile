# firebot: the two commands a new user types are `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
GL_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri
# The mission report is checked in a real browser (tests/mission/test_report_browser.py).
BROWSER_PACKAGES := chromium

# The suite runs one pytest worker per core, each test file on one worker (its module fixtures
# built once); `make test PYTEST_ARGS=...` overrides, e.g. PYTEST_ARGS="-p no:xdist tests/fusion".
PYTEST_ARGS ?= -n auto --dist loadfile --durations=15

.PHONY: demo test gl venv clean bench

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip >/dev/null

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/pip install -e . 
	touch $@

$(VENV)/.installed-dev: $(VENV)/.installed
	$(BIN)/pip install -e '.[dev]'
	touch $@

venv: $(VENV)/.installed

# Offscreen rendering needs Mesa's EGL; physics alone does not. Install when root, else say how.
gl:
	@missing=""; for p in $(GL_PACKAGES) $(BROWSER_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  else \
	    echo "Rendering needs:$$missing -- run: sudo apt-get install -y$$missing"; \
	  fi; \
	fi

demo: $(VENV)/.installed gl
	$(BIN)/firebot demo --out runs/demo

test: $(VENV)/.installed-dev gl
	$(BIN)/ruff check src tests benchmarks
	@# pytest exit 5 = nothing collected: neither a pass nor a test failure, so name it and fail.
	@$(BIN)/python -m pytest $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests (exit 5) -- check the selection" >&2; exit 1; fi; \
	exit $$rc

bench: $(VENV)/.installed-dev
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) runs build src/*.egg-info
