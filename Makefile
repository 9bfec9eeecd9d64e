# flagellum developer entry points. `make help` lists them.
PYTHON ?= python3
CARGO ?= cargo

.PHONY: help install build-dev test test-rust test-python lint format clean bench

help: ## Show this help
	@grep -E '^[a-zA-Z_-]+:.*?## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*?## "}; {printf "  %-12s %s\n", $$1, $$2}'

install: ## Install the package and the CLI (release build of the Rust core)
	$(PYTHON) -m pip install . ./cli

build-dev: ## Editable install for development (rebuild the extension with `maturin develop -r`)
	$(PYTHON) -m pip install -e './[test,dev]' -e ./cli

test: test-rust test-python ## Run every test: cargo test for the core, then pytest

test-rust: ## Rust tests of the core (golden vectors included)
	$(CARGO) test -p flagellum-core

test-python: ## Python tests through the bindings and the CLI
	$(PYTHON) -m pytest

lint: ## rustfmt, clippy, ruff (lint and format), mypy and stubtest of the extension's stub
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	$(PYTHON) -m ruff check python cli tests
	$(PYTHON) -m ruff format --check python cli tests
	$(PYTHON) -m mypy
	$(PYTHON) -m mypy.stubtest flagellum._core

format: ## Reformat the Python (ruff format) and the Rust (cargo fmt) sources
	$(PYTHON) -m ruff format python cli tests
	$(CARGO) fmt --all

clean: ## Remove build products and caches (never results or data)
	rm -rf target build dist cli/build
	rm -f python/flagellum/*.so python/flagellum/*.pyd
	rm -rf .pytest_cache .mypy_cache .ruff_cache
	find python cli tests benches examples docs -type d -name __pycache__ -prune -exec rm -rf {} +

bench: ## Benchmarks: criterion for the core, then the end-to-end Python script
	$(CARGO) bench -p flagellum-core
	$(PYTHON) benches/end_to_end.py
