# bubble-cell: two commands do all set-up on a fresh machine.
#   make demo   the main job against the simulated cell
#   make test   the whole test suite, lint included
# Both create .venv when missing and install requirements.txt and the packages of src/.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
INSTALLED := $(VENV)/.installed
PACKAGES := bubble_msgs_py bubble_perception bubble_dynamics bubble_mppi bubble_bringup bubble_sim bubble_experiments
SOURCES := $(foreach p,$(PACKAGES),src/$(p)/setup.py src/$(p)/setup.cfg src/$(p)/package.xml)

# Off the cell the demo and tests talk over loopback only.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: demo test check lint bench bench-all bags accuracy dynamics pivoting drawing soak clean

$(INSTALLED): requirements.txt $(SOURCES)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --disable-pip-version-check -q -r requirements.txt
	$(PY) -m pip install --disable-pip-version-check -q --no-deps \
		$(foreach p,$(PACKAGES),-e src/$(p))
	touch $@

demo: $(INSTALLED)
	$(PY) -m bubble_experiments.demo

test: $(INSTALLED)
	@# Fast DDS processes killed earlier leave segments in /dev/shm; clear the dead ones.
	-@$(VENV)/bin/fastdds shm clean >/dev/null 2>&1
	$(PY) -m pytest

# The fast subset, for every change: no DDS processes and nothing slow (-m in pytest.ini).
check: $(INSTALLED)
	$(PY) -m pytest -m "not ros and not slow"

lint: $(INSTALLED)
	$(PY) -m pytest tests/test_lint.py

# Open3D (requirements-bench.txt) only adds perception's comparison rows: without it (no
# wheel for this platform, no libusb-1.0-0) the benchmarks run and say it is missing.
BENCH_EXTRAS := $(PY) -m pip install --disable-pip-version-check -q -r requirements-bench.txt \
	|| echo 'bench: Open3D could not be installed; its comparison rows are skipped'

bench: $(INSTALLED)
	$(BENCH_EXTRAS)
	$(PY) benchmarks/conversions.py
	$(PY) benchmarks/sim_step.py
	$(PY) benchmarks/perception.py
	$(PY) benchmarks/control_step.py

# Every benchmark, one table; fails when any benchmark fails.
bench-all: $(INSTALLED)
	$(BENCH_EXTRAS)
	$(PY) benchmarks/all.py

# Pose-estimation accuracy: the sample bags plus one fresh episode per tool.
accuracy: $(INSTALLED)
	rm -rf /tmp/bubble_accuracy
	$(VENV)/bin/make_sample_bags --every-tool /tmp/bubble_accuracy
	$(VENV)/bin/perception_accuracy bags/*/ /tmp/bubble_accuracy/*/

# The dynamics models' evidence: collect 4000 transitions per task from the simulated cell,
# train every model, print their errors; `cp data/models/*.pt src/bubble_dynamics/config/checkpoints/`
# ships them.
dynamics: $(INSTALLED)
	$(PY) -m bubble_experiments.dynamics --out data

bags: $(INSTALLED)
	$(VENV)/bin/make_sample_bags bags

# The paper's pivoting experiment (appendix B.3): every method, every tool, 10 runs each.
pivoting: $(INSTALLED)
	$(PY) -m bubble_experiments.pivoting --runs 10 --out data/pivoting

# The paper's drawing experiment (appendix B.2): every method, every tool, 5 runs each.
drawing: $(INSTALLED)
	$(PY) -m bubble_experiments.drawing --runs 5 --out data/drawing

# docs/results.md: every benchmark and both experiments at the sizes above (about an hour).
# Existing runs are used instead of rerunning them with, e.g.,
#   make results RESULTS_ARGS='--pivoting data/pivoting --drawing data/drawing'
# and `benchmarks/results.py --smoke` checks the whole chain in minutes.
.PHONY: results
results: $(INSTALLED)
	$(BENCH_EXTRAS)
	$(PY) benchmarks/results.py $(RESULTS_ARGS)

# The soak: 30 minutes of closed loop with the recorder on (not part of CI).
soak: $(INSTALLED)
	$(PY) -m bubble_experiments.soak --minutes 30 --out data/soak

clean:
	rm -rf $(VENV) build install log .pytest_cache
