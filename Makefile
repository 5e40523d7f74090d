# The two commands a newcomer needs: `make demo` (train, evaluate, report on the quickstart
# recipe) and `make test`. Both create .venv if it is missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
STAMP := $(VENV)/.installed

.PHONY: venv browser test test-slow demo clean-venv

venv: $(STAMP)

# torch first, from the CPU build on this machine's disk, so pip never pulls a CUDA build.
$(STAMP): pyproject.toml plugins/taskspace-ur/pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet torch==2.13.0
	$(PIP) install --quiet -e '.[test,distributed]'
	$(PIP) install --quiet -e plugins/taskspace-ur
	touch $(STAMP)

# Chromium for the replay's browser test (tests/test_replay.py; Playwright drives it, its own browser
# download is not used): Debian's package, installed when missing and this is root with apt-get;
# otherwise one line says why, and the browser test skips.
CHROMIUM := /usr/bin/chromium
browser:
	@if [ -x $(CHROMIUM) ]; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "make browser: installing Debian's chromium (apt-get)"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	    || echo "make browser: apt-get install chromium failed; the browser test will skip"; \
	else echo "make browser: no $(CHROMIUM) and no root apt-get to install it; the browser test will skip"; fi

test: venv browser
	$(PY) -m pytest -q

test-slow: venv
	$(PY) -m pytest -q -m slow

demo: venv
	$(VENV)/bin/taskspace train recipes/quickstart.toml --name demo
	$(VENV)/bin/taskspace eval --robot all --episodes 200
	$(VENV)/bin/taskspace report
	$(VENV)/bin/taskspace simulate cells/pick_and_place.toml --robot lrmate200id4s,crx10ia,gofa5,ur5e --program auto \
	  -o simulations/demo --force

clean-venv:
	rm -rf $(VENV)
