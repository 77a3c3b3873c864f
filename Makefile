# Every target that runs code first makes sure the virtual environment is current.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
MP_STAMP := $(VENV)/.mediapipe

.PHONY: help install mediapipe browser speech-sample test test-fast train ui dashboard lint bench summary figure baseline clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-10s %s\n", $$1, $$2}'

# CPU torch first, with pip (docs/dependencies.md): pip finds the CPU wheel where the machine keeps it, and a
# bare `torch` requirement would pull a multi-GB CUDA build. Then the package and the rest with uv, which
# resolves the same versions from PyPI as pip would, in parallel (≈ 6 s instead of ≈ 55 s). Then the bytecode,
# once, by compileall on every core: without it, and with PYTHONDONTWRITEBYTECODE set (as on CI machines),
# every process would compile torch, Lightning, MLflow and Hydra from source again — ≈ 12 s more per
# `python train.py` start. The packages' own test suites (`…/tests/`, a third of the compiling), which nothing
# here imports, are left as source. A few of torch's test helpers are written for a newer Python and do not
# compile, which pip passes over alike (hence `|| true`: Python reads a file that has no bytecode from its
# source). The project's own modules are compiled too; Python checks each against its source when importing.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --no-compile torch==2.13.0 'uv>=0.5,<1'
	$(BIN)/uv pip install -q --python $(BIN)/python -e '.[dev]'
	$(BIN)/uv pip uninstall -q --python $(BIN)/python hydra-optuna-sweeper  # an older venv's (Optuna < 3); none: a no-op
	$(BIN)/python -m compileall -q -j0 -x '/tests/' "$$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')" addressee hydra_plugins > /dev/null || true
	touch $(STAMP)

install: $(STAMP)  ## create/refresh .venv (torch 2.13.0 CPU, the package, dev tools)

# MediaPipe 0.10.14 requires opencv-contrib-python, a second cv2 that would overwrite opencv-python-headless's,
# so it is installed without its requirements and with the ones `mp.solutions.pose` imports (the headless cv2
# serves it; jax, jaxlib and sounddevice are for other MediaPipe parts). protobuf: MediaPipe wants <5 and
# databricks-sdk (mlflow's) >=4.25.8; opentelemetry-proto (mlflow's) wants >=5 from 1.28 on, so 1.27.0.
# `pip check` must then name only MediaPipe's requirements left out on purpose.
$(MP_STAMP): $(STAMP)
	$(BIN)/pip install -q --no-deps mediapipe==0.10.14
	$(BIN)/pip install -q absl-py 'attrs>=19.1.0' 'flatbuffers>=2.0' 'protobuf>=4.25.8,<5' opentelemetry-proto==1.27.0
	! $(BIN)/pip check | grep -Ev '^mediapipe 0\.10\.14 requires (opencv-contrib-python|jax|jaxlib|sounddevice)[^,]*,'
	$(BIN)/python -c "import mlflow; from mediapipe.python.solutions import pose; pose.Pose(static_image_mode=True).close()"
	touch $(MP_STAMP)

mediapipe: $(MP_STAMP)  ## optional: MediaPipe Pose for pose.source=mediapipe (offline; keeps opencv-python-headless)

# The browser of the MLflow UI test (tests/test_mlflow_ui.py): Debian's Chromium, driven by Playwright (a dev
# dependency). Playwright's own browser download is not reachable from these machines; apt's package is.
CHROMIUM ?= /usr/bin/chromium
browser:  ## the real browser the MLflow UI test drives: Debian's chromium (apt-get), unless it is there
	@test -x $(CHROMIUM) || { echo "installing Debian's chromium for the MLflow UI test"; \
	  $$( [ "$$(id -u)" = 0 ] || echo sudo ) env DEBIAN_FRONTEND=noninteractive sh -c 'apt-get update -q && apt-get install -y -q chromium'; }
	@echo "browser for the MLflow UI test: $(CHROMIUM)"

# The real-speech tests' recording (tests/test_real_speech.py): pyannote-audio's sample, from its wheel on PyPI,
# checked by SHA-256 (addressee/evaluation/real_speech.py). Fetched once; a no-op when the files are right.
SPEECH_SAMPLE := outputs/media/pyannote-sample/sample.rttm
$(SPEECH_SAMPLE): $(STAMP)
	$(BIN)/python -m addressee.evaluation.real_speech

speech-sample: $(SPEECH_SAMPLE)  ## the real-speech tests' recording: pyannote-audio's 30 s sample and its RTTM, from PyPI

# What the tests need is made side by side (a sub-make with -j3): Debian's Chromium downloads and unpacks while
# pip installs torch and uv the package, and MediaPipe and the recording are fetched while lint runs; on a
# fresh machine the set-up then takes the time of its longest branch, not of all of them (docs/testing.md).
# -Otarget keeps each target's output together; a failing one still fails `make test`.
test:  ## the layer contract and style (make lint), then every test, MediaPipe's, the browser's and the real recording's too (what CI runs)
	$(MAKE) --no-print-directory -j3 -Otarget lint $(MP_STAMP) browser $(SPEECH_SAMPLE)
	$(BIN)/python -m pytest

