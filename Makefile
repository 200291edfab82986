# The two commands: `make demo` (setup + one simulated trial) and `make test` (setup + every check).
# Setup is incremental: each step leaves a stamp in .venv/.stamps and reruns only when its inputs change.

PYTHON ?= python3.11
VENV := .venv
PY := $(CURDIR)/$(VENV)/bin/python
STAMPS := $(VENV)/.stamps
PACKAGES := snake_core snake_ros snake_hw snake_controllers snake_analysis snake_bringup
MSG_SOURCES := snake_msgs/CMakeLists.txt snake_msgs/package.xml $(wildcard snake_msgs/msg/*.msg snake_msgs/srv/*.srv)
# Interfaces the PyPI wheels lack (tools/ros_vendor/README.md): built into the venv only, never by colcon.
VENDOR_SOURCES := $(wildcard tools/ros_vendor/tf2_msgs/CMakeLists.txt tools/ros_vendor/tf2_msgs/package.xml tools/ros_vendor/tf2_msgs/msg/*.msg)
PKG_SOURCES := $(foreach p,$(PACKAGES),$(p)/setup.py $(p)/setup.cfg $(p)/package.xml)
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: all setup test demo bench lint typecheck pytest colcon-check lock clean firmware

all: test

setup: $(STAMPS)/packages

$(STAMPS)/venv:
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	@mkdir -p $(STAMPS) && touch $@

$(STAMPS)/deps: requirements.lock $(STAMPS)/venv
	$(VENV)/bin/pip install --quiet -r requirements.lock
	@touch $@

# The ROS wheels' CMake configs name their builder's include paths; point them at this venv.
$(STAMPS)/cmake-fixed: $(STAMPS)/deps tools/fix_ros_cmake.py
	$(PY) tools/fix_ros_cmake.py
	@touch $@

# snake_msgs (and the vendored interfaces) are built with CMake straight into the venv prefix, so
# `import snake_msgs.msg` needs no sourcing.
define build_interfaces
	@rm -rf build/$(1) && mkdir -p build && touch build/COLCON_IGNORE
	AMENT_PREFIX_PATH=$(CURDIR)/$(VENV) CMAKE_PREFIX_PATH=$(CURDIR)/$(VENV) \
	  cmake -S $(2) -B build/$(1) -DCMAKE_INSTALL_PREFIX=$(CURDIR)/$(VENV) \
	  -DPython3_EXECUTABLE=$(PY) -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > build/$(1).log 2>&1 \
	  || (cat build/$(1).log; exit 1)
	cmake --build build/$(1) -j2 >> build/$(1).log 2>&1 || (tail -50 build/$(1).log; exit 1)
	cmake --install build/$(1) >> build/$(1).log 2>&1 || (tail -50 build/$(1).log; exit 1)
endef

$(STAMPS)/vendor-msgs: $(STAMPS)/cmake-fixed $(VENDOR_SOURCES)
	$(call build_interfaces,tf2_msgs,tools/ros_vendor/tf2_msgs)
	@touch $@

$(STAMPS)/msgs: $(STAMPS)/vendor-msgs $(MSG_SOURCES)
	$(call build_interfaces,snake_msgs,snake_msgs)
	@touch $@

$(STAMPS)/packages: $(STAMPS)/msgs $(PKG_SOURCES) $(wildcard config/*.yaml)
	$(VENV)/bin/pip install --quiet --no-deps --no-build-isolation --use-pep517 --config-settings editable_mode=compat $(foreach p,$(PACKAGES),-e ./$(p))
	@touch $@

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

typecheck: setup
	$(VENV)/bin/mypy

# The sensor board's firmware (.hex for avrdude, .elf for simavr) and its simavr harness, in build/firmware.
firmware:
	@sh firmware/tools/debs.sh
	@$(MAKE) --no-print-directory -C firmware OUT=$(CURDIR)/build/firmware

pytest: setup firmware
	$(VENV)/bin/pytest --durations=25

# A stock workspace: the repository copied to build/ws/src/snake, then plain `colcon list` (every
# package found, no --base-paths) and `colcon build` there, as a ROS user runs them
# (tools/colcon_workspace.py); then the install space and each package.xml's declared imports.
colcon-check: setup
	@mkdir -p build && touch build/COLCON_IGNORE
	AMENT_PREFIX_PATH=$(CURDIR)/$(VENV) CMAKE_PREFIX_PATH=$(CURDIR)/$(VENV) PATH=$(CURDIR)/$(VENV)/bin:$$PATH \
	  $(PY) tools/colcon_workspace.py build/ws
	$(PY) tools/check_colcon_install.py build/ws/install
	$(PY) tools/check_package_deps.py

test: lint typecheck colcon-check pytest

demo: setup
	$(VENV)/bin/snake demo

bench: setup
	$(PY) bench/run_all.py

lock: $(STAMPS)/venv
	$(VENV)/bin/pip freeze --exclude-editable > requirements.freeze.txt && echo "wrote requirements.freeze.txt: copy new pins into requirements.lock by hand"

clean:
	rm -rf $(VENV) build
