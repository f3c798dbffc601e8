# viewseg: the two commands of the README.
#   make demo   installs what is missing, then runs the whole pipeline on the built-in scenes (outputs/demo/)
#   make test   installs what is missing, then runs the test suite
#
# Installing is idempotent: Debian packages only when missing, the virtual environment only when
# pyproject.toml changed since the last install. Override PYTHON, VENV or DEMO_OUT on the command line.

PYTHON   ?= python3
VENV     ?= .venv
DEMO_OUT ?= outputs/demo
# Demo sizes, chosen so the whole demo fits in 30 minutes on 2 CPU cores (raise them on a GPU).
DEMO_PRETRAIN_STEPS ?= 80
DEMO_FINETUNE_STEPS ?= 60
DEMO_EVAL_PAIRS     ?= 6
BIN      := $(VENV)/bin
STAMP    := $(VENV)/.viewseg-installed

# EGL + Mesa for offscreen OpenGL (software llvmpipe without a GPU), libusb for open3d.
DEB_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libusb-1.0-0

export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test install system-deps clean-demo

install: system-deps $(STAMP)

system-deps:
	@command -v dpkg >/dev/null 2>&1 || { echo "not a Debian system: install EGL/Mesa and libusb-1.0 yourself"; exit 0; }; \
	missing=""; for p in $(DEB_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then echo "installing Debian packages:$$missing"; \
	    apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$missing; \
	  else echo "missing Debian packages:$$missing"; echo "run: sudo apt-get install -y$$missing"; exit 1; fi; \
	fi

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	@touch $(STAMP)

test: install
	$(BIN)/python -m pytest -q

demo: install
	$(BIN)/viewseg-synth --out $(DEMO_OUT)/scenes --num-scenes 6 --seed 0
	$(BIN)/viewseg-render $(DEMO_OUT)/scenes --out $(DEMO_OUT)/dataset --width 320 --height 240 --views 40 --workers 2
	@# pre-train on three rooms, fine-tune from that checkpoint on two others, hold the last one out
	$(BIN)/viewseg-train --data $(DEMO_OUT)/dataset --scenes synth_000 synth_001 synth_002 \
	    --out $(DEMO_OUT)/runs/pretrain --preset cpu-small --steps $(DEMO_PRETRAIN_STEPS) --resume \
	    --set optim.preview_every=$(DEMO_PRETRAIN_STEPS) --set optim.checkpoint_every=20
	$(BIN)/viewseg-train --data $(DEMO_OUT)/dataset --scenes synth_003 synth_004 \
	    --out $(DEMO_OUT)/runs/finetune --preset cpu-small --steps $(DEMO_FINETUNE_STEPS) --resume \
	    --init-from $(DEMO_OUT)/runs/pretrain --set optim.preview_every=$(DEMO_FINETUNE_STEPS) --set optim.checkpoint_every=20
	@for run in pretrain finetune; do \
	  $(BIN)/viewseg-eval $(DEMO_OUT)/runs/$$run $(DEMO_OUT)/dataset --scenes synth_005 --max-pairs $(DEMO_EVAL_PAIRS) \
	    --width 64 --height 48 --out $(DEMO_OUT)/results/$$run-heldout || exit 1; done
	@echo "demo outputs in $(DEMO_OUT)/:"
	@echo "  scenes/synth_*/preview.png         each generated room (top-down cutaway and a corner view)"
	@echo "  dataset/synth_*/contact_sheet.png  rendered views: RGB | semantic classes | depth"
	@echo "  runs/{pretrain,finetune}/          config.yaml, checkpoints/, logs/ (TensorBoard), metrics.jsonl, previews/"
	@echo "  results/*-heldout/metrics.md       metrics on the held-out room synth_005"

clean-demo:
	rm -rf $(DEMO_OUT)
