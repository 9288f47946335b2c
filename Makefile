# The two commands of the README: `make render` and `make test`; each bootstraps first.
PY := .venv/bin/python
ARGS ?=
# what `make render` renders first: the default scene with shadows and ambient occlusion (ARGS come after it, so
# ARGS="--technique shadow-map" wins)
RENDER_ARGS ?= --technique ssao+shadow-volume

.PHONY: render test test-unit test-lts test-gui lint bench extension bootstrap bootstrap-lts
# The version matrix: `make test` runs the pure-numpy tier (tests/unit: no GPU, no bpy) first, then the rest of the
# suite on Blender 5.0 (.venv), then the tests marked
# `lts` (render, fidelity, add-on install and F12; not the `slow` sweeps) on each of these LTS releases (.venv-<X.Y>).
LTS_VERSIONS ?= 4.2 4.5
LTS_ARGS ?=

bootstrap:
	@bash scripts/bootstrap.sh

bootstrap-lts:
	@bash scripts/bootstrap.sh lts

render: bootstrap
	$(PY) scripts/render.py $(RENDER_ARGS) $(ARGS)

test: bootstrap
	$(PY) -m ruff check .
	$(PY) -m pytest tests/unit
	$(PY) -m pytest --ignore=tests/unit $(ARGS)
	@$(MAKE) --no-print-directory test-lts

# the pure-numpy tier alone (no GPU, no bpy import; seconds)
test-unit: bootstrap
	$(PY) -m pytest tests/unit $(ARGS)

test-lts: bootstrap-lts
	@status=0; for v in $(LTS_VERSIONS); do \
	  echo "== Blender $$v LTS: pytest -m 'lts and not slow'"; \
	  .venv-$$v/bin/python -m pytest -m "lts and not slow" $(LTS_ARGS) || status=1; \
	done; exit $$status

# The real-window tier: Blender 4.3 of a Debian 13 root (scripts/gui_env.sh makes it once, under ~/.cache) in its
# own Xvfb window per test, driving the add-on zip of `make extension`.  Without the root the tests skip with the
# script's reason (in CI, CI=true, they fail instead).
test-gui: bootstrap extension
	@bash scripts/gui_env.sh || true
	SHADOW_GUI_TIER=1 $(PY) -m pytest tests/gui $(GUI_ARGS)

lint: bootstrap
	$(PY) -m ruff check . && $(PY) -m ruff format --check .

bench: bootstrap
	$(PY) scripts/bench.py $(ARGS)

extension: bootstrap
	$(PY) scripts/build_extension.py
