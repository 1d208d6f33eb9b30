# vlpnet: everything bootstraps itself from the lock file on a machine with Python 3.11 and make.
PYTHON ?= python3
UV_VERSION := 0.13.14
BOOT := .venv-uv
UV := $(BOOT)/bin/uv
VENV_STAMP := .venv/.synced-from-lock

export UV_PYTHON_DOWNLOADS := never
export UV_COMPILE_BYTECODE := 1

.PHONY: demo test test-all bench lock clean sumo-trace

demo: $(VENV_STAMP)  ## run the default scenario (thesis Fig. 5.2 network)
	.venv/bin/vlpnet run

test: $(VENV_STAMP)  ## the CI suite: everything but the tests marked slow
	.venv/bin/pytest -m "not slow" -q

test-all: $(VENV_STAMP)  ## every test, slow statistical ones included
	.venv/bin/pytest -q

bench: $(VENV_STAMP)
	.venv/bin/vlpnet bench

SUMO_DIR := scenarios/sumo
SUMO_BIN := $(CURDIR)/.venv/bin
sumo-trace: $(VENV_STAMP)  ## regenerate the SUMO network and FCD traces under scenarios/sumo (installs vlpnet[sumo])
	$(UV) sync --frozen --extra sumo -p $(PYTHON)
	cd $(SUMO_DIR) && $(SUMO_BIN)/netconvert --node-files highway.nod.xml --edge-files highway.edg.xml \
		--output-file highway.net.xml --offset.disable-normalization true --no-turnarounds true
	cd $(SUMO_DIR) && $(SUMO_BIN)/sumo -c highway.sumocfg --fcd-output highway.fcd.xml
	cd $(SUMO_DIR) && $(SUMO_BIN)/sumo -c highway.sumocfg --fcd-output highway.fcd.csv

lock: $(UV)  ## refresh uv.lock after editing pyproject.toml
	$(UV) lock -p $(PYTHON)

$(UV):
	$(PYTHON) -m venv $(BOOT)
	$(BOOT)/bin/python -m pip install -q --disable-pip-version-check uv==$(UV_VERSION)

# After the install, one local and one Zenoh run of the default scenario compile the numba kernels
# (~20 CPU s), which numba caches next to their sources: later runs and test processes load them.
$(VENV_STAMP): uv.lock pyproject.toml | $(UV)
	$(UV) sync --frozen -p $(PYTHON)
	.venv/bin/vlpnet run --quiet --out .venv/warm-up
	.venv/bin/vlpnet run --engine zenoh --quiet --out .venv/warm-up
	touch $@

clean:
	rm -rf .venv $(BOOT) out .pytest_cache
