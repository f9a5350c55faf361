"""Run a campaign from Python: what ``crowdplan bench FILE --out DIR`` does.

Run from the repository root: ``python docs/examples/campaign.py``.
"""

from __future__ import annotations

from crowdplan.bench import load_experiment, run_bench

if __name__ == "__main__":  # the process pool's workers import this module: guard the work
    campaign = load_experiment("examples/bench_station.toml")  # validated before any run
    print(
        f"{campaign.name}: {len(campaign.experiments())} experiments, {len(campaign.runs())} runs"
    )
    report = run_bench("examples/bench_station.toml", "bench-station", workers=2, progress=False)
    print(f"{report.new_runs} new of {report.runs} runs; database {report.database}")
    print(report.table.splitlines()[0])
