# The two commands: `make demo` (setup + one simulated trial) and `make test` (setup + every check).
# Setup is incremental: each step leaves a stamp in .venv/.stamps and reruns only when its inputs change.

PYTHON ?= python3.11
VENV := .venv
PY := $(CURDIR)/$(VENV)/bin/python
STAMPS := $(VENV)/.stamps
PACKAGES := snake_core snake_ros snake_hw snake_controllers snake_analysis snake_bringup
MSG_SOURCES := snake_msgs/CMakeLists.txt snake_msgs/package.xml $(wildcard snake_msgs/msg/*.msg snake_msgs/srv/*.srv)
PKG_SOURCES := $(foreach p,$(PACKAGES),$(p)/setup.py $(p)/setup.cfg $(p)/package.xml)
COLCON_PATHS := . snake_msgs $(PACKAGES)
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

# snake_msgs is built with CMake straight into the venv prefix, so `import snake_msgs.msg` needs no sourcing.
$(STAMPS)/msgs: $(STAMPS)/cmake-fixed $(MSG_SOURCES)
	@rm -rf build/snake_msgs && mkdir -p build
	AMENT_PREFIX_PATH=$(CURDIR)/$(VENV) CMAKE_PREFIX_PATH=$(CURDIR)/$(VENV) \
	  cmake -S snake_msgs -B build/snake_msgs -DCMAKE_INSTALL_PREFIX=$(CURDIR)/$(VENV) \
	  -DPython3_EXECUTABLE=$(PY) -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > build/snake_msgs.log 2>&1 \
	  || (cat build/snake_msgs.log; exit 1)
	cmake --build build/snake_msgs -j2 >> build/snake_msgs.log 2>&1 || (tail -50 build/snake_msgs.log; exit 1)
	cmake --install build/snake_msgs >> build/snake_msgs.log 2>&1 || (tail -50 build/snake_msgs.log; exit 1)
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
	$(VENV)/bin/pytest

# The README's colcon build, in a scratch workspace: a broken package.xml or setup.py fails here.
colcon-check: setup
	@mkdir -p build/colcon
	cd build/colcon && AMENT_PREFIX_PATH=$(CURDIR)/$(VENV) CMAKE_PREFIX_PATH=$(CURDIR)/$(VENV) PATH=$(CURDIR)/$(VENV)/bin:$$PATH \
	  colcon --log-base log build --base-paths $(addprefix $(CURDIR)/,$(COLCON_PATHS)) \
	  --build-base build --install-base install --cmake-args -DPython3_EXECUTABLE=$(PY) -DBUILD_TESTING=OFF \
	  --event-handlers console_cohesion- summary+ > colcon.log 2>&1 || (tail -60 colcon.log; exit 1)
	@tail -3 build/colcon/colcon.log
	$(PY) tools/check_colcon_install.py build/colcon/install

test: lint typecheck colcon-check pytest

demo: setup
	$(VENV)/bin/snake demo

bench: setup
	$(PY) bench/run_all.py

lock: $(STAMPS)/venv
	$(VENV)/bin/pip freeze --exclude-editable > requirements.freeze.txt && echo "wrote requirements.freeze.txt: copy new pins into requirements.lock by hand"

clean:
	rm -rf $(VENV) build
