# Two commands do all set-up on a fresh machine:
#   make launch   install everything, build the built-in library, open the app
#   make test     install everything, lint, type-check and run all tests
.PHONY: install launch test bench
install:
	bash scripts/install.sh
launch: install
	.venv/bin/kuri-customizer launch $(ARGS)
test: install
	bash scripts/test.sh $(ARGS)
bench: install
	for f in benchmarks/bench_*.py; do .venv/bin/python $$f --quick; done
