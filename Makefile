# viewseg: the two commands of the README.
#   make demo   installs what is missing, then runs the whole pipeline on the built-in scenes (outputs/demo/)
#   make test   installs what is missing, then runs the test suite
#   make quality [SEED=S]  the quality benchmark on rooms generated from seed S (60-64 min on a
#                          2-core bf16 VM; about 140 min on a 2-core fp32 one at the earlier 300 + 300 steps)
#
# Installing is idempotent: Debian packages only when missing, the virtual environment only when
# pyproject.toml changed since the last install. Override PYTHON, VENV or DEMO_OUT on the command line.

PYTHON   ?= python3
VENV     ?= .venv
DEMO_OUT ?= outputs/demo
# make test: pytest-xdist workers, each test file on one of them (its module fixtures built once), one thread each
# (tests/conftest.py). 2 = the 2-core CI machine (docs/testing.md).
TEST_WORKERS ?= 2
# Demo sizes: chosen so that on the held-out room fine-tuned ViewSeg beats the pre-trained model in mIoU and depth
# L1, and noise-aware fine-tuning beats it under 10-deg source-camera noise, within 30 minutes on 2 CPU cores with
# bf16 and 60 without, install included (README, "The demo"). Raise them on a GPU.
DEMO_ROOM_TYPES     ?= bedroom living_room office kitchen dining_room kitchen
DEMO_SEG2D_STEPS    ?= 600
DEMO_PRETRAIN_STEPS ?= 200
DEMO_FINETUNE_STEPS ?= 150
DEMO_FINETUNE_WARMUP ?= 10
DEMO_EVAL_PAIRS     ?= 16
DEMO_NOISE_LEVELS   ?= 0,5,10
DEMO_VIDEO_FRAMES   ?= 8
# every evaluation: the held-out room (a kitchen: rooms 0-2 are a bedroom, a living room and an office, rooms 3-4 a
# kitchen and a dining room), its first DEMO_EVAL_PAIRS pairs, at 64x48 (fast inference, viewseg.model.inference)
HELDOUT  = --scenes synth_005 --max-pairs $(DEMO_EVAL_PAIRS) --width 64 --height 48
# both fine-tunings (exact and noisy source cameras): rooms 3-4, from the pre-trained checkpoint, with the
# fine-tuning preset (cpu-quality plus a depth loss and a matching semantic weight)
FINETUNE = $(BIN)/viewseg-train --data $(DEMO_OUT)/dataset --scenes synth_003 synth_004 --preset cpu-quality-finetune \
    --steps $(DEMO_FINETUNE_STEPS) --resume --init-from $(DEMO_OUT)/runs/pretrain \
    --set optim.warmup_steps=$(DEMO_FINETUNE_WARMUP) --set optim.preview_every=$(DEMO_FINETUNE_STEPS) \
    --set optim.checkpoint_every=50
BIN      := $(VENV)/bin
STAMP    := $(VENV)/.viewseg-installed

# EGL + Mesa for offscreen OpenGL (software llvmpipe without a GPU), libusb for open3d.
DEB_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libusb-1.0-0

export PYOPENGL_PLATFORM ?= egl

.PHONY: demo demo-intro test quality install system-deps clean-demo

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
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# the quality benchmark (benchmarks/quality.py): its own rooms from SEED, every training, the paper's findings with
# bootstrap intervals; 60-64 min measured on a 2-core VM with AVX512-BF16 (about 140 min on a 2-core fp32 one at
# the earlier 300 + 300 steps)
# (docs/quality.md).
# Results in outputs/quality/seed$(SEED)/results.md. DEVICE: auto (CUDA when there is one), cpu, cuda or cuda:N.
# QUALITY_ARGS: more options of benchmarks/quality.py, e.g. "--finetune-steps 300" (runs of their own beside the
# default ones, in the same folder, and results-p<P>-f<F>.md beside results.md), or "--train-seeds 3" (both
# fine-tunings three times; the findings' intervals then cover the training runs too).
SEED ?= 0
DEVICE ?= auto
QUALITY_ARGS ?=
quality: install
	$(BIN)/python benchmarks/quality.py --seed $(SEED) --device $(DEVICE) $(QUALITY_ARGS)

# the demo's first lines say what to open (before the install's output)
demo-intro:
	@echo "viewseg demo: when it ends, open $(DEMO_OUT)/results/table.md (pre-trained vs fine-tuned ViewSeg vs the"
	@echo "  baselines on the held-out room) and $(DEMO_OUT)/results/robustness/robustness.png (under camera noise)"

