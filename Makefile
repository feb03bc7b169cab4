# `make test` is the test command (README, .ci/run): it installs lavapipe and
# OctoMap when missing, then runs every test (GPU tests on lavapipe if there
# is no GPU). `make run` maps the embedded default scene.

.PHONY: test run bench lint fuzz

test:
	./scripts/install-test-deps.sh
	NODEVICE_SELECT=1 cargo test --release

run:
	cargo run --release

bench:
	./scripts/install-test-deps.sh
	NODEVICE_SELECT=1 cargo run --release -- bench --octomap

lint:
	cargo fmt --all -- --check
	cargo clippy --release --all-targets -- -D warnings

# Fuzzes every reader and the flags for FUZZ_SECONDS each (the regression
# replay of the kept corpus is part of `make test`).
FUZZ_SECONDS ?= 60
fuzz:
	./scripts/fuzz.sh all $(FUZZ_SECONDS)
