# graspbench: `make bench` and `make test` are all a user types on a fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# No wheel cache: the venv is about 2.4 GB, and a CI machine once ran out of disk while setting it up.
PIP := $(BIN)/pip install --quiet --no-cache-dir
POLICY ?= centroid
OBJECTS ?= ycb
ROBOT ?= ur5
POSES ?= 5
SEED ?= 0
JAW ?= 2
OUT ?= results/$(POLICY)_$(OBJECTS)_$(ROBOT)
DATA ?= data/random400
EPOCHS ?= 40

.PHONY: curve-ddnet-large ddnet-inputs-results ddnet-large-results train-ddnet-large train-ddnet-inputs stereo-results bench-clutter clutter-results transfer-results setup test test-slow test-browser browser-deps bench assets perf perf-plan perf-ik perf-stability perf-judge perf-dataset byo-results graded-results graded-grid graded-grid-results sensitivity data data-household data-restore data-pack train-stereo curve-ddnet train ci-baselines gate baselines ddnet-results dexnet-results rect-results clean docs perf-ddnet-capacity

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) --upgrade pip
	# torch first, exactly this version: it is the local CPU build on these machines
	$(PIP) torch==2.13.0
	$(PIP) -e '.[dev]'
	touch $@

setup: $(BIN)/.installed
	@# The project's own bytecode, as pip writes it for installed packages: an editable install leaves it to the
	@# first import, which never writes it where PYTHONDONTWRITEBYTECODE is set (these machines; 0.2 s a process).
	@$(BIN)/python -m compileall -q bench policies

