# Two entry points (see README): `make paper` and `make test`. Each creates .venv when
# missing (or when pyproject.toml changed) and is safe to run again.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= results/paper
NO_CHANGE ?= results/no_change
CLOSED ?= results/closed_room
GRADUAL ?= results/gradual

.PHONY: paper gradual confirm test setup clean wheel-check

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "dynrl needs Python >= 3.11")'
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# --no-compile: Python byte-compiles each module when first imported instead of pip
	# compiling every installed file (torch's most of all); 85 s -> 35 s here
	# torch first, pinned to the release whose CPU build this machine's pip finds on disk:
	# the dev extra's range (torch>=2.3) then keeps it, instead of a multi-GB CUDA build
	$(BIN)/python -m pip install -q --no-compile "torch==2.13.0"
	$(BIN)/python -m pip install -q --no-compile -e ".[dev]"
	touch $(STAMP)

## Installs .venv, then compiles the engine into numba's cache (once per machine and version).
setup: $(STAMP)
	$(BIN)/dynrl compile

## The paper's experiment end to end: 120 runs (QL and PD x 3 change starts x 20 seeds),
## the no-change control (40 runs, for `dynrl findings $(OUT) $(NO_CHANGE)`), the
## post-change-room control (40 runs: the changed room from episode 0, the recovery
## level), then its figures, metrics and classification in $(OUT)/figures.
paper: $(STAMP)
	$(BIN)/dynrl sweep --config configs/paper.yaml --out $(OUT)
	$(BIN)/dynrl sweep --config configs/sweeps/no_change.yaml --out $(NO_CHANGE)
	$(BIN)/dynrl sweep --config configs/sweeps/closed_room.yaml --out $(CLOSED)
	$(BIN)/dynrl plot $(OUT) --control $(NO_CHANGE) --control $(CLOSED) --out $(OUT)/figures

## The paper's protocol in the gradual room (configs/gradual/): 120 runs, the no-change and
## the post-change-room controls (40 each), snapshots every 10 episodes.
gradual: $(STAMP)
	$(BIN)/dynrl sweep --config configs/gradual/paper.yaml --out $(GRADUAL)
	$(BIN)/dynrl sweep --config configs/gradual/no_change.yaml --out $(GRADUAL)-no_change
	$(BIN)/dynrl sweep --config configs/gradual/closed_room.yaml --out $(GRADUAL)-closed_room
	$(BIN)/dynrl plot $(GRADUAL) --control $(GRADUAL)-no_change --control $(GRADUAL)-closed_room \
	    --out $(GRADUAL)/figures
	$(BIN)/dynrl findings $(GRADUAL) $(GRADUAL)-no_change --out $(GRADUAL)/figures/findings.csv

## configs/paper-best.yaml's reading on fresh seeds 20-39 (160 runs), and its findings.
confirm: $(STAMP)
	$(BIN)/dynrl sweep --config configs/confirm/paper-best.yaml --out results/confirm
	$(BIN)/dynrl sweep --config configs/confirm/control.yaml --out results/confirm-control
	$(BIN)/dynrl findings results/confirm results/confirm-control --out results/confirm/findings.csv

## ruff, mypy, pytest and the documentation build.
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/pytest
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site -q
	$(MAKE) --no-print-directory wheel-check

## The wheel as a user gets it: built from this clone, installed into a fresh virtualenv in a
## temporary folder outside the clone (dependencies from pip's cache when it has them), then
## the README's quick command run by name from an empty folder there. Removed afterwards.
wheel-check:
	@set -e; tmp=$$(mktemp -d "$${TMPDIR:-/tmp}/dynrl-wheel.XXXXXX"); trap 'rm -rf "$$tmp"' EXIT; \
	t0=$$(date +%s); \
	$(BIN)/python -m pip wheel -q --no-deps -w "$$tmp/dist" . ; \
	$(PYTHON) -m venv "$$tmp/venv"; \
	"$$tmp/venv/bin/python" -m pip install -q --no-compile --disable-pip-version-check "$$tmp"/dist/dynrl-*.whl; \
	t1=$$(date +%s); mkdir "$$tmp/empty"; cd "$$tmp/empty"; \
	"$$tmp/venv/bin/dynrl" run paper --set episodes=20 --quiet > "$$tmp/out.txt"; \
	test -z "$$(ls -A "$$tmp/empty" | grep -v '^results$$')"; ls "$$tmp"/empty/results/paper-*/runs/*.parquet > /dev/null; \
	echo "wheel-check: built and installed in $$((t1 - t0)) s, dynrl run paper --set episodes=20 in $$(( $$(date +%s) - t1 )) s, outside the clone: ok"

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache
