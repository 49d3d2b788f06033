# Build, test and run reflexgait. Needs only python3 (>= 3.10) and cargo.
# `make help` lists the targets.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.deps
DEPS   := maturin numpy scipy matplotlib cma imageio imageio-ffmpeg tqdm pytest pytest-xdist hypothesis mujoco ray playwright
# the web viewer's WebAssembly: wasm-bindgen-cli must match the wasm-bindgen crate exactly
# (crates/reflexgait-wasm/Cargo.toml). One of that version on PATH is used; else it is installed
# into .venv/tools (about 2.5 min), not into the user's ~/.cargo
WASM_BINDGEN_VERSION := 0.2.130
TOOLS  := $(VENV)/tools
WASM_BINDGEN := $(or $(shell p=$$(command -v wasm-bindgen) && [ "$$($$p --version 2>/dev/null)" = "wasm-bindgen $(WASM_BINDGEN_VERSION)" ] && echo $$p),$(TOOLS)/bin/wasm-bindgen)
WASM   := target/wasm32-unknown-unknown/wasm/reflexgait_wasm.wasm

.DEFAULT_GOAL := help
.PHONY: help .venv build web demo test bench lint clean distclean

help: ## list the targets
	@grep -E '^[a-zA-Z_.-]+:.*## ' $(MAKEFILE_LIST) | \
		awk 'BEGIN {FS = ":.*## "}; {printf "  %-10s %s\n", $$1, $$2}'

.venv: $(STAMP) ## create .venv and install the build and test dependencies

# the stamp records that the dependencies are installed; delete it to reinstall. uv (inside
# .venv) fetches and installs the wheels in parallel: 14 s against pip's 40 s on a cold cache;
# plain pip is the fallback. Bytecode is compiled at install, as pip does: where
# PYTHONDONTWRITEBYTECODE is set, every import would otherwise compile numpy and Ray from source
$(STAMP): Makefile
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	($(BIN)/pip install -q uv && $(BIN)/uv pip install --compile-bytecode --python $(BIN)/python $(DEPS)) || \
		($(BIN)/pip install -U pip && $(BIN)/pip install $(DEPS))
	touch $@

# The extension is compiled for x86-64-v3 (AVX2, FMA, BMI2: any x86-64 CPU since about 2015) when
# this machine has it: 1.18x on the user path (docs/performance.md) and bitwise the same walks,
# since Rust fuses no multiply-add unasked and every operation is IEEE-rounded the same. A wheel
# built by pip or maturin without these flags runs on any x86-64 CPU.
V3_FEATURES := avx2 fma bmi1 bmi2 f16c movbe abm xsave
CPU_FLAGS := $(shell for f in $(V3_FEATURES); do grep -qw $$f /proc/cpuinfo 2>/dev/null || exit 0; done; echo "-C target-cpu=x86-64-v3")

build: $(STAMP) web ## compile the Rust core and install the package into .venv
	RUSTFLAGS="$$RUSTFLAGS $(CPU_FLAGS)" VIRTUAL_ENV=$(CURDIR)/$(VENV) $(BIN)/maturin develop --release

$(WASM_BINDGEN):
	cargo install wasm-bindgen-cli --version $(WASM_BINDGEN_VERSION) --root $(TOOLS)

# a Rust without rustup (and without the wasm32 target) still builds and tests everything else:
# the viewer then says it is not built, and its browser tests skip. simd128 is named here too,
# since a RUSTFLAGS in the environment would replace .cargo/config.toml's
web: ## build the core for the browser into python/reflexgait/web/pkg (reflexgait view)
	@if rustup target list --installed 2>/dev/null | grep -qx wasm32-unknown-unknown || rustup target add wasm32-unknown-unknown; then \
		$(MAKE) --no-print-directory $(WASM_BINDGEN) && \
		RUSTFLAGS="$$RUSTFLAGS -C target-feature=+simd128" cargo build --profile wasm -p reflexgait-wasm --target wasm32-unknown-unknown && \
		$(WASM_BINDGEN) --target web --no-typescript --out-dir python/reflexgait/web/pkg $(WASM); \
	else \
		echo "note: no wasm32-unknown-unknown target (rustup target add wasm32-unknown-unknown); the web viewer is not built"; \
	fi

demo: build ## simulate 60 s of walking into runs/demo, with its report and animation
	$(BIN)/reflexgait simulate --duration 60 --out runs/demo --force
	$(BIN)/reflexgait report runs/demo
	$(BIN)/reflexgait animate runs/demo --start 40   # 10 s of steady walking, after the start-up
	@echo "outputs written to $(CURDIR)/runs/demo"

# pytest-xdist workers, one per core up to 4 (more would each load numpy and the extension for
# little gain); the browser and Ray tests keep to one worker each (--dist loadgroup)
PYTEST_JOBS ?= $(shell n=$$(nproc 2>/dev/null || echo 2); [ $$n -gt 4 ] && n=4; echo $$n)

# the core's tests run on the instruction set the extension is built for: with AVX2 the muscle
# stage is the lanes (muscle::forces), which the walks of these tests then take
test: build ## run the Rust and Python test suites
	RUSTFLAGS="$$RUSTFLAGS $(CPU_FLAGS)" cargo test --profile ci -p reflexgait-core
	$(BIN)/python -m pytest -q -n $(PYTEST_JOBS) --dist loadgroup

bench: build ## measure single-walk and batch simulation speed
	$(BIN)/reflexgait bench

# clippy on every crate, the WebAssembly one for its own target (skipped without rustup's wasm32
# target); warnings fail. The lints the core allows have their reasons beside them (lib.rs,
# math.rs, integrate.rs)
lint: ## run clippy on the Rust crates (needs rustup's clippy component)
	cargo clippy --profile ci -p reflexgait-core -p reflexgait-py -p reflexgait-bench --all-targets -- -D warnings
	@if rustup target list --installed 2>/dev/null | grep -qx wasm32-unknown-unknown; then \
		cargo clippy --profile ci -p reflexgait-wasm --target wasm32-unknown-unknown -- -D warnings; fi

clean: ## remove build outputs and caches (keeps .venv and runs/)
	rm -rf target .pytest_cache
	rm -f python/reflexgait/*.so
	rm -rf python/reflexgait/web/pkg
	find python tests -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean ## also remove .venv and runs/
	rm -rf $(VENV) runs
