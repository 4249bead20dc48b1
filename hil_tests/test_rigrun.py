"""`aea_hil.process.AeaRun`, the campaign's launcher, on a run that cannot start: the error names
aea run's exit status and its one-line complaint, and no process is left behind."""

import pytest

from aea_hil.process import AeaRun, RigRunError


def test_a_run_that_cannot_start_fails_with_aea_runs_own_line(aea_bin, tmp_path):
    run = AeaRun(aea_bin, tmp_path / "out", scenario=tmp_path / "missing.toml", mode="realtime", until_s=160.0,
                 keep_going=True, bitrate=500_000, rt_priority=0)
    with pytest.raises(RigRunError, match=r"aea run exited with 2: .*missing\.toml"):
        run.start(timeout_s=30.0)
    assert run.p.poll() == 2
