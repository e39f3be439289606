# Bionic Dog: `make demo` runs the dog, `make test` runs all tests; both create .venv when needed.
PY := .venv/bin/python
export MUJOCO_GL ?= osmesa
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: venv demo test soak fuzz bench mutation clean

venv:
	@bash tools/setup_venv.sh

# The dog patrols a 4 m square (100 laps, about 80 min) under velocity commands; Ctrl-C stops it.
demo: venv
	bash ros_ws/run_dog.sh --patrol 100

# Line coverage of the six packages (pytest-cov), printed after the tests.
COV := --cov=dog_common --cov=sim_bridge --cov=joint_executor --cov=dqn_decision --cov=dog_tools --cov=dog_learning --cov-report=term

# Two test processes (pytest-xdist): the wall-clock tests (realtime stacks, kills, `ros2` calls) one after another in
# one, beside the others, each test file as a unit (tests/conftest.py).
test: venv
	$(PY) -m pytest -q -n 2 --dist loadgroup $(COV) tests

# The long versions of the realtime process tests (20 SIGKILLs per mode, 30 + 30 stops, 50 ros2 calls, all six start
# orders walking and in train mode, 10 episodes across network namespaces, a 60 s recording, 1,000 malformed messages per
# subscribed topic while the dog walks, lockstep and realtime) and the shipped policy retrained bit for bit; about
# 20 minutes here.
soak: venv
	DOG_SOAK=1 $(PY) -m pytest -q tests/test_realtime_stack.py tests/test_netns.py tests/test_record_soak.py \
		tests/test_hostile_messages.py \
		tests/test_train.py::test_the_tuned_run_reproduces_the_shipped_policy_bit_for_bit

# The property tests (hypothesis) with 10,000 generated cases each instead of make test's 50.
fuzz: venv
	DOG_HYPOTHESIS_PROFILE=fuzz $(PY) -m pytest -q -m fuzz tests

bench: venv
	$(PY) bench/run_all.py

# Mutation testing of the pure modules (mutmut, pinned in requirements-mutation.txt); not part of `make test`.
# PKG=<pkg> runs one package (tools/mutation/<pkg>.cfg), every package in turn without it; a run resumes the last one
# in build/mutation/<pkg> and tests its survivors again, FRESH=1 starts over.
mutation: venv
	PKG="$(PKG)" FRESH="$(FRESH)" bash tools/mutation/run.sh

clean:
	rm -rf .venv ros_ws/build ros_ws/install ros_ws/log build
