"""The Table II bench with a learned checkpoint: --checkpoint, TCP tracking error, per-trial resume."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from namo_bt.control.policy import DEFAULT_CHECKPOINT

BENCH = Path(__file__).resolve().parents[1] / "tools" / "bench_pushing.py"
ABLATION = DEFAULT_CHECKPOINT.with_name("wbc_gru_rho0.pt")


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_pushing", BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_pushing"] = module          # dataclasses look their module up while being built
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop("bench_pushing", None)


def test_checkpoint_option_is_validated(bench, tmp_path, capsys):
    assert bench.main(["--controller", "analytic", "--checkpoint", str(ABLATION), "--out", str(tmp_path)]) == 2
    assert "only applies to --controller learned" in capsys.readouterr().err
    assert bench.main(["--controller", "learned", "--checkpoint", str(tmp_path / "none.pt"),
                       "--out", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err


def test_rho0_checkpoint_runs_a_trial_reports_tcp_error_and_resumes_per_trial(bench, tmp_path):
    args = ["--controller", "learned", "--checkpoint", str(ABLATION), "--methods", "lcr", "--settings", "0 deg",
            "--out", str(tmp_path)]
    assert bench.main([*args, "--trials", "1"]) == 0
    first = json.loads((tmp_path / "results.json").read_text())["0 deg|lcr"]
    assert first["trials"] == 1 and first["successes"] == 1
    stats = first["tcp"][0]
    assert stats["steps"] > 50                                  # contact + push phases at 50 Hz
    assert 0.0 < stats["cross_median"] <= stats["cross_p95"] < 0.5
    assert stats["norm_median"] >= stats["cross_median"]
    table = (tmp_path / "table.md").read_text()
    assert "TCP err med / p95 (cm)" in table and "wbc_gru_rho0.pt" in table
    assert bench.main([*args, "--trials", "2", "--resume"]) == 0
    second = json.loads((tmp_path / "results.json").read_text())["0 deg|lcr"]
    assert [o["trial"] for o in second["outcomes"]] == [0, 1]   # trial 0 kept, only trial 1 run
    assert second["outcomes"][0] == first["outcomes"][0]
    assert bench.main(["--methods", "lcr", "--compare", f"rho=0={tmp_path}", "--out", str(tmp_path / "cmp")]) == 0
    combined = (tmp_path / "cmp" / "comparison.md").read_text()
    assert "rho=0 TCP err med / p95 (cm)" in combined and (tmp_path / "cmp" / "comparison.png").is_file()
    assert bench.main(["--compare", f"x={tmp_path / 'missing'}", "--out", str(tmp_path / "cmp")]) == 2

