# Every target sets itself up: a .venv with the locked versions of requirements.lock
# (hashes checked) and cavebank installed (editable) on first use.
PY      := python3.11
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
LOCK    := requirements.lock
UV      := uv==0.13.15
export DO_NOT_TRACK := 1
export PREFECT_SERVER_ANALYTICS_ENABLED := false
# Prefect's temporary API gets 20 s to start by default; on a loaded 2-core machine (a
# second pipeline beside it) that is too short
export PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS ?= 120

.PHONY: run serve test bank bench bench-live bench-world two-year two-year-calibrated cold-start check-worlds paper-apron sweep catalog \
	lint lock clean

# torch's CPU build (torch==2.13.0+cpu) is found where pip is told to look for it: on
# this kind of machine its pip configuration finds it on disk; elsewhere set
# PIP_FIND_LINKS or PIP_EXTRA_INDEX_URL to PyTorch's CPU wheels. `pip check` fails the
# set-up when the lock no longer satisfies pyproject.toml's ranges.
$(STAMP): pyproject.toml $(LOCK)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --require-hashes --no-deps -r $(LOCK)
	$(BIN)/pip install -q --no-deps --no-build-isolation -e .
	$(BIN)/pip check
	touch $(STAMP)

## lock: resolve pyproject.toml's ranges (with the dev extra) to today's newest versions
## into requirements.lock, with hashes (uv; FIND_LINKS: where torch's CPU build lies)
FIND_LINKS ?= /opt/wheels
lock:
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q $(UV)
	$(BIN)/uv pip compile pyproject.toml --extra dev --generate-hashes --upgrade \
	    --python-version 3.11 --find-links $(FIND_LINKS) --custom-compile-command "make lock" -o $(LOCK)

## run: the main job on the embedded default (demo bank and demo world, local Dask,
## Prefect's embedded API)
run: $(STAMP)
	$(BIN)/cavebank pipeline run --config catalog/pipelines/demo.yaml --overwrite

## serve: a prefect server on 127.0.0.1:4200 and the nightly, weekly and bank-refresh
## deployments of a pipeline (CONFIG, default the demo), with the live deployment where
## it has an inbox (CONFIG=catalog/pipelines/live.yaml); Ctrl-C stops both
CONFIG ?= catalog/pipelines/demo.yaml
serve: $(STAMP)
	$(BIN)/python -m flows.schedules --config $(CONFIG) --start-server

## test: the whole test suite
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadfile --no-loadscope-reorder

## bank: build the default hypothesis bank (>= 100,000 hypotheses)
bank: $(STAMP)
	$(BIN)/cavebank bank build --space catalog/spaces/default.yaml --out data/default-bank.zarr

## bench: throughput against literal baselines, in the same process
bench: $(STAMP)
	$(BIN)/python benchmarks/bench_simulate.py
	$(BIN)/python benchmarks/bench_detect.py
	test -f data/demo/bank.zarr/zarr.json || $(BIN)/cavebank bank build \
	    --space catalog/spaces/demo.yaml --out data/demo/bank.zarr
	$(BIN)/python benchmarks/bench_match.py --bank data/demo/bank.zarr \
	    --events data/demo/events.zarr
	$(BIN)/python benchmarks/bench_overlap.py
	test -f data/demo/matches/matches.json || $(MAKE) run
	$(BIN)/python benchmarks/bench_units.py --events data/demo/events.zarr \
	    --bank data/demo/bank.zarr --days-per-batch 1
	$(BIN)/python benchmarks/bench_identify.py --matches data/demo/matches \
	    --bank data/demo/bank.zarr
	$(BIN)/python benchmarks/bench_rank.py --matches data/demo/matches \
	    --bank data/demo/bank.zarr

## bench-live: the live path's latency at 10x real time over the busiest 4 hours of a day,
## and a whole day as fast as it can be written, with the coarse space's bank (107,360
## hypotheses); the pipeline of catalog/pipelines/live.yaml first (about 10 minutes)
bench-live: $(STAMP)
	test -f data/live/models/combination/matches.json || $(BIN)/cavebank pipeline run \
	    --config catalog/pipelines/live.yaml
	$(BIN)/python benchmarks/bench_live.py --config catalog/pipelines/live.yaml --hours 4

## bench-world: the two-year default world (about 17 minutes, 5 GB of disk), then the
## inverse models over it
bench-world: $(STAMP)
	$(BIN)/python benchmarks/bench_world.py --archive data/default-archive
	$(BIN)/python benchmarks/bench_detect.py --archive data/default-archive \
	    --events data/default-events.zarr

## two-year: the whole pipeline on the default bank and the two-year default world, into
## data/default (about an hour here, 8 GB of disk); wall time and peak memory in
## data/two-year.time
two-year: $(STAMP)
	mkdir -p data
	/usr/bin/time -v -o data/two-year.time $(BIN)/cavebank pipeline run \
	    --config catalog/pipelines/default.yaml

## two-year-calibrated: the same world with the forward model fitted on its own archive
## (cavebank calibrate after training, its bank, both matchings re-ranked by the signal
## score), into data/default-calibrated (about 1 h 40 min alone on 2 cores, 12 GB of disk:
## the archive 4.8 GB, the two results stores 4.5 GB); wall time and peak memory in
## data/default-calibrated.time
two-year-calibrated: $(STAMP)
	mkdir -p data
	/usr/bin/time -v -o data/default-calibrated.time $(BIN)/cavebank pipeline run \
	    --config catalog/pipelines/default-calibrated.yaml

## cold-start: the type answer of the two-year-calibrated world's test days by days of
## labelled history (catalog/coldstart.yaml), on a bank of the catalog's prior geometry
## (fitted on no labels) matched motion-only; coldstart.md and .png in data/coldstart/default
COLD := data/default-calibrated
cold-start: $(STAMP)
	$(BIN)/cavebank bank build --space catalog/spaces/default.yaml --out $(COLD)/bank-prior.zarr
	$(BIN)/cavebank match run --events $(COLD)/events.zarr --bank $(COLD)/bank-prior.zarr \
	    --out $(COLD)/matches-motion-prior --archive $(COLD)/archive \
	    --settings catalog/match-motion.yaml
	$(BIN)/cavebank coldstart --config catalog/coldstart.yaml

## check-worlds: the whole pipeline on three 120-day worlds nothing was tuned on (another
## seed, noisier sensors, another traffic mix), each calibrating its own forward model and
## building its own bank from it (a calibrated bank belongs to the site that fitted it)
check-worlds: $(STAMP)
	for w in seed noisy mix; do $(BIN)/cavebank pipeline run \
	    --config catalog/pipelines/check-$$w.yaml || exit 1; done

## paper-apron: the whole pipeline on the paper's traffic condition (two years, ARC C-E
## jets, the paper's majority shares), on the default bank of make two-year
paper-apron: $(STAMP)
	$(BIN)/cavebank pipeline run --config catalog/pipelines/paper-apron.yaml

## sweep: robustness curves, one knob at a time around the default world (90-day worlds
## on the default bank of make two-year); sweep.csv and PNGs in data/sweeps/default
sweep: $(STAMP)
	$(BIN)/cavebank sweep --config catalog/sweeps/default.yaml

## catalog: rebuild catalog/aircraft.csv from the FAA Aircraft Characteristics Database
catalog: $(STAMP)
	$(BIN)/cavebank catalog build

lint: $(STAMP)
	$(BIN)/ruff check cavebank flows tests benchmarks

clean:
	rm -rf $(VENV) data .pytest_cache