demo: demo-intro install
	$(BIN)/viewseg-synth --out $(DEMO_OUT)/scenes --num-scenes 6 --seed 0 --room-types $(DEMO_ROOM_TYPES)
	$(BIN)/viewseg-render $(DEMO_OUT)/scenes --out $(DEMO_OUT)/dataset --width 320 --height 240 --views 40 --workers 2
	@# the 2D network on the five training rooms (the baselines, and the ViewSeg encoder's 2D pretraining); ViewSeg
	@# (preset cpu-quality, encoder from the 2D network) pre-trained on rooms 0-2, fine-tuned from that checkpoint
	@# on rooms 3-4 (cpu-quality-finetune, with exact and with noisy source cameras); room 5 is held out
	$(BIN)/viewseg-train-2d --data $(DEMO_OUT)/dataset --scenes synth_000 synth_001 synth_002 synth_003 synth_004 \
	    --out $(DEMO_OUT)/runs/seg2d --steps $(DEMO_SEG2D_STEPS) --resume
	$(BIN)/viewseg-train --data $(DEMO_OUT)/dataset --scenes synth_000 synth_001 synth_002 \
	    --out $(DEMO_OUT)/runs/pretrain --preset cpu-quality --init-encoder-from $(DEMO_OUT)/runs/seg2d \
	    --steps $(DEMO_PRETRAIN_STEPS) --resume --set optim.preview_every=$(DEMO_PRETRAIN_STEPS) \
	    --set optim.checkpoint_every=50
	$(FINETUNE) --out $(DEMO_OUT)/runs/finetune
	$(FINETUNE) --out $(DEMO_OUT)/runs/finetune-noise10 --camera-noise-deg 10
	$(BIN)/viewseg-eval $(DEMO_OUT)/runs/pretrain $(DEMO_OUT)/dataset $(HELDOUT) --out $(DEMO_OUT)/results/eval/pretrain
	$(BIN)/viewseg-eval $(DEMO_OUT)/runs/finetune $(DEMO_OUT)/dataset $(HELDOUT) --out $(DEMO_OUT)/results/eval/finetune \
	    --save-predictions $(DEMO_OUT)/results/predictions/finetune
	$(BIN)/viewseg-baselines $(DEMO_OUT)/runs/seg2d $(DEMO_OUT)/dataset $(HELDOUT) --out $(DEMO_OUT)/results/baselines
	$(BIN)/viewseg-robustness pretrained=$(DEMO_OUT)/runs/pretrain clean=$(DEMO_OUT)/runs/finetune \
	    noise10=$(DEMO_OUT)/runs/finetune-noise10 \
	    --dataset $(DEMO_OUT)/dataset $(HELDOUT) --noise $(DEMO_NOISE_LEVELS) --out $(DEMO_OUT)/results/robustness
	$(BIN)/viewseg-compare pretrained=$(DEMO_OUT)/results/eval/pretrain finetuned=$(DEMO_OUT)/results/eval/finetune \
	    finetuned-noise10=$(DEMO_OUT)/results/robustness/runs/noise10/noise0 \
	    pretrained@10deg=$(DEMO_OUT)/results/robustness/runs/pretrained/noise10 \
	    finetuned@10deg=$(DEMO_OUT)/results/robustness/runs/clean/noise10 \
	    finetuned-noise10@10deg=$(DEMO_OUT)/results/robustness/runs/noise10/noise10 \
	    $(foreach v,cloudseg cloudseg-true-depth cloudseg-true-labels oracle,$(DEMO_OUT)/results/baselines/$(v)) \
	    --out $(DEMO_OUT)/results/table.md --title "Held-out room synth_005 (a kitchen)"
	$(BIN)/viewseg-figures $(DEMO_OUT)/results/predictions/finetune $(DEMO_OUT)/dataset --out $(DEMO_OUT)/results/figures
	$(BIN)/viewseg-video $(DEMO_OUT)/runs/finetune $(DEMO_OUT)/dataset --scene synth_005 --frames $(DEMO_VIDEO_FRAMES) \
	    --width 64 --height 48 --out $(DEMO_OUT)/results/video_synth_005.gif
	$(BIN)/viewseg-pointcloud $(DEMO_OUT)/runs/finetune $(DEMO_OUT)/dataset --scene synth_005 --grid 64 \
	    --out $(DEMO_OUT)/results/pointcloud_synth_005.ply
	@echo "demo outputs in $(DEMO_OUT)/ (open results/table.md first):"
	@echo "  results/table.md                   held-out room: pre-trained vs fine-tuned ViewSeg vs baselines (also .csv)"
	@echo "  results/robustness/                robustness.md/.csv/.png: pre-trained, clean- and noise-trained under noise"
	@echo "  results/figures/*.png              paper layout: sources | target | prediction, per held-out pair"
	@echo "  results/video_synth_005.gif        predictions along the held-out room's trajectory"
	@echo "  results/pointcloud_synth_005.ply   semantic point cloud queried from the learned field"
	@echo "  scenes/synth_*/preview.png         each generated room (top-down cutaway and a corner view)"
	@echo "  dataset/synth_*/contact_sheet.png  rendered views: RGB | semantic classes | depth"
	@echo "  runs/                              pretrain, finetune, finetune-noise10 (ViewSeg) and seg2d (baselines)"

clean-demo:
	rm -rf $(DEMO_OUT)
