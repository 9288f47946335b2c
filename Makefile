# The two commands of the README: `make render` and `make test`; each bootstraps first.
PY := .venv/bin/python
ARGS ?=

.PHONY: render test lint bench extension bootstrap

bootstrap:
	@bash scripts/bootstrap.sh

render: bootstrap
	$(PY) scripts/render.py $(ARGS)

test: bootstrap
	$(PY) -m ruff check .
	$(PY) -m pytest $(ARGS)

lint: bootstrap
	$(PY) -m ruff check . && $(PY) -m ruff format --check .

bench: bootstrap
	$(PY) scripts/bench.py $(ARGS)

extension: bootstrap
	$(PY) scripts/build_extension.py
