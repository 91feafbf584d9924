# The two commands of the README.
.PHONY: setup demo test clean

setup:
	@bash scripts/setup.sh

demo: setup
	.venv/bin/lnoc demo

test: setup
	.venv/bin/python -m pytest -q

clean:
	rm -rf build .pytest_cache
