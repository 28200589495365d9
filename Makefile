# Two entry points for a fresh machine (see README):
#   make demo   -- create .venv, install, run the main job (no external data needed)
#   make test   -- create .venv, install with test extras, run the test suite
# and one that measures everything again on this machine (a long run, not part of the tests):
#   make results -- rerun the commands behind docs/results.md into docs/results/, then the page
# and one that checks the random-start policy on starts no result has seen:
#   make unseen  -- 200 random starts at scales 5, 2 and 1 (and 5 with the acceleration and jerk
#                   bounds) from a fresh seed, into report/unseen/
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export OMP_NUM_THREADS ?= 1
export MPLBACKEND ?= Agg

.PHONY: demo test results unseen venv clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

venv: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"

demo: venv
	$(BIN)/seds-drake demo --out report

test: venv
	$(BIN)/python -m pytest -q

# Each step writes one JSON result (with its command line, date and machine) into
# $(RESULTS); per-run logs and pictures go to report/.  random-starts exits 1 when a run
# does not converge: that is a result for the page, so make carries on.
RESULTS ?= docs/results
SEDS := $(BIN)/seds-drake
MODEL := report/seds_model.npz

results: venv
	mkdir -p $(RESULTS) report
	rm -f $(RESULTS)/*.json $(RESULTS)/*.jsonl
	$(SEDS) demo --out report
	cp report/metrics.json $(RESULTS)/demo.json
	rm -rf report/results_scenarios
	$(SEDS) scenario $$($(SEDS) scenario --list | awk '{print $$1}') --model $(MODEL) \
		--out report/results_scenarios
	cp report/results_scenarios/metrics_*.json $(RESULTS)/scenario.json
	$(SEDS) steady-state --model $(MODEL) --out $(RESULTS)/steady_state.json \
		--runs report/steady_state_runs.jsonl
	-$(SEDS) random-starts --model $(MODEL) --scale 5 -n 1000 --n-jobs 2 \
		--out $(RESULTS)/random_starts_fast_scale5.json --images docs/images \
		--runs report/random_starts_fast_scale5.jsonl
	-$(SEDS) random-starts --model $(MODEL) --scale 5 -n 1000 --n-jobs 2 \
		--max-acceleration 10 --max-jerk 300 \
		--out $(RESULTS)/random_starts_bounded_scale5.json --images docs/images \
		--runs report/random_starts_bounded_scale5.jsonl
	-$(SEDS) random-starts --model $(MODEL) --scale 2 -n 1000 --n-jobs 2 \
		--out $(RESULTS)/random_starts_fast_scale2.json --images docs/images \
		--runs report/random_starts_fast_scale2.jsonl
	-$(SEDS) random-starts --model $(MODEL) --scale 1 -n 1000 --n-jobs 2 \
		--out $(RESULTS)/random_starts_fast_scale1.json --images docs/images \
		--runs report/random_starts_fast_scale1.jsonl
	-$(SEDS) random-starts --scenario-file diagrams/obstacle_scenarios.yaml \
		--scenario-name shelf --model $(MODEL) --scale 5 -n 1000 --n-jobs 2 \
		--out $(RESULTS)/random_starts_shelf_scale5.json --images docs/images \
		--runs report/random_starts_shelf_scale5.jsonl
	-$(SEDS) random-starts --scenario-file diagrams/obstacle_scenarios.yaml \
		--scenario-name shelf --model $(MODEL) --scale 2 --duration 10 -n 1000 --n-jobs 2 \
		--out $(RESULTS)/random_starts_shelf_scale2.json --images docs/images \
		--runs report/random_starts_shelf_scale2.jsonl
	-$(SEDS) random-starts --model $(MODEL) --scale 5 -n 1000 --n-jobs 2 \
		--max-speed arm --temperature model --null-space-speed none \
		--null-space-posture default --joint-limit-floor 0.01 \
		--out $(RESULTS)/random_starts_scale5.json --images docs/images \
		--runs report/random_starts_scale5_runs.jsonl
	-$(SEDS) random-starts --model $(MODEL) --scale 2 -n 1000 --n-jobs 2 \
		--max-speed arm --temperature model --null-space-speed none \
		--null-space-posture default --joint-limit-floor 0.01 \
		--out $(RESULTS)/random_starts_scale2.json --images docs/images \
		--runs report/random_starts_scale2_runs.jsonl
	-$(SEDS) random-starts --model $(MODEL) --scale 1 -n 1000 --n-jobs 2 \
		--max-speed arm --temperature model --null-space-speed none \
		--null-space-posture default --joint-limit-floor 0.01 \
		--out $(RESULTS)/random_starts_scale1.json --images docs/images \
		--runs report/random_starts_scale1_runs.jsonl
	$(SEDS) study overshoot --model $(MODEL) --out report/overshoot
	cp report/overshoot/overshoot.json $(RESULTS)/overshoot.json
	$(SEDS) sweep --data synthetic --components 5 10 15 25 35 --bounds none 1e-3 1e-2 \
		--restarts 1 --quiet --out $(RESULTS)/sweep.jsonl
	$(SEDS) jerk-spikes --data synthetic --png report/jerk_spikes.png \
		--json $(RESULTS)/jerk_spikes.json
	$(SEDS) study jerk-map --model $(MODEL) --out report/jerk_map
	cp report/jerk_map/jerk_map.json $(RESULTS)/jerk_map.json
	$(SEDS) bench training --breakdown --json $(RESULTS)/bench_training.json
	$(SEDS) bench seds --json $(RESULTS)/bench_seds.json
	$(SEDS) bench quatds --components 2 4 6 --json $(RESULTS)/bench_quatds.json
	$(SEDS) bench dynamics --json $(RESULTS)/bench_dynamics.json
	$(SEDS) bench esp --json $(RESULTS)/bench_esp_7dof.json
	$(SEDS) bench esp --n-dof 5 --json $(RESULTS)/bench_esp_5dof.json
	$(SEDS) bench mapping --repeats 7 --autodiff --json $(RESULTS)/bench_mapping_5dof_4.json
	$(SEDS) bench mapping --repeats 7 --max-order 3 --json $(RESULTS)/bench_mapping_5dof_3.json
	$(SEDS) bench mapping --repeats 7 --n-dof 7 --json $(RESULTS)/bench_mapping_7dof_4.json
	$(SEDS) bench mapping --repeats 7 --n-dof 7 --max-order 3 \
		--json $(RESULTS)/bench_mapping_7dof_3.json
	$(SEDS) bench mapping --repeats 7 --n-dof 7 --task pose \
		--json $(RESULTS)/bench_mapping_7dof_pose_4.json
	$(SEDS) bench reaching --model $(MODEL) --json $(RESULTS)/bench_reaching.json
	$(SEDS) results --dir $(RESULTS) --out docs/results.md

# A fresh seed each time (printed, and kept in each summary's command line): the same
# commands as the random-start studies of docs/results.md on starts they never drew.
UNSEEN_N ?= 200
unseen: venv
	test -f $(MODEL) || $(SEDS) demo --out report
	mkdir -p report/unseen
	seed=$${SEED:-$$(od -An -N4 -tu4 /dev/urandom | tr -d ' ')}; echo "seed $$seed"; \
	for scale in 5 2 1; do \
		$(SEDS) random-starts --model $(MODEL) --scale $$scale -n $(UNSEEN_N) --n-jobs 2 \
			--seed $$seed --out report/unseen/scale$$scale.json --images report/unseen \
			|| status=1; \
	done; \
	$(SEDS) random-starts --model $(MODEL) --scale 5 -n $(UNSEEN_N) --n-jobs 2 --seed $$seed \
		--max-acceleration 10 --max-jerk 300 --out report/unseen/bounded_scale5.json \
		--images report/unseen || status=1; \
	exit $${status:-0}

clean:
	rm -rf $(VENV) report build *.egg-info
