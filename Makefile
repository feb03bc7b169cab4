# `make test` is the test command (README, .ci/run): it installs lavapipe and
# OctoMap when missing, then runs every test (GPU tests on lavapipe if there
# is no GPU). `make run` maps the embedded default scene.

.PHONY: test test-python bench-python run bench lint fuzz fuzz-seeds city bench-tiles

PYENV := target/pyenv

test:
	./scripts/install-test-deps.sh
	NODEVICE_SELECT=1 cargo test --release
	$(MAKE) test-python

# The Python package (python/) in a fresh virtual environment: maturin,
# numpy and pytest (and rosbags and mcap, the independent ROS 2 bag
# implementation python/tests/test_bags.py checks against) from PyPI, the package built and installed from the
# clone (reusing target/), then its pytest suite, which compares its maps
# with the CLI's. pytest's status is the target's (5, no tests, fails too).
test-python:
	cargo build --release
	rm -rf $(PYENV)
	python3 -m venv $(PYENV)
	$(PYENV)/bin/pip install -q maturin numpy pytest playwright pillow rosbags mcap "dask[distributed]" fsspec
	PATH="$(CURDIR)/$(PYENV)/bin:$$PATH" $(PYENV)/bin/pip install -q --no-build-isolation ./python
	cd target && ../$(PYENV)/bin/python -c "import occmap; print('occmap', occmap.__version__, 'from', occmap.__file__)"
	NODEVICE_SELECT=1 $(PYENV)/bin/pytest -q -p no:cacheprovider python/tests

# 1 M points from NumPy against the CLI on the same points (rays/s); batched
# cast_ray (rays/s, cells walked/s) beside occupancy (points/s), and to_numpy
# (time, peak memory), on the RGB-D room at 2 cm.
bench-python:
	cargo build --release
	$(PYENV)/bin/python python/bench/points_1m.py
	$(PYENV)/bin/python python/bench/rays_grid.py

run:
	cargo run --release

bench:
	./scripts/install-test-deps.sh
	NODEVICE_SELECT=1 cargo run --release -- bench --octomap

# What CI does not run: formatting, clippy with -D warnings (functions over
# 100 lines included, clippy.toml), the API docs built without a warning
# (broken or private intra-doc links fail), and every architecture check
# (module cycles, the library root, one public path per item, file sizes,
# each shader's twin), ignored ones included.
lint:
	cargo fmt --all -- --check
	cargo clippy --release --all-targets -- -D warnings
	cargo clippy --release -p occmap-python -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --release
	cargo test --release --test architecture -- --include-ignored

# Fuzzes every reader and the flags for FUZZ_SECONDS each (the regression
# replay of the kept corpus is part of `make test`).
FUZZ_SECONDS ?= 60
fuzz:
	./scripts/fuzz.sh all $(FUZZ_SECONDS)

# Rewrites the fuzzers' seed corpus (fuzz/corpus/) from small real-format
# inputs; the seeds are kept in the repository, so this runs only when a
# format changes.
fuzz-seeds:
	cargo test --release --test fuzz_regressions -- --ignored --exact write_seed_corpus

# The city (scenes/city.toml, 2,401 scans, 157 M rays) mapped into a tile
# store at 0.1 m within --memory-limit 2GiB, under /usr/bin/time (peak RSS),
# then its slice at 1.5 m into docs/images/. Long: not in `make test` (70 min
# on the loaded 2-core VM). At 0.1 m the store is 2.4 GB of disk, its tiles
# compressed (README, "The city"). The render
# loads the region's tiles (7.9 GB for the whole city at 0.2 m), hence the
# default region; the README's picture is
# `make city CITY_RES=0.2 CITY_REGION=0,0:1016,1016` (a 4.3 GB store).
CITY_RES ?= 0.1
CITY_REGION ?= 0,0:420,420
city:
	cargo build --release
	rm -rf target/city-tiles
	/usr/bin/time -v target/release/occmap map scenes/city.toml --resolution $(CITY_RES) \
		--max-range 40 --backend cpu --tiles target/city-tiles --tile-size 51.2 \
		--memory-limit 2GiB 2>&1 | tee target/city.log
	target/release/occmap info target/city-tiles --json
	target/release/occmap render target/city-tiles --slice z=1.5 --region $(CITY_REGION) \
		-o docs/images/city-slice-z1.5.png

# Tiled against untiled on the warehouse at 0.1 m, time against tile count,
# and one process against 1 and 2 Dask workers (benches/tiles.sh).
bench-tiles:
	cargo build --release
	./benches/tiles.sh
