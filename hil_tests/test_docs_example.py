import pytest


@pytest.mark.aea_rig(scenario="scenarios/paper.toml", mode="realtime", until_s=170)
def test_lost_generator_status_degrades_the_ems_until_it_returns(rig):
    rig.inject("bus_drop", message="EPGS_Status", duration_s=1.0)
    lost = rig.wait_for("EMS_Status.DegradedGen", value=1, timeout_s=1.0)
    rig.wait_for("EMS_Status.DegradedGen", value=0, timeout_s=3.0, since_s=lost.t_s)
    rig.stop()
    assert rig.summary()["critical_loads_shed"] == 0
