# The two commands of the README: `make render` and `make test`; each bootstraps first.
PY := .venv/bin/python
ARGS ?=
# what `make render` renders first: the default scene with shadows and ambient occlusion (ARGS come after it, so
# ARGS="--technique shadow-map" wins)
RENDER_ARGS ?= --technique ssao+shadow-volume

.PHONY: render test lint bench extension bootstrap

bootstrap:
	@bash scripts/bootstrap.sh

render: bootstrap
	$(PY) scripts/render.py $(RENDER_ARGS) $(ARGS)

test: bootstrap
	$(PY) -m ruff check .
	$(PY) -m pytest $(ARGS)

lint: bootstrap
	$(PY) -m ruff check . && $(PY) -m ruff format --check .

bench: bootstrap
	$(PY) scripts/bench.py $(ARGS)

extension: bootstrap
	$(PY) scripts/build_extension.py
