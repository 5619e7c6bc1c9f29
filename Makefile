# PWR time finite elements on DOLFINx. Everything runs with Debian's interpreter, the one
# that sees python3-dolfinx (a pyenv or venv python3 first on PATH does not).
PYTHON ?= /usr/bin/python3
PACKAGES := python3-dolfinx python3-pytest python3-matplotlib python3-h5py python3-meshio \
            openmpi-bin
PYTEST := $(PYTHON) -m pytest
OUT := out

.PHONY: help setup run test test-all clean

help:
	@echo "make run       set up, then run the default scene (outputs in $(OUT)/)"
	@echo "make test      set up, then run the test suite (serial and mpirun -n 2)"
	@echo "make test-all  the test suite with the slow cases"
	@echo "make setup     install the Debian packages (quiet when they are there)"

# Idempotent: asks dpkg which packages are missing and installs only those.
setup:
	@missing=$$(for p in $(PACKAGES); do \
	    dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q 'install ok installed' \
	    || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	    if [ "$$(id -u)" != 0 ]; then \
	        echo "missing Debian packages:" $$missing "- run 'make setup' as root"; exit 1; fi; \
	    echo "installing" $$missing; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	        apt-get install -y -qq $$missing >/dev/null; \
	fi

run: setup
	@mkdir -p $(OUT)
	$(PYTHON) -m app.oscillator --scene fig5-cubic --overwrite \
	    --csv $(OUT)/fig5-cubic.csv --json $(OUT)/fig5-cubic.json --plot $(OUT)/fig5-cubic.png

test: setup
	$(PYTEST) -m "not slow"

test-all: setup
	$(PYTEST)

clean:
	rm -rf $(OUT) .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
