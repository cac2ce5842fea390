# nerase: the two commands of the README are `make demo` and `make test`.
VENV   ?= .venv
PY     := $(VENV)/bin/python
CORES  ?= 2
STAMP  := $(VENV)/.installed
RESULTS ?= results

.PHONY: venv demo report app test browser lint results shared colmap-fox clean

venv: $(STAMP)

# open3d needs libusb-1.0.so.0 (Debian package libusb-1.0-0); install it when missing and root.
$(STAMP): pyproject.toml
	@ldconfig -p | grep -q libusb-1.0.so.0 || { [ "$$(id -u)" = 0 ] && apt-get update -qq && apt-get install -y -qq libusb-1.0-0 >/dev/null; } || echo "warning: libusb-1.0-0 missing; open3d will not import"
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

## Run the main job on the built-in demo scene.
demo: venv
	$(VENV)/bin/snakemake --cores $(CORES)

## The self-contained HTML report of the demo's results (runs what is missing first): results/report.html.
report: venv
	$(VENV)/bin/snakemake --cores $(CORES)
	$(VENV)/bin/snakemake --report $(RESULTS)/report.html

## The app on http://127.0.0.1:8765/ (localhost only): click the object, check the masks, run, see the result.
app: venv
	$(VENV)/bin/nerase-app --root . $(if $(APP_CONFIG),--configfile $(APP_CONFIG))

## Debian's Chromium and ChromeDriver for the app's browser test (installed when missing and root).
browser:
	@command -v chromium >/dev/null && command -v chromedriver >/dev/null || { [ "$$(id -u)" = 0 ] && apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null; } || echo "warning: chromium / chromedriver missing; the app's browser test will skip"

## Run the test suite.
test: venv browser
	$(PY) -m pytest -q

## Workflow and code style checks.
lint: venv
	$(VENV)/bin/snakemake --lint
	$(VENV)/bin/snakefmt --check .
	$(VENV)/bin/ruff check src scripts tests benchmarks

## docs/results.md rebuilt from the published records docs/results/*.json (the benchmark scripts write them).
results: venv
	$(PY) -m nerase.publish

## Import the shared real captures in ../shared/data.
shared: venv
	$(VENV)/bin/snakemake imports --cores $(CORES) --configfile config/shared_data.yaml

## COLMAP fallback accuracy on fox (figures in results/fox/colmap/accuracy.json).
colmap-fox: venv
	$(VENV)/bin/snakemake $(RESULTS)/fox/colmap/accuracy.json --cores $(CORES) --configfile config/colmap_fox.yaml

clean:
	rm -rf results .snakemake
