# pomdp-il: `make demo` and `make test` do all their own set-up on a fresh machine.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The demo writes to the store every command uses by default ($$POMDP_STORE, else
# ~/.local/share/pomdp-il/datasets), so that `pomdp datasets list` afterwards shows what it made;
# `make demo STORE=DIR` uses DIR instead. Rerunning it adds no version (collect reuses identical ones).
STORE_FLAG := $(if $(STORE),--store $(STORE),)
DEMO_RUN := $(CURDIR)/outputs/demo/doorkey-lstm

# lerobot 0.6.1 needs Python 3.12: take python3.12 from PATH, else a pyenv 3.12, else fail clearly.
define find_python312
$(shell for c in "$$PYTHON312" python3.12 $$(ls -d $$HOME/.pyenv/versions/3.12*/bin/python3.12 /root/.pyenv/versions/3.12*/bin/python3.12 2>/dev/null | sort -rV); do \
  if [ -n "$$c" ] && command -v "$$c" >/dev/null 2>&1 && "$$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' 2>/dev/null; then command -v "$$c"; break; fi; done)
endef

.PHONY: install demo test lint format bench constraints clean

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	@PY312="$(strip $(call find_python312))"; \
	if [ -z "$$PY312" ]; then echo "error: no Python 3.12 found (set PYTHON312=/path/to/python3.12, or 'pyenv install 3.12')" >&2; exit 1; fi; \
	echo "using $$PY312"; \
	if [ ! -x $(PY) ] || ! $(PY) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))'; then rm -rf $(VENV); "$$PY312" -m venv $(VENV); fi
	$(PY) -m pip install --quiet -c constraints.txt -e ".[dev]"
	@touch $(STAMP)

demo: install
	$(VENV)/bin/collect --env memory-s11 --expert dp --start left_room --episodes 200 --seed 0 $(STORE_FLAG)
	$(VENV)/bin/pomdp datasets list $(STORE_FLAG)
	$(VENV)/bin/pomdp datasets show memory-s11-dp-left_room $(STORE_FLAG)
	$(VENV)/bin/pomdp datasets verify memory-s11-dp-left_room $(STORE_FLAG)
	mkdir -p outputs/demo
	$(VENV)/bin/pomdp datasets view memory-s11-dp-left_room --episode 0 --gif outputs/demo/episode-0.gif \
	  $(STORE_FLAG)
	$(VENV)/bin/collect --env doorkey-8x8 --expert dp --episodes 200 --seed 0 $(STORE_FLAG)
	rm -rf $(DEMO_RUN)
	$(VENV)/bin/pomdp train --policy lstm --dataset doorkey-8x8-dp-default --epochs 30 --eval-every 0 \
	  --out $(DEMO_RUN) $(STORE_FLAG)
	$(VENV)/bin/pomdp eval --policy $(DEMO_RUN)/final --env doorkey-8x8 --episodes 100 --seed 0 $(STORE_FLAG)
	@echo
	@echo "demo done. The datasets are in the store $$($(PY) -c 'from pomdp_datasets.store import LocalStore; \
	  print(LocalStore($(if $(STORE),"$(STORE)",None)).root)'), the policy in $(DEMO_RUN)/final."
	@echo "The commands are installed in .venv/bin: run 'source .venv/bin/activate' to use pomdp and collect"
	@echo "as the README does (or call .venv/bin/pomdp). Next: pomdp tasks, pomdp policy show $(DEMO_RUN)/final"

test: install
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/pytest -n auto

lint:
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

bench: install
	$(PY) benchmarks/bench_collect.py
	$(PY) benchmarks/bench_loader.py

constraints:
	$(PY) -m pip freeze --exclude-editable | grep -v '^pomdp-il' > constraints.new
	(echo "# Pinned versions for a reproducible install (pip install -c constraints.txt -e .[dev])."; \
	 echo "# Regenerate with: make constraints"; cat constraints.new) > constraints.txt; rm constraints.new

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
