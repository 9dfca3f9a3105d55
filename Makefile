# Fit to Measure: every set-up step a fresh machine needs lives here.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
HOST   ?= 127.0.0.1
PORT   ?= 8000
KMI    ?= ../shared/kmi
# System packages: Open3D needs libusb and libgomp; the OWL 2 DL profile check uses
# the OWL API (the library Protégé is built on, compiled against with javac) and HermiT
# need Java.
APT_PACKAGES := libusb-1.0-0 libgomp1 libowlapi-java openjdk-17-jdk-headless

.PHONY: serve test lint check-ontology ontology system-deps venv clean bench conformance

$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory system-deps
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,plot,matcher]'
	@touch $(STAMP)

venv: $(STAMP)

system-deps:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing system packages:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing >/dev/null; \
	fi

serve: $(STAMP)
	$(BIN)/fitmeasure serve --host $(HOST) --port $(PORT)

lint: $(STAMP)
	$(BIN)/ruff check app reasoner perception tests benchmarks
	$(BIN)/ruff format --check app reasoner perception tests benchmarks
	$(BIN)/mypy

# Regenerate the bundled ontology from the authors' catalogue (then edit it in Protégé).
ontology: $(STAMP)
	$(BIN)/fitmeasure ontology build $(KMI)/KMi_obj_catalogue.json --csv $(KMI)/KMi_obj_catalogue_manual.csv \
	  --index $(KMI)/class_to_index.json -o ontology/kmi-size.ttl

check-ontology: $(STAMP)
	$(BIN)/fitmeasure ontology check ontology/kmi-size.ttl --catalogue $(KMI)/KMi_obj_catalogue.json

test: lint check-ontology
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/size_estimation.py
	$(BIN)/python benchmarks/reasoner.py

clean:

# W3C SPARQL 1.1 suites against the live endpoint and an Oxigraph server (needs npm).
conformance: $(STAMP)
	$(BIN)/python benchmarks/conformance.py
