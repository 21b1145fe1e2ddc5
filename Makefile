# SeaFuse. Every target bootstraps what it needs: on a fresh machine `make test` or `make demo`
# first runs the setup (venv, Debian libusb, colcon build), which is a no-op when up to date.
SHELL := /bin/bash
.DEFAULT_GOAL := help
ENV := source ros_ws/env.sh &&
# Benchmarks measure on the 2 CPU cores of the target computers.
BENCH_ENV := OMP_NUM_THREADS=2 MKL_NUM_THREADS=2 SEAFUSE_THREADS=2
PYTEST_ARGS ?=

.PHONY: help setup test lint format demo clean bench-sim bench-recon bench-matcher bench-detector bench-detector-real bench-detector-ceiling bench-icp bench-suite bench-stream soak

help:
	@echo "make setup    create .venv, install pinned packages, build ros_ws (idempotent)"
	@echo "make test     set up if needed, then run the test suite"
	@echo "make demo     set up if needed, then run the end-to-end demo"
	@echo "make lint     ruff check + format check"
	@echo "make bench-{sim,recon,matcher,detector,detector-real,detector-ceiling,icp,suite,stream}, make soak: benchmarks (tables + JSON)"

setup:
	@bash ros_ws/setup.sh

test: setup
	@$(ENV) python -m pytest $(PYTEST_ARGS)

lint: setup
	@$(ENV) ruff check . && ruff format --check .

format: setup
	@$(ENV) ruff format . && ruff check --fix .

demo: setup
	@$(ENV) seafuse demo

bench-sim: setup
	@$(ENV) $(BENCH_ENV) python -m seafuse_bags.bench

bench-recon: setup
	@$(ENV) $(BENCH_ENV) python -m seafuse_recon.bench

bench-matcher: setup
	@$(ENV) $(BENCH_ENV) python -m seafuse_fusion.matcher.bench

bench-detector: setup
	@$(ENV) $(BENCH_ENV) python -m seafuse_fusion.detector.bench

# Real radar + camera: Astyx HiRes2019 validation frames 240-299 (from $SEAFUSE_DATA, default ../shared/data/real).
bench-detector-real: setup
	@$(ENV) $(BENCH_ENV) python -m seafuse_fusion.detector.bench_real --frames 240-299 --out out/bench_detector_real.json \
		--figures out/bench_detector_real

bench-detector-ceiling: setup
	@$(ENV) $(BENCH_ENV) python -m seafuse_fusion.detector.ceiling --split test --out out/detector_ceiling.json

bench-icp: setup
	@$(ENV) $(BENCH_ENV) python -m seafuse_fusion.icp.bench

# BENCH_SUITE_ARGS: e.g. "--hog 2" (baseline and starved-CPU runs, pass/fail per node).
BENCH_SUITE_ARGS ?=
bench-suite: setup
	@$(ENV) $(BENCH_ENV) python -m seafuse_bags.ros.bench_suite $(BENCH_SUITE_ARGS)

# The trainer alone on tidal_flat's camera played at 2 Hz (3 Hz bag at rate 2/3), one pass: images
# taken / sent. (A looped bag resets the session at every loop, which costs ~6 images each.)
bench-stream: setup
	@$(ENV) $(BENCH_ENV) python -m seafuse_bags.ros.bench_suite --bag bags/data/tidal_flat --rate 0.6667 \
		--loops 1 --runs trainer_alone --out out/bench_stream.json

soak: setup
	@$(ENV) $(BENCH_ENV) python -m seafuse_bags.ros.soak

clean:
	rm -rf ros_ws/build ros_ws/install ros_ws/log
