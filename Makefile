# bubble-cell: two commands do all set-up on a fresh machine.
#   make demo   the main job against the simulated cell
#   make test   the whole test suite, lint included
# Both create .venv when missing and install requirements.txt, the interface packages that
# PyPI lacks (interfaces/) and the packages of src/.
# `make test-cell-pins` does the same in .venv-cell with the cell's pins (requirements-cell.txt).

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
INSTALLED := $(VENV)/.installed
PACKAGES := bubble_msgs_py bubble_perception bubble_dynamics bubble_mppi bubble_bringup bubble_sim bubble_experiments
SOURCES := $(foreach p,$(PACKAGES),src/$(p)/setup.py src/$(p)/setup.cfg src/$(p)/package.xml)
# tf2_msgs and control_msgs are not on PyPI: built from their definitions into each virtual
# environment (interfaces/README.md) with Debian's cmake and g++, installed where missing
INTERFACES := interfaces/build.py $(wildcard interfaces/cmake/*.cmake interfaces/*/package.xml \
	interfaces/*/CMakeLists.txt interfaces/*/msg/* interfaces/*/srv/* interfaces/*/action/*)
TOOLCHAIN := command -v cmake >/dev/null && command -v g++ >/dev/null \
	|| (apt-get update -q && apt-get install -y -q cmake g++)

# Off the cell the demo and tests talk over loopback only.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: demo test test-cell-pins environments check lint bench bench-all bags docs accuracy dynamics pivoting drawing tuning soak clean

$(INSTALLED): requirements.txt $(SOURCES) $(INTERFACES)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --disable-pip-version-check -q -r requirements.txt
	$(TOOLCHAIN)
	$(PY) interfaces/build.py --venv $(VENV)
	$(PY) -m pip install --disable-pip-version-check -q --no-deps \
		$(foreach p,$(PACKAGES),-e src/$(p))
	touch $@

# The cell's pins (requirements-cell.txt: numpy 1.26, as beside apt's ROS 2) in .venv-cell,
# with every line of requirements.txt whose package requirements-cell.txt does not pin (the
# PyPI ROS wheels, the test and lint tools), so that each pin has one source.
CELL_VENV ?= .venv-cell
CELL_PY := $(CELL_VENV)/bin/python
CELL_INSTALLED := $(CELL_VENV)/.installed
PIN_NAME := function pin(l) { sub(/[^A-Za-z0-9._-].*/, "", l); l = tolower(l); \
	gsub(/[-_.]+/, "-", l); return l }

$(CELL_INSTALLED): requirements-cell.txt requirements.txt $(SOURCES) $(INTERFACES)
	test -x $(CELL_PY) || $(PYTHON) -m venv $(CELL_VENV)
	awk '$(PIN_NAME) FNR == NR { cell[pin($$0)] = 1; next } \
		pin($$0) != "" && !(pin($$0) in cell)' requirements-cell.txt requirements.txt \
		> $(CELL_VENV)/requirements-rest.txt
	$(CELL_PY) -m pip install --disable-pip-version-check -q -r requirements-cell.txt \
		-r $(CELL_VENV)/requirements-rest.txt
	$(TOOLCHAIN)
	$(CELL_PY) interfaces/build.py --venv $(CELL_VENV)
	$(CELL_PY) -m pip install --disable-pip-version-check -q --no-deps \
		$(foreach p,$(PACKAGES),-e src/$(p))
	touch $@

# With the cell's numpy 1.26: the fast subset (the ROS message conversions and bags included),
# then the simulated cell, the deformation node and the bag tools over DDS (about 3 minutes
# once .venv-cell exists, 4 from nothing). Left out: regenerating the sample bags, since
# OpenCV 4.11 warps the drawing board's camera image a few grey levels off OpenCV 5's
# (everything else in them comes out the same).
CELL_ROS_TESTS := tests/test_sim_node.py tests/test_ros_processes.py \
	tests/test_perception_nodes.py::test_the_deformation_node_drops_bad_depth_and_says_so
