"""The rollout engine's settings: defaults chosen from the cores this process may use."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from when2ask_manip.engine import EngineConfig, available_cores


def test_the_defaults_follow_the_cores_available():
    config = EngineConfig()
    assert config.workers == config.torch_threads == available_cores() >= 1
    assert config.to_dict()["torch_threads"] == available_cores()  # recorded in every result


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no CPU affinity here")
def test_a_process_pinned_to_one_core_gets_one_worker_and_one_thread():
    # A container or `taskset` narrows the affinity; os.cpu_count() would still say all cores.
    code = ("from when2ask_manip.engine import EngineConfig; c = EngineConfig(); "
            "print(c.workers, c.torch_threads)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, preexec_fn=lambda: os.sched_setaffinity(0, {0}))
    assert out.stdout.split() == ["1", "1"]


def test_bad_counts_are_refused_by_name():
    with pytest.raises(ValueError, match="torch_threads=0 is not allowed"):
        EngineConfig(torch_threads=0)
    with pytest.raises(ValueError, match="workers=-1 is not allowed"):
        EngineConfig(workers=-1)
