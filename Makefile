# PWR time finite elements on DOLFINx. Everything runs with Debian's interpreter, the one
# that sees python3-dolfinx (a pyenv or venv python3 first on PATH does not).
PYTHON ?= /usr/bin/python3
# python3-gmsh: reads Gmsh .msh files (--mesh), as DOLFINx's gmshio does.
# libopenblas0-pthread: Debian's default BLAS is the reference one; OpenBLAS makes the
# factorization of a whole-domain solve 2-3x faster (bench/parallel.py measures both). Not
# the serial variant: SuperLU_dist calls BLAS from OpenMP threads, which it does not survive.
PACKAGES := python3-dolfinx python3-pytest python3-matplotlib python3-h5py python3-meshio python3-gmsh \
            openmpi-bin libopenblas0-pthread
PYTEST := $(PYTHON) -m pytest
OUT := out
# The other supported Debian release, tested in a chroot: 12 (bookworm) <-> 13 (trixie).
CODENAME := $(shell . /etc/os-release 2>/dev/null && echo $$VERSION_CODENAME)
OTHER := $(if $(filter trixie,$(CODENAME)),bookworm,trixie)

.PHONY: help packages setup run test test-all test-other test-debian12 test-debian13 bench bench-quick \
        test-simd test-jitter \
        bench-adaptive \
        figures mutate clean docs
.PHONY: bench-tensor bench-scaling bench-time-parallel bench-first-element

help:
	@echo "make run            set up, then run the default scene (outputs in $(OUT)/)"
	@echo "make test           set up, then run the test suite (serial and mpirun -n 2)"
	@echo "make test-all       the test suite with the slow cases"
	@echo "make test-other     the test suite in a chroot of the other Debian release ($(OTHER))"
	@echo "make test-simd      the tests against other implementations with numpy's AVX-512 (or AVX2) off"
	@echo "make test-jitter    the same tests with numpy's sin, exp, log, ... an ulp off (tools/ulp_jitter)"
	@echo "make bench          all benchmarks into bench/results/ (about three hours on 2 cores)"
	@echo "make bench-quick    the benchmarks at reduced sizes (a few minutes)"
	@echo "make bench-adaptive adaptive against uniform slabs (bench/results/adaptive*)"
	@echo "make bench-tensor   work-precision and goals of the tensor path (docs/benchmarks-tensor.md)"
	@echo "make bench-scaling  the largest problems within SCALING_GB (6) and SCALING_MINUTES (3)"
	@echo "make bench-time-parallel  ParaDiag windows: iterations, costs, 1-2 ranks, cost model"
	@echo "make bench-first-element  the first element diagonalized against coupled, 1D-3D"
	@echo "make figures        the paper's figures into docs/figures/"
	@echo "make mutate         break the code on purpose, one mutation at a time (docs/mutations.md)"
	@echo "make setup          install the Debian packages (quiet when they are there)"
	@echo "make docs           the measured tables of docs/ from bench/results/*.csv"

# The Debian packages, one line (tools/debian-chroot.sh builds its chroot with them).
packages:
	@echo $(PACKAGES)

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
	$(PYTHON) -m app.wave --scene ex5 --overwrite --xdmf $(OUT)/ex5.xdmf \
	    --final-csv $(OUT)/ex5-final.csv --json $(OUT)/ex5.json --plot $(OUT)/ex5.png

test: setup
	$(PYTEST) -m "not slow"

test-all: setup
	$(PYTEST)

# Issue 28: the tests that compare numpy with another implementation (libm, UFL, FFCx's
# kernels, LAPACK, MUMPS) or hold tolerances near round-off, run with numpy on its other SIMD
# path (test-simd: NPY_DISABLE_CPU_FEATURES from tools/simd_features.py, the AVX-512 features
# this machine has, else the AVX2 ones, else none) or with its functions an ulp off
# (test-jitter). docs/development.md, "Tests on any CPU". Under a minute each.
CPU_TESTS := tests/test_expressions.py tests/test_api.py tests/test_exact.py tests/test_tensor.py \
             tests/test_variants.py::test_oscillator_penalty_and_stabilization_options \
             tests/test_bench_tensor.py::test_sine_coefficients_of_a_mode_and_the_pulse_at_rest \
             tests/test_cpu_tools.py
test-simd: setup
	@off="$$($(PYTHON) tools/simd_features.py)"; \
	echo "test-simd: NPY_DISABLE_CPU_FEATURES=\"$$off\""; \
	NPY_DISABLE_CPU_FEATURES="$$off" $(PYTHON) tools/simd_features.py --check && \
	NPY_DISABLE_CPU_FEATURES="$$off" $(PYTEST) -q -m "not slow" $(CPU_TESTS)

test-jitter: setup
	PYTHONPATH=$(CURDIR)/tools/ulp_jitter PWR_ULP_JITTER_VERBOSE=1 $(PYTEST) -q -m "not slow" $(CPU_TESTS)

test-other:
	tools/debian-chroot.sh $(OTHER) make test

test-debian12:
	tools/debian-chroot.sh bookworm make test

test-debian13:
	tools/debian-chroot.sh trixie make test

bench: setup
	PWR_BENCH_QUICK=0 $(PYTHON) -m bench

bench-quick: setup
	PWR_BENCH_QUICK=1 $(PYTHON) -m bench

# adaptive against uniform slabs alone (bench/adaptive.py, docs/adaptive-slabs.md), the
# remesh rule's margin (bench/adaptive_margin.py, a few minutes) and the rectangle's cells
# (bench/adaptive_cells.py, a few minutes)
bench-adaptive: setup
	$(PYTHON) -m bench adaptive adaptive_margin adaptive_cells
# issue 19: both are in `make bench` too (at 6 GB / 3 minutes); rerun the scaling with other
# caps as `make bench-scaling SCALING_GB=24 SCALING_MINUTES=10` (rows labelled with the caps)
SCALING_GB ?= 6
SCALING_MINUTES ?= 3
bench-tensor: setup
	PWR_BENCH_QUICK=0 $(PYTHON) -m bench tensor_precision

# issue 27: ParaDiag windows and ranks in time (bench/time_parallel.py, docs/time-parallel.md)
bench-time-parallel: setup
	PWR_BENCH_QUICK=0 $(PYTHON) -m bench time_parallel

bench-first-element: setup
	PWR_BENCH_QUICK=0 $(PYTHON) -m bench first_element

bench-scaling: setup
	$(PYTHON) -m bench.scaling --memory-gb $(SCALING_GB) --minutes $(SCALING_MINUTES)

figures: setup
	$(PYTHON) -m app.figures

# The measured tables of docs/ (bench/docs_spec.py names the pages), written from the committed CSVs.
docs:
	$(PYTHON) -m bench.docs_spec
	$(PYTHON) tools/option_table.py

mutate: setup
	$(PYTHON) tools/mutate.py

clean:
	rm -rf $(OUT) .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