# Also left out, to keep CI short: the three longest tests of the fast subset, of the
# simulator's physics and of training rather than of what the cell runs (`make test` runs
# them).
CELL_SKIP := tests/test_sample_bags.py::test_one_command_regenerates_the_bags \
	tests/test_procedural_tools.py::test_every_tool_stays_in_the_grasp_under_a_press_and_most_pivot \
	tests/test_predicted_observation.py::test_at_the_drawing_grasp_every_tools_map_has_an_imprint_at_the_controllers_floor \
	tests/test_dynamics_core.py::test_the_readout_learns_tool_angles_with_the_dynamics_frozen

test-cell-pins: $(CELL_INSTALLED)
	$(CELL_PY) -c 'import numpy; assert numpy.__version__.startswith("1.26"), numpy.__version__'
	-@$(CELL_VENV)/bin/fastdds shm clean >/dev/null 2>&1
	$(CELL_PY) -m pytest -n $(TEST_JOBS) --dist loadfile -m "not ros and not slow" \
		$(foreach t,$(CELL_SKIP),--deselect $(t))
	$(CELL_PY) -m pytest -n $(TEST_JOBS) --dist loadfile -m "ros and not slow" $(CELL_ROS_TESTS)

demo: $(INSTALLED)
	$(PY) -m bubble_experiments.demo

# Both virtual environments; `make -j2 environments` installs them side by side, since each
# install is one pip process on one core.
environments: $(INSTALLED) $(CELL_INSTALLED)

# The test files split over TEST_JOBS processes (pytest-xdist), each file whole in one so
# that its fixtures are built once; each process reserves a ROS domain of its own (conftest).
TEST_JOBS ?= 2

test: $(INSTALLED)
	@# Fast DDS processes killed earlier leave segments in /dev/shm; clear the dead ones.
	-@$(VENV)/bin/fastdds shm clean >/dev/null 2>&1
	$(PY) -m pytest -n $(TEST_JOBS) --dist loadfile

# The fast subset, for every change: no DDS processes and nothing slow (-m in pytest.ini).
check: $(INSTALLED)
	$(PY) -m pytest -n $(TEST_JOBS) --dist loadfile -m "not ros and not slow"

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
	$(PY) benchmarks/arm_bridge_rate.py

# Every benchmark, one table; fails when any benchmark fails.
bench-all: $(INSTALLED)
	$(BENCH_EXTRAS)
	$(PY) benchmarks/all.py

# Pose-estimation accuracy: the sample bags plus one fresh episode per tool.
accuracy: $(INSTALLED)
	rm -rf /tmp/bubble_accuracy
	$(VENV)/bin/make_sample_bags --every-tool /tmp/bubble_accuracy
	$(VENV)/bin/perception_accuracy bags/*/ /tmp/bubble_accuracy/*/

# The dynamics models' evidence: collect 4000 transitions per task from the simulated cell and
# 3000 of 30 procedural tools, train every model, print their errors;
# `cp data/models/*.pt src/bubble_dynamics/config/checkpoints/` ships them.
# DYNAMICS_ARGS='--procedural 0' trains on the paper's tools only.
DYNAMICS_ARGS ?=
dynamics: $(INSTALLED)
	$(PY) -m bubble_experiments.dynamics --out data $(DYNAMICS_ARGS)

# docs/nodes.md: every node's parameters, from their declarations (a test checks it).
docs: $(INSTALLED)
	$(PY) docs/nodes.py

bags: $(INSTALLED)
	$(VENV)/bin/make_sample_bags bags

# The paper's pivoting experiment (appendix B.3): every method, every tool, 10 runs each,
# split over JOBS processes (the same results with any number).
JOBS ?= 2
pivoting: $(INSTALLED)
	$(PY) -m bubble_experiments.pivoting --runs 10 --jobs $(JOBS) --out data/pivoting

# The paper's drawing experiment (appendix B.2): every method, every tool, 5 runs each.
drawing: $(INSTALLED)
	$(PY) -m bubble_experiments.drawing --runs 5 --jobs $(JOBS) --out data/drawing

# Every method's sampling noise, temperature and lift-off weight swept on the tuning set,
# the same settings and runs for each (resumable: data/tuning_<task>/tuned.json).
tuning: $(INSTALLED)
	$(PY) -m bubble_experiments.tuning --task pivoting --jobs $(JOBS)
	$(PY) -m bubble_experiments.tuning --task drawing --jobs $(JOBS)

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
	rm -rf $(VENV) $(CELL_VENV) build install log .pytest_cache