# The Markdown files whose generated tables bench.results.tables rewrites (between its markers).
TABLE_PAGES := README.md $(sort $(wildcard docs/*.md))

# The documentation site (MkDocs, Material theme, the API page from docstrings) into site/; --strict: any
# warning (a broken link, a page left out of the nav, a docstring mkdocstrings cannot read) fails the build.
docs: setup
	$(BIN)/python -c "import mkdocs, material, mkdocstrings" 2> /dev/null || $(PIP) -e '.[dev,docs]'
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet
	@echo "the site is in site/ (open site/index.html)"

# Both cores (pytest-xdist); a file's tests stay on one worker, so its module fixtures are built once.
test: setup
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

# The report's browser test: Debian's Chromium and Playwright (which drives that Chromium, no download).
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
browser-deps: setup
	command -v chromium > /dev/null || ($(SUDO) apt-get update -qq && $(SUDO) apt-get install -y -qq --no-install-recommends chromium)
	$(PIP) -e '.[dev,browser]'

test-browser: browser-deps
	$(BIN)/python -m pytest -q -m browser

test-slow: setup
	$(BIN)/python -m pytest -q -m slow

bench: setup
	$(BIN)/bench run --policy $(POLICY) --objects $(OBJECTS) --robot $(ROBOT) --poses $(POSES) --seed $(SEED) --jaw $(JAW) --out $(OUT)

# The clutter protocol (docs/clutter.md): SCENES seeded piles (or SCENE=packed) of N objects, cleared attempt by attempt.
SCENE ?= pile
N ?= 5
SCENES ?= 100
bench-clutter: setup
	$(BIN)/bench run --policy $(POLICY) --objects $(OBJECTS) --robot $(ROBOT) --scene $(SCENE) --objects-per-scene $(N) \
	  --scenes $(SCENES) --seed $(SEED) --jaw $(JAW) --out results/$(POLICY)_$(OBJECTS)_$(SCENE)$(N)_$(ROBOT)

# Every clutter baseline (docs/clutter.md): each shipped policy on the same 100 seeded YCB piles and 100 packed
# scenes of 5, UR5 (about 80 minutes on 2 cores), then the tables.
CLUTTER_POLICIES := ddnet grconvnet ggcnn dexnet dexnet-analytic centroid-parts centroid random
clutter-results: setup
	for k in pile packed; do for p in $(CLUTTER_POLICIES); do rm -rf $(B)/clutter/$${p}_ycb_$${k}5_ur5; \
	  $(BIN)/bench run --policy $$p --objects ycb --robot ur5 --scene $$k --objects-per-scene 5 --scenes 100 \
	    --seed 0 --jaw 2 --out $(B)/clutter/$${p}_ycb_$${k}5_ur5 || exit 1; done; done
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# Re-create the shipped CoACD decompositions of the default set (about 7 minutes on 2 cores).
assets: setup
	$(BIN)/bench assets --objects ycb --workers 2

# The harness against its physics limit (about 35 min on 2 cores): results/baselines/perf/perf.{json,md},
# quoted by the README's Performance table.
perf: setup
	$(BIN)/python -m bench.measure.perf
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# DD-Net's encoders, the paper's backbones among them: parameters and seconds per training step on 2 threads
# (about 4 minutes): results/baselines/ddnet-capacity/, quoted on the learned-policies page.
perf-ddnet-capacity: setup
	$(BIN)/python -m policies.ddnet.capacity
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# The learned policies' training data: 400 `random` objects x 2 scenes, 48 labelled candidates each,
# with each image's stereo depth beside its perfect depth (the same images and labels as without it).
data: setup
	$(BIN)/bench dataset --objects random --scenes-per-object 2 --limit 400 --candidates 48 --depth stereo --out $(DATA)

# The household training objects, sized to fit the camera (README, Object sets); a larger
# --scenes-per-object extends the folder in place and keeps its split. About 20 s an image on one core.
HOUSEHOLD ?= data/household300g
data-household: setup
	$(BIN)/bench dataset --objects household --units graspable --scenes-per-object 1 --candidates 48 --depth stereo --out $(HOUSEHOLD)

# The two sets again from their committed labels (assets/labels/*.tar.xz, `bench labels`): each image
# rendered at its recorded settled pose and checked against the digest labelling recorded; no trial runs,
# so minutes instead of hours (docs/datasets.md). `make data-pack` writes the packs from finished sets.
LABELS := assets/labels
data-restore: setup
	$(BIN)/bench labels restore $(LABELS)/random400.tar.xz $(DATA)
	$(BIN)/bench labels restore $(LABELS)/household300g.tar.xz $(HOUSEHOLD)
data-pack: setup
	$(BIN)/bench labels pack $(DATA) $(LABELS)/random400.tar.xz
	$(BIN)/bench labels pack $(HOUSEHOLD) $(LABELS)/household300g.tar.xz

# Depth as a real camera sees it: DD-Net and GG-CNN trained on both sets with the stereo depth of half the
# images (--depth mixed), each with its shipped schedule (docs/learned-policies.md); RESUME=1 continues. Then
# `bench select P results/train/P-mixed --data $(DATA) --data $(HOUSEHOLD) --depth both` chooses an epoch.
train-stereo: setup
	$(BIN)/bench train ddnet --data $(DATA) --data $(HOUSEHOLD) --depth mixed --epochs 50 --warmup-epochs 1 \
	  --decay cosine --decay-epochs 50 --snapshot-every 10 --out results/train/ddnet-mixed $(if $(RESUME),--resume)
	$(BIN)/bench train ggcnn --data $(DATA) --data $(HOUSEHOLD) --depth mixed --epochs 10 --threads 1 --batch-size 8 \
	  --warmup-epochs 1 --decay cosine --decay-epochs 10 --snapshot-every 2 --model-opt width_loss=labelled \
	  --out results/train/ggcnn-mixed $(if $(RESUME),--resume)

# DD-Net at a larger capacity and with colour-blind inputs (docs/learned-policies.md, "Capacity"), each with the
# shipped schedule on both sets; RESUME=1 continues. A checkpoint above 19 MiB is written as
# OUT/checkpoint.pt.parts/, which can be committed so that another machine resumes the run.
BACKBONE ?= resnet18
WIDTH ?=
# DEPTH=mixed trains on the stereo depth of half the images too (as make train-stereo), so one run answers both #33 and #36
DEPTH ?=
# LARGE_EPOCHS: the shipped schedule's 50 by default; another count is its own run (the cosine decay spans it)
LARGE_EPOCHS ?= 50
LARGE = ddnet-$(BACKBONE)$(if $(WIDTH),-w$(WIDTH))$(if $(DEPTH),-$(DEPTH))$(if $(filter-out 50,$(LARGE_EPOCHS)),-e$(LARGE_EPOCHS))
# SNAPSHOT_EVERY: an execution setting (a resume may change it). Each snapshot of the ResNet-18 at width 48 is 29 MB
# in the repository and one selection candidate (880 trials), so a long run keeps fewer.
SNAPSHOT_EVERY ?= 10
train-ddnet-large: setup
	$(BIN)/bench train ddnet --data $(DATA) --data $(HOUSEHOLD) --epochs $(LARGE_EPOCHS) --warmup-epochs 1 --decay cosine \
	  --decay-epochs $(LARGE_EPOCHS) --snapshot-every $(SNAPSHOT_EVERY) --threads 2 --model-opt backbone=$(BACKBONE) \
	  $(if $(WIDTH),--model-opt width=$(WIDTH)) $(if $(DEPTH),--depth $(DEPTH)) \
	  --out results/train/$(LARGE) $(if $(RESUME),--resume)
# The larger network measured: `bench select` on both sets' validation scenes (with both depths when it trained on
# mixed depth; FROM_EPOCH=N: only the snapshots of epoch N or later) against the shipped weights, paired; its
# validation runs and the shipped ones kept beside the weights; then YCB (UR5 with perfect and stereo depth,
# floating) and the test split, as the shipped baselines.
CAPACITY = $(B)/ddnet-large
ddnet-large-results: setup
	$(BIN)/bench select ddnet results/train/$(LARGE) --data $(DATA) --data $(HOUSEHOLD) $(if $(DEPTH),--depth both) \
	  $(if $(FROM_EPOCH),--from-epoch $(FROM_EPOCH)) --against-shipped --keep-runs $(CAPACITY)/$(LARGE)-validation
	rm -rf $(CAPACITY)/$(LARGE)-weights && cp -r results/train/$(LARGE)/selected $(CAPACITY)/$(LARGE)-weights
	w="--policy ddnet --policy-opt weights=$(CAPACITY)/$(LARGE)-weights"; \
	$(BIN)/bench run $$w --objects ycb --robot ur5 --out $(CAPACITY)/$(LARGE)_ycb_ur5 && \
	$(BIN)/bench run $$w --objects ycb --robot floating --out $(CAPACITY)/$(LARGE)_ycb_floating && \
	$(BIN)/bench run $$w --objects random --split $(DATA):test --robot ur5 --poses 2 --out $(CAPACITY)/$(LARGE)_random-test_ur5 && \
	$(BIN)/bench run $$w --objects ycb --robot ur5 --depth stereo --out $(CAPACITY)/$(LARGE)_ycb_ur5_stereo
	for t in 1 2; do $(BIN)/python -m bench.measure.plan_latency --policy ddnet --policy-opt \
	  weights=$(CAPACITY)/$(LARGE)-weights --observations 200 --threads $$t --out $(CAPACITY) --name plan_$(LARGE)_$${t}threads.json; done
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)
train-ddnet-inputs: setup
	for m in depth gd; do $(BIN)/bench train ddnet --data $(DATA) --data $(HOUSEHOLD) --epochs 50 --warmup-epochs 1 \
	  --decay cosine --decay-epochs 50 --snapshot-every 10 --threads 2 --model-opt input_mode=$$m \
	  --out results/train/ddnet-input-$$m $(if $(RESUME),--resume) || exit 1; done

# DD-Net's inputs measured: the depth-only and grey-level networks (make train-ddnet-inputs), each chosen by
# `bench select` on both sets' validation scenes (its runs and the shipped weights' kept in $(INPUTS)/ddnet-M-validation),
# against the shipped rgd weights on YCB (UR5) with plain and random looks, and on the Jacquard samples when
# JACQUARD=path is given (the rectangle metric; never used to choose); the centroid with random looks for scale.
INPUTS := results/baselines/ddnet-inputs
INPUT_MODES ?= depth gd
ddnet-inputs-results: setup
	for m in $(INPUT_MODES); do $(BIN)/bench select ddnet results/train/ddnet-input-$$m --data $(DATA) --data $(HOUSEHOLD) \
	  --against-shipped --keep-runs $(INPUTS)/ddnet-$$m-validation || exit 1; \
	  rm -rf $(INPUTS)/ddnet-$$m-weights && mkdir -p $(INPUTS) && \
	  cp -r results/train/ddnet-input-$$m/selected $(INPUTS)/ddnet-$$m-weights || exit 1; done
	for w in rgd $(INPUT_MODES); do o=$$([ $$w = rgd ] || echo "--policy-opt weights=$(INPUTS)/ddnet-$$w-weights"); \
	  for look in plain random; do $(BIN)/bench run --policy ddnet $$o --objects ycb --robot ur5 --appearance $$look \
	    --out $(INPUTS)/ddnet-$${w}_ycb_ur5_$$look || exit 1; done; \
	  if [ -n "$(JACQUARD)" ]; then $(BIN)/bench eval-rect --policy ddnet $$o --data $(JACQUARD) --split all \
	    --camera jacquard --out $(INPUTS)/rect_ddnet-$${w}_jacquard-samples || exit 1; fi; done
	$(BIN)/bench run --policy centroid --objects ycb --robot ur5 --appearance random --out $(INPUTS)/centroid_ycb_ur5_random
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# The retrained networks' rows of the README's depth tables: each run's epoch chosen on both sets' validation
# scenes with both depths (resumes), its weights copied beside the runs ($(B)/depth/P-mixed-weights/), then run on
# YCB (UR5, 387 scenes) with perfect and with stereo depth.
STEREO_POLICIES ?= ddnet ggcnn
stereo-results: setup
	for p in $(STEREO_POLICIES); do \
	  $(BIN)/bench select $$p results/train/$$p-mixed --data $(DATA) --data $(HOUSEHOLD) --depth both || exit 1; \
	  mkdir -p $(B)/depth/$$p-mixed-weights && cp results/train/$$p-mixed/selected/* $(B)/depth/$$p-mixed-weights/ || exit 1; \
	  for d in perfect stereo; do $(BIN)/bench run --policy $$p --policy-opt weights=$(B)/depth/$$p-mixed-weights \
	    --objects ycb --robot ur5 --depth $$d --out $(B)/depth/$$p-mixed_ycb_ur5_$$d || exit 1; done; done
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# DD-Net's learning curve on $(DATA) (README, Learned policies): 4 training sizes at 1000 steps and
# 4 iteration points on every image, each scored on the validation objects; resumes. About 100 min on one core.
curve-ddnet: setup
	$(BIN)/python -m bench.measure.learning_curve ddnet --data $(DATA) --out results/curves/ddnet \
	  --sizes 72,144,287,574 --iterations 1000 --iteration-points 500,1000,2000,4000 --threads 1

# The same curve for a larger network (make train-ddnet-large's BACKBONE and WIDTH), on both cores: about 4.5 h for
# ResNet-18 at width 48 (1.9 s a step: 4 x 1000 steps by size, then 4000 on every image, and 8 validation runs).
# The largest size first, so that a study cut off has the point that says whether data still binds; each
# finished point is kept in curve.json (commit it), so the study resumes point by point across sessions.
curve-ddnet-large: setup
	$(BIN)/python -m bench.measure.learning_curve ddnet --data $(DATA) --out results/curves/ddnet-$(BACKBONE)$(if $(WIDTH),-w$(WIDTH)) \
	  --sizes 574,287,144,72 --iterations 1000 --iteration-points 500,1000,2000,4000 --threads 2 \
	  --model-opt backbone=$(BACKBONE) $(if $(WIDTH),--model-opt width=$(WIDTH))

# The transfer study (README, "Transfer to Jacquard's images"): both training sets re-rendered through the
# jacquard camera with random looks, DD-Net trained on them mixed with the originals (about 47 min on 2 cores;
# RESUME=1 continues it), then both weights on the real Jacquard samples (JACQUARD=folder), on YCB through the
# jacquard camera (plain and random looks) and on the 440 validation scenes.
JQ := jqcam-randlook
T := results/baselines/transfer
transfer-results: setup
	for s in $(DATA) $(HOUSEHOLD); do $(BIN)/bench dataset --rerender $$s --camera jacquard --appearance random --out $$s-$(JQ) || exit 1; done
	$(BIN)/bench train ddnet --data $(DATA) --data $(HOUSEHOLD) --data $(DATA)-$(JQ) --data $(HOUSEHOLD)-$(JQ) --epochs 25 \
	  --warmup-epochs 1 --decay cosine --decay-epochs 25 --snapshot-every 5 --validate-every 5 --out results/train/ddnet-mixed-jq $(if $(RESUME),--resume)
	rm -rf $(T)/ddnet-mixed-weights && cp -r results/train/ddnet-mixed-jq/weights $(T)/ddnet-mixed-weights
	for w in ddnet ddnet-mixed; do o=$$([ $$w = ddnet-mixed ] && echo "--policy-opt weights=$(T)/ddnet-mixed-weights"); \
	  if [ -n "$(JACQUARD)" ]; then $(BIN)/bench eval-rect --policy ddnet $$o --data $(JACQUARD) --split all --camera jacquard \
	    --out $(T)/rect_$${w}_jacquard-samples || exit 1; fi; \
	  $(BIN)/bench run --policy ddnet $$o --objects ycb --robot ur5 --poses 2 --camera jacquard --out $(T)/$${w}_ycb_ur5_jacquard-camera || exit 1; \
	  $(BIN)/bench run --policy ddnet $$o --objects ycb --robot ur5 --poses 2 --camera jacquard --appearance random \
	    --out $(T)/$${w}_ycb_ur5_jacquard-camera_random-looks || exit 1; done
	$(BIN)/bench run --policy centroid --objects ycb --robot ur5 --poses 2 --camera jacquard --appearance random \
	  --out $(T)/centroid_ycb_ur5_jacquard-camera_random-looks
	$(BIN)/bench run --policy ddnet --policy-opt weights=$(T)/ddnet-mixed-weights --objects random --split $(DATA):val --poses 7 \
	  --robot ur5 --out $(T)/ddnet-mixed_random400-val_ur5
	$(BIN)/bench run --policy ddnet --policy-opt weights=$(T)/ddnet-mixed-weights --objects household --units graspable \
	  --split $(HOUSEHOLD):val --poses 9 --robot ur5 --out $(T)/ddnet-mixed_household300g-val_ur5
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# Train a learned policy on $(DATA); RESUME=1 continues results/train/$(POLICY)/checkpoint.pt.
train: setup
	$(BIN)/bench train $(POLICY) --data $(DATA) --epochs $(EPOCHS) --out results/train/$(POLICY) $(if $(RESUME),--resume)

# DD-Net's README figures (about 25 min on 2 cores): YCB on both robots, the paper's
# grouping ablation, the test split's objects, the rectangle metric and the paired comparisons.
B := results/baselines
ddnet-results: setup
	$(BIN)/bench run --policy ddnet --objects ycb --robot ur5 --poses 5 --out $(B)/ddnet_ycb_ur5
	$(BIN)/bench run --policy ddnet --objects ycb --robot floating --poses 5 --out $(B)/ddnet_ycb_floating
	for v in ddnet-strict ddnet-no-orientation ddnet-no-centre ddnet-no-matching; do \
	  $(BIN)/bench run --policy $$v --objects ycb --robot ur5 --poses 5 --out $(B)/$${v}_ycb_ur5 || exit 1; done
	for p in ddnet centroid random; do \
	  $(BIN)/bench run --policy $$p --objects random --split $(DATA):test --robot ur5 --poses 2 --out $(B)/$${p}_random-test_ur5 || exit 1; \
	  $(BIN)/bench eval-rect --policy $$p --data $(DATA) --split test --out $(B)/rect_$${p}_random-test || exit 1; done
	$(BIN)/python -m bench.measure.plan_latency --policy ddnet --observations 200 --threads 2 --out $(B)
	$(BIN)/python -m bench.measure.plan_latency --policy centroid --observations 200 --threads 2 --out $(B)
	$(BIN)/bench compare $(B)/ddnet_ycb_ur5 $(B)/centroid_ycb_ur5
	$(BIN)/bench compare $(B)/ddnet_ycb_floating $(B)/centroid_ycb_floating
	$(BIN)/bench compare $(B)/ddnet_random-test_ur5 $(B)/centroid_random-test_ur5
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# The Dex-Net-like policy's README figures (learned and analytic scorer), as ddnet-results.
dexnet-results: setup
	for p in dexnet dexnet-analytic; do \
	  $(BIN)/bench run --policy $$p --objects ycb --robot ur5 --poses 5 --out $(B)/$${p}_ycb_ur5 || exit 1; \
	  $(BIN)/bench run --policy $$p --objects ycb --robot floating --poses 5 --out $(B)/$${p}_ycb_floating || exit 1; \
	  $(BIN)/bench eval-rect --policy $$p --data $(DATA) --split test --out $(B)/rect_$${p}_random-test || exit 1; \
	  $(BIN)/bench run --policy $$p --objects random --split $(DATA):test --robot ur5 --poses 2 --out $(B)/$${p}_random-test_ur5 || exit 1; \
	  $(BIN)/python -m bench.measure.plan_latency --policy $$p --observations 200 --threads 2 --out $(B) || exit 1; done
	$(BIN)/python -m policies.dexnet.train policies/dexnet/weights $(DATA) --split test
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# The rectangle baselines' README figures: as ddnet-results, then GG-CNN open vs closed loop
# (10 Hz from the wrist camera), with and without a 3 cm push, paired on the same scenes.
rect-results: setup
	for p in grconvnet ggcnn; do \
	  $(BIN)/bench run --policy $$p --objects ycb --robot ur5 --poses 5 --out $(B)/$${p}_ycb_ur5 || exit 1; \
	  $(BIN)/bench run --policy $$p --objects ycb --robot floating --poses 5 --out $(B)/$${p}_ycb_floating || exit 1; \
	  $(BIN)/bench run --policy $$p --objects random --split $(DATA):test --robot ur5 --poses 2 --out $(B)/$${p}_random-test_ur5 || exit 1; \
	  $(BIN)/bench eval-rect --policy $$p --data $(DATA) --split test --out $(B)/rect_$${p}_random-test || exit 1; \
	  $(BIN)/python -m bench.measure.plan_latency --policy $$p --observations 200 --threads 2 --out $(B) || exit 1; done
	for n in none push; do for hz in 0 10; do \
	  $(BIN)/bench run --policy ggcnn --objects ycb --robot floating --poses 2 --nudge $$n --replan-hz $$hz \
	    --out $(B)/ggcnn-loop_$${n}_$${hz}hz || exit 1; done; done
	$(BIN)/bench compare $(B)/ggcnn-loop_none_10hz $(B)/ggcnn-loop_none_0hz
	$(BIN)/bench compare $(B)/ggcnn-loop_push_10hz $(B)/ggcnn-loop_push_0hz
	$(BIN)/bench compare $(B)/ddnet_ycb_ur5 $(B)/grconvnet_ycb_ur5
	$(BIN)/bench compare $(B)/grconvnet_ycb_ur5 $(B)/ggcnn_ycb_ur5
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# Friction x contact-profile sensitivity of centroid and random (24 UR5 runs of 78 YCB objects x 2 poses).
sensitivity: setup
	$(BIN)/python -m bench.measure.sensitivity
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# Planning latency of a policy (median over 200 observations, 2 threads): make perf-plan POLICY=ddnet
perf-plan: setup
	$(BIN)/python -m bench.measure.plan_latency --policy $(POLICY) --observations 200 --threads 2

# The CI gate (`.ci/run`): every shipped policy on a small fixed subset (the first 20 YCB objects
# x 2 poses, seed 0, UR5), gated against results/baselines/ci/P.json. `make ci-baselines`
# re-makes those files after a deliberate change (commit them with the change).
SHIPPED := centroid random ddnet dexnet dexnet-analytic ggcnn grconvnet
CI_RUN := --objects ycb --limit 20 --poses 2 --seed 0 --robot ur5
# Clutter in the gate: the heuristic that handles several objects and the best learned policy on piles
# (docs/clutter.md), 10 seeded piles of 3 YCB objects each.
CLUTTER_GATED := centroid-parts dexnet
CI_CLUTTER := --objects ycb --scene pile --objects-per-scene 3 --scenes 10 --seed 0 --robot ur5
ci-baselines: setup
	for p in $(SHIPPED); do rm -rf results/ci/$$p; \
	  $(BIN)/bench run --policy $$p $(CI_RUN) --out results/ci/$$p || exit 1; \
	  $(BIN)/bench gate results/ci/$$p --write-baseline $(B)/ci/$$p.json || exit 1; done
	for p in $(CLUTTER_GATED); do rm -rf results/ci/$${p}_pile; \
	  $(BIN)/bench run --policy $$p $(CI_CLUTTER) --out results/ci/$${p}_pile || exit 1; \
	  $(BIN)/bench gate results/ci/$${p}_pile --write-baseline $(B)/ci/$${p}_pile.json || exit 1; done

# Everything in results/baselines/: the full-benchmark runs behind the README's tables, the CI
# subsets, and the README's tables themselves (bench.results.tables rewrites them between markers).
baselines: ddnet-results dexnet-results rect-results ci-baselines
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

gate: setup
	status=0; for p in $(SHIPPED); do rm -rf results/ci/$$p; \
	  $(BIN)/bench run --policy $$p $(CI_RUN) --out results/ci/$$p > /dev/null || exit 2; \
	  $(BIN)/bench gate results/ci/$$p --baseline $(B)/ci/$$p.json || status=1; done; \
	for p in $(CLUTTER_GATED); do rm -rf results/ci/$${p}_pile; \
	  $(BIN)/bench run --policy $$p $(CI_CLUTTER) --out results/ci/$${p}_pile > /dev/null 2>&1 || exit 2; \
	  $(BIN)/bench gate results/ci/$${p}_pile --baseline $(B)/ci/$${p}_pile.json || status=1; done; exit $$status

# The UR5's IK against dm_control's on 500 targets of a YCB run (README, Dependencies): results/baselines/perf/ik.json
perf-ik: setup
	$(PIP) -e '.[ik]'
	$(BIN)/python -m bench.measure.ik --out $(B)/perf/ik.json

# Verdict stability: 200 trials of the centroid YCB UR5 baseline replayed with the grasp moved 0.2 mm and
# turned 0.2 degrees (README, Reproducibility); the judge's before/after figure of "The judge, second pass".
perf-stability: setup
	$(BIN)/python -m bench.measure.stability --run $(B)/centroid_ycb_ur5 --trials 200 --out $(B)/perf/stability.json

# The judge's case table (README, Results): the issue's replayed trials under jacquard-sgt and the default
# physics (results/baselines/perf/judge_cases.json), and centroid's YCB run under jacquard-sgt paired with
# the default's (perf/compare_padded_vs_jacquard-sgt.md), then the README's tables.
perf-judge: setup
	$(BIN)/python -m bench.measure.judge_cases --out $(B)/perf/judge_cases.json
	$(BIN)/bench run --policy centroid --objects ycb --robot ur5 --poses 5 --physics jacquard-sgt --out $(B)/centroid_ycb_ur5_jacquard-sgt
	$(BIN)/bench compare $(B)/centroid_ycb_ur5 $(B)/centroid_ycb_ur5_jacquard-sgt --partial | tee $(B)/perf/compare_padded_vs_jacquard-sgt.md
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# A published GR-ConvNet checkpoint on YCB beside the shipped grconvnet and the centroid (README, "Evaluate
# your own model"): make byo-results CKPT=path/to/epoch_30_iou_0.97 [JACQUARD=path/to/jacquard-samples]
byo-results: setup
	@test -n "$(CKPT)" || (echo "give the checkpoint: make byo-results CKPT=FILE"; exit 2)
	$(BIN)/bench import-weights grconvnet $(CKPT) --out results/byo-weights
	for r in ur5 floating; do \
	  $(BIN)/bench run --policy grconvnet --policy-opt weights=results/byo-weights --objects ycb --robot $$r --poses 5 \
	    --out $(B)/byo/grconvnet-public_ycb_$$r || exit 1; \
	  $(BIN)/bench run --policy grconvnet --policy-opt weights=results/byo-weights --objects ycb --robot $$r --poses 2 \
	    --camera jacquard --out $(B)/byo/grconvnet-public_ycb_$${r}_jacquard-camera || exit 1; \
	  for p in grconvnet centroid; do $(BIN)/bench run --policy $$p --objects ycb --robot $$r --poses 2 --camera jacquard \
	    --out $(B)/byo/$${p}_ycb_$${r}_jacquard-camera || exit 1; done; \
	  $(BIN)/bench run --policy grconvnet --policy-opt weights=results/byo-weights --policy-opt width_scale=112 \
	    --objects ycb --robot $$r --poses 5 --out $(B)/byo/grconvnet-public-w112_ycb_$$r || exit 1; done
	@# Real Jacquard images, when given (JACQUARD=folder of Jacquard object folders), under both intrinsics.
	if [ -n "$(JACQUARD)" ]; then for cam in jacquard graspbench; do \
	  $(BIN)/bench eval-rect --policy grconvnet --policy-opt weights=results/byo-weights --data $(JACQUARD) --split all \
	    --camera $$cam --out $(B)/byo/rect_grconvnet-public_jacquard-samples_$${cam}-camera || exit 1; \
	  for p in grconvnet centroid; do $(BIN)/bench eval-rect --policy $$p --data $(JACQUARD) --split all --camera $$cam \
	    --out $(B)/byo/rect_$${p}_jacquard-samples_$${cam}-camera || exit 1; done; done; fi
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

# Graded verdicts (README, "Graded verdicts"): centroid, DD-Net and the Dex-Net-like policy on YCB (UR5)
# with 3 perturbed repeats and friction grading (about 12 min a policy on one core), then their table,
# the scenes a real pair needs for K = 1 and 3, and the power model's table (bench.measure.graded).
GRADED := $(B)/graded
graded-results: setup
	for p in centroid ddnet dexnet; do \
	  $(BIN)/bench run --policy $$p --objects ycb --robot ur5 --poses 5 --repeats 3 --friction-grade \
	    --out $(GRADED)/$${p}_ycb_ur5_k3 || exit 1; done
	$(BIN)/python -m bench.measure.graded $(GRADED)/centroid_ycb_ur5_k3 $(GRADED)/ddnet_ycb_ur5_k3 \
	  $(GRADED)/dexnet_ycb_ur5_k3 --pair centroid dexnet --out $(GRADED)
	$(BIN)/bench report $(GRADED)/centroid_ycb_ur5_k3 $(GRADED)/ddnet_ycb_ur5_k3 $(GRADED)/dexnet_ycb_ur5_k3 \
	  --no-trials --out $(GRADED)/report
	# the bisection's assumption, checked on a grid (docs/results.md, Graded verdicts): about 4 min a policy on 2 cores
	for p in centroid ddnet; do $(BIN)/python -m bench.measure.friction_monotone $(GRADED)/$${p}_ycb_ur5_k3 \
	  --samples 60 --out $(GRADED)/friction_monotone_$$p.json || exit 1; done

# The graded grid (docs/objects.md, The graded sets). graded-grid measures the pool (about 30 min on 2 cores)
# and bins it into bench/objects/data/graded_measures.csv, which registers graded-eval and graded-train;
# graded-grid-results runs every shipped policy on graded-eval and labels the same scenes for the headroom.
GRID := $(B)/graded-grid
GRID_WORK := results/graded-work
GRID_POLICIES := random centroid ggcnn grconvnet ddnet dexnet dexnet-analytic
graded-grid: setup
	$(BIN)/bench difficulty --objects graded-pool --poses 3 --candidates 12 --out $(GRID_WORK)/pool
	mkdir -p $(GRID) && cp $(GRID_WORK)/pool/difficulty.json $(GRID)/pool_difficulty.json
	$(BIN)/python -m bench.objects.graded_grid $(GRID_WORK)/pool/difficulty.csv

graded-grid-results: setup
	for p in $(GRID_POLICIES); do \
	  $(BIN)/bench run --policy $$p --objects graded-eval --robot ur5 --poses 5 --out $(GRID)/$${p}_graded-eval_ur5 || exit 1; done
	# the oracle's labels: the pool's, extended in place from 3 to the runs' 5 poses (the first 3 are the same images)
	[ -d $(GRID_WORK)/pool5 ] || [ ! -d $(GRID_WORK)/pool ] || cp -r $(GRID_WORK)/pool $(GRID_WORK)/pool5
	$(BIN)/bench difficulty --objects graded-pool --poses 5 --candidates 12 --out $(GRID_WORK)/pool5
	$(BIN)/python -m bench.measure.graded_grid $(foreach p,$(GRID_POLICIES),$(GRID)/$(p)_graded-eval_ur5) \
	  --labels $(GRID_WORK)/pool5/labels --out $(GRID)
	$(BIN)/python -m bench.results.tables --readme $(TABLE_PAGES)

perf-dataset: setup
	$(BIN)/python -m bench.measure.throughput
	$(BIN)/python -m bench.measure.agreement

clean:
	rm -rf $(VENV) build *.egg-info
