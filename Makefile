# roloma: the README's commands.
#   make install   set-up only (Debian packages, .venv, interfaces, package, meshes); idempotent
#   make test      tests (installs first if needed)
#   make demo      the main job: the facility mission (writes out/)
#   make bench     benchmarks (print figures)
VENV := .venv
BIN  := $(VENV)/bin
export MUJOCO_GL ?= egl
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: install test demo bench clean

install:
	@bash scripts/install.sh

# tests on TEST_WORKERS processes (pytest-xdist; each test file stays on one worker, so its fixtures are built once;
# 0: in this process, one test after another)
TEST_WORKERS ?= 2

test: install
	$(BIN)/python -m pytest test -n $(TEST_WORKERS) --dist loadfile $(PYTEST_ARGS)

demo: install
	$(BIN)/roloma demo --out out

bench: install
	$(BIN)/roloma bench dynamics

clean:
	rm -rf build .cache out
