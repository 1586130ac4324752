"""A run kept in memory gives back what the log reader reads of the same run's MCAP file."""

from __future__ import annotations

import numpy as np

from orchestrator.cosim.run import run_scenario
from orchestrator.cosim.scenario import load_scenario
from orchestrator.log.reader import read_run
from orchestrator.report.metrics import compute_metrics
from tests.orchestrator.conftest import short_scenario


def test_a_run_kept_in_memory_has_the_topics_and_metrics_of_its_log(built_fmus, tmp_path):
    scenario = load_scenario(short_scenario(tmp_path, "paper-6dof", built_fmus, stop_time_s=0.25))
    logged = read_run(run_scenario(scenario, tmp_path / "run.mcap").mcap_path)
    memory = run_scenario(scenario, None)
    assert memory.mcap_path is None and memory.error is None
    data = memory.run_data
    assert set(data.topics) == set(logged.topics)
    for topic, fields in logged.topics.items():
        assert set(data.topics[topic]) == set(fields), topic
        for name, values in fields.items():
            np.testing.assert_array_equal(
                data.topics[topic][name], values, err_msg=f"{topic} {name}"
            )
    a, b = compute_metrics(logged), compute_metrics(data)
    for metrics in (a, b):
        metrics.pop("components")
    assert a == b


def test_a_failing_run_kept_in_memory_returns_its_error_and_what_ran(built_fmus, tmp_path):
    scenario = load_scenario(
        short_scenario(tmp_path, "paper-6dof-literal", built_fmus, stop_time_s=0.2)
    )
    result = run_scenario(scenario, None)
    assert "fmi2DoStep failed at t = 0.073500 s" in str(result.error)
    metrics = compute_metrics(result.run_data)
    assert metrics["outcome"]["status"] == "failed" and 0.07 < metrics["duration_s"] < 0.074
