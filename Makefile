# Thin wrapper over run.sh, for those who type make. run.sh bootstraps .venv itself.
.PHONY: demo test experiment bench clean
demo:
	bash run.sh demo
test:
	bash run.sh test
experiment:
	bash run.sh experiment --config simple_forest.yaml --config complex_forest.yaml --out out/experiment
bench:
	bash run.sh python -m benchmarks.plan_speed
clean:
	rm -rf .venv build install log out *.egg-info
