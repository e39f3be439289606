# Bionic Dog: `make demo` runs the dog, `make test` runs all tests; both create .venv when needed.
PY := .venv/bin/python
export MUJOCO_GL ?= osmesa
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: venv demo test bench clean

venv:
	@bash tools/setup_venv.sh

demo: venv
	bash ros_ws/run_dog.sh

test: venv
	$(PY) -m pytest -q tests

bench: venv
	$(PY) bench/run_all.py

clean:
	rm -rf .venv ros_ws/build ros_ws/install ros_ws/log
