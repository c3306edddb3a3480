# The project's commands. Each one sets up whatever is missing first (idempotent).
.PHONY: setup test demo bench lint experiments clean

setup:
	@bash scripts/bootstrap.sh

test:
	@bash scripts/run.sh pytest

# make demo ROWS=6: the full G1 head (rows of 4 whiskers, 1..6); ROWS unset: the demo's default.
demo:
	@bash scripts/run.sh demo $(if $(ROWS),--rows $(ROWS))

bench:
	@bash scripts/run.sh bench

lint:
	@bash scripts/run.sh ruff check src test bench scripts docs conftest.py
	@bash scripts/run.sh ruff format --check src test bench scripts docs conftest.py
	@bash scripts/run.sh python -m mypy -p whisker_common -p whisker_sim -p xy_stage -p whisker_perception -p whisker_bringup

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log

# The demo graph with the Foxglove viewer bridge beside it: in Foxglove, Open connection ->
# ws://localhost:8765 and import src/whisker_bringup/config/foxglove/live_demo.json (the bag goes
# to bags/view/).
.PHONY: view
view:
	@bash scripts/run.sh launcher demo --viewer --set recorder.output=bags/view/view_$$(date -u +%Y%m%d-%H%M%S)