# MediaPipe's stamp: a fast test checks the COCO-18 mapping against MediaPipe's own landmark enum.
test-fast: $(MP_STAMP) $(SPEECH_SAMPLE)  ## the tests not marked slow (no process launched, none over ~3 s): a few minutes on 2 cores
	$(BIN)/python -m pytest -m "not slow"

train: $(STAMP)  ## main job: the quickstart (paper's model, synthetic corpus, fold 0, < 10 min on 2 CPUs)
	$(BIN)/python train.py experiment=quickstart fold=0

ui: $(STAMP)  ## open the MLflow UI on the project's runs (the URI every command uses: python -m addressee.tracking uri)
	@echo "MLflow UI, the runs table with the scores: $$($(BIN)/python -m addressee.tracking link)"
	MLFLOW_SERVER_ENABLE_JOB_EXECUTION=false $(BIN)/mlflow ui --backend-store-uri "$$($(BIN)/python -m addressee.tracking uri)" --port 5000

# The Optuna sweep's study (sweep=optuna keeps it in outputs/sweeps/optuna/optuna.db); STORAGE=<an Optuna
# storage URL> for another (a journal:///<file> is handed over as its file, as optuna-dashboard takes it).
dashboard: $(STAMP)  ## optuna-dashboard on the Optuna sweep's study (STORAGE=<url> for another), http://127.0.0.1:8080
	@out="$$($(BIN)/python -c 'from addressee.paths import outputs_dir; print(outputs_dir())')"; \
	storage="$(STORAGE)"; storage="$${storage:-sqlite:///$$out/sweeps/optuna/optuna.db}"; \
	case "$$storage" in \
	  sqlite:///*) test -f "$${storage#sqlite:///}" || { echo "error: $${storage#sqlite:///}: no Optuna study there yet (python train.py -m sweep=optuna)" >&2; exit 2; } ;; \
	  journal:///*) storage="$${storage#journal://}" ;; \
	esac; \
	echo "optuna-dashboard on $$storage: open http://127.0.0.1:8080 (Ctrl-C stops it)"; \
	exec $(BIN)/optuna-dashboard --host 127.0.0.1 --port 8080 "$$storage"

# mypy with one worker process per core: 20 s instead of 28 s on 2 cores without a cache (a clean clone).
lint: $(STAMP)  ## ruff check + format check + the layer contract (import-linter) + the type checker (mypy) + no module over 350 lines, no module name twice
	$(BIN)/ruff check addressee hydra_plugins tests benchmarks docs train.py
	$(BIN)/ruff format --check addressee hydra_plugins tests benchmarks docs train.py
	$(BIN)/lint-imports
	$(BIN)/mypy --num-workers auto
	@find addressee -name '*.py' -exec wc -l {} + | sort -k2 | awk '$$2 != "total" && $$1 > 350 {print "over 350 lines: " $$2 " (" $$1 ")"; over = 1} END {exit over}'
	@twice=$$(find addressee -name '*.py' ! -name '__init__.py' ! -name '__main__.py' -printf '%f\n' | sort | uniq -d); \
	if [ -n "$$twice" ]; then echo "module file names used twice in the package: $$twice"; exit 1; fi

bench: $(STAMP) $(SPEECH_SAMPLE)  ## data, training, preprocessing, serving, speech, export, explanation and model figures (RUN=, VIDEO=, SPEECH_VIDEO=, XAE_CODE= optional)
	$(BIN)/python benchmarks/bench_data.py
	$(BIN)/python benchmarks/bench_train.py
	$(BIN)/python benchmarks/bench_preprocess.py
	$(BIN)/python benchmarks/bench_serving.py $(if $(VIDEO),--video $(VIDEO))
	$(BIN)/python benchmarks/bench_speakers.py $(if $(SPEECH_VIDEO),--video $(SPEECH_VIDEO))
	$(BIN)/python benchmarks/bench_real_speech.py
	@if [ -f $(MP_STAMP) ]; then $(BIN)/python benchmarks/calibrate_mouth.py && $(BIN)/python benchmarks/bench_turns.py; \
	else echo "calibrate_mouth.py and bench_turns.py skipped: MediaPipe is not installed (make mediapipe)"; fi
	$(BIN)/python benchmarks/bench_export.py $(if $(RUN),--run $(RUN))
	$(BIN)/python benchmarks/bench_explain.py $(if $(RUN),--run $(RUN))
	$(BIN)/python benchmarks/bench_models.py $(if $(XAE_CODE),--reference $(XAE_CODE))
	@if [ -f $(MP_STAMP) ]; then $(BIN)/python benchmarks/bench_mediapipe.py; \
	else echo "bench_mediapipe.py skipped: MediaPipe is not installed (make mediapipe)"; fi

summary: $(STAMP)  ## per-slot / per-class counts of the default corpus
	$(BIN)/python -m addressee.data summary

clean:  ## remove generated outputs (keeps .venv)
	rm -rf outputs/* .pytest_cache
	touch outputs/.gitkeep

figure: $(STAMP)  ## redraw docs/synthetic_corpus.png and docs/speakers_timeline.png
	$(BIN)/python docs/make_corpus_figure.py
	$(BIN)/python docs/make_speakers_figure.py

baseline: $(STAMP)  ## difficulty check: logistic regression on mean pose, fold 0
	$(BIN)/python benchmarks/baseline_pose_lr.py fold=0
