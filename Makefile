# Two entry points (see README): `make demo` (the main job) and `make test`.
# Both run the idempotent set-up first; it installs only what is missing.
VENV ?= .venv
export SGBENCH_VENV := $(abspath $(VENV))

.PHONY: setup demo test test-clip bench baselines clean

setup:
	bash scripts/setup.sh

demo: setup
	$(VENV)/bin/sgbench demo --out out/demo

test: setup
	$(VENV)/bin/python -m pytest -q

# optional: the clip encoder against the real open_clip, in its own 5.6 GB environment
test-clip:
	bash scripts/test-clip.sh

bench: setup
	$(VENV)/bin/sgbench bench env
	$(VENV)/bin/sgbench bench train

# the leaderboard's baseline grid (hours: 63 dagger runs of ~10 min, 2 side by side; resumable;
# AGENT=sac-cirl for the paper's method)
baselines: setup
	SGBENCH=$(VENV)/bin/sgbench bash scripts/baselines.sh

clean:
	rm -rf out .pytest_cache
