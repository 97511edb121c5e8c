# Set-up and everyday targets. `make demo` and `make test lint docs` (the README's two
# commands) work on a fresh Debian machine as root: they install the system libraries open3d
# and off-screen VTK need, make a virtual environment in .venv, install the package with all
# extras into it and compile its kernels (numba caches them on disk, so the first sampling
# run starts at once).

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
SYSTEM_PACKAGES := libegl1 libgl1 libx11-6 libusb-1.0-0

.PHONY: setup demo test test-slow bench lint clean

$(VENV)/.installed: pyproject.toml
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		echo "installing system libraries: $(SYSTEM_PACKAGES)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(SYSTEM_PACKAGES) >/dev/null; \
		$(PYTHON) -c "import ensurepip" 2>/dev/null || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends python3-venv >/dev/null; \
	fi
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --no-cache-dir --upgrade pip
	$(BIN)/python -m pip install -q --no-cache-dir -e '.[all,test]'
	@echo "compiling surfwbn's kernels once (cached on disk), about 10 s"
	$(BIN)/python -c "import surfwbn.kernels as k; k.warm_up()"
	touch $@

setup: $(VENV)/.installed

demo: setup
	mkdir -p out
	$(BIN)/surfwbn sample -n 5000 -o out/spot_samples.ply --png out/spot_samples.png

# the versions this run resolved head the log, so that a failure can be traced to them
test: setup
	@echo "packages in $(VENV):"; $(BIN)/python -m pip freeze --exclude-editable | sed 's/^/  /'
	$(BIN)/python -m pytest

test-slow: setup
	$(BIN)/python -m pytest -m slow

# the peers of the benchmarks (point-cloud-utils, MeshLab) come with the `bench` extra
$(VENV)/.bench-installed: $(VENV)/.installed
	$(BIN)/python -m pip install -q --no-cache-dir -e '.[bench]'
	touch $@

bench: $(VENV)/.bench-installed
	$(BIN)/python benchmarks/run_all.py

# the pictures of docs/gallery.md and the page, drawn by today's code (needs the shared meshes)
.PHONY: gallery
gallery: $(VENV)/.bench-installed
	$(BIN)/python benchmarks/gallery.py

# The API reference and guides (mkdocs.yml, docs/) as a static site in site/; --strict fails
# on a broken link or a docstring the reference cannot read.
.PHONY: docs
$(VENV)/.docs-installed: $(VENV)/.installed
	$(BIN)/python -m pip install -q --no-cache-dir -e '.[docs]'
	touch $@

docs: $(VENV)/.docs-installed
	$(BIN)/mkdocs build --strict --site-dir site

lint: setup
	$(BIN)/ruff check surfwbn viewers tests benchmarks data_gen
	$(BIN)/ruff format --check surfwbn viewers tests benchmarks data_gen

clean:
	rm -rf $(VENV) out site *.egg-info
