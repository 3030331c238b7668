# Two entry points (see README): `make demo` (the main job) and `make test`.
# Both run the idempotent set-up first; it installs only what is missing (the demo's, SGBENCH_SETUP=run,
# no test tools and no browser).
VENV ?= .venv
export SGBENCH_VENV := $(abspath $(VENV))

.PHONY: setup demo test test-clip bench baselines clean

setup:
	bash scripts/setup.sh

demo:
	SGBENCH_SETUP=run bash scripts/setup.sh
	$(VENV)/bin/sgbench demo --workers 2 --out out/demo

test: setup
	$(VENV)/bin/python -m pytest -q -n 2

# optional: the clip encoder against the real open_clip, in its own 5.6 GB environment
test-clip:
	bash scripts/test-clip.sh

bench: setup
	$(VENV)/bin/sgbench bench env
	$(VENV)/bin/sgbench bench train

# the baseline grid (hours: runs of 10-30 min with val and test, 2 side by side; resumable; skips
# published runs; PROTOCOL=1 for the paper's scenes, AGENTS=sac-cirl for the paper's method, CONFIGS=)
baselines: setup
	SGBENCH=$(VENV)/bin/sgbench bash scripts/baselines.sh

clean:
	rm -rf out .pytest_cache
