"""The shared experiment stages on the twin: recording, scoring, Table 3 and its table."""

import numpy as np
import pytest

from piezotrack.analysis.metrics import share_at_limits, tracking_errors
from piezotrack.errors import EnvelopeError
from piezotrack.experiments import paper, stages
from piezotrack.trajectories.excitation import record_excitation
from piezotrack.twin import TwinPlant


class Offset:
    """A toy method: plays the desired trajectory shifted by ``offset_um``; refuses like a learned one."""

    def __init__(self, offset_um, refuse=False):
        self.offset_um, self.refuse, self.calls = offset_um, refuse, []

    def track(self, plant, desired, *, allow_extrapolation=False):
        self.calls.append(allow_extrapolation)
        if self.refuse and not allow_extrapolation:
            raise EnvelopeError("outside", problems=["|velocity| too high"])
        yd = desired["desired"]
        return plant.run(yd + self.offset_um).with_signals(desired=yd)


@pytest.fixture
def plant():
    p = TwinPlant()
    p.reset(0)
    return p


def test_record_excitation_names_every_recording_once(plant):
    recs = record_excitation(plant, 3, 0.2, seed=1, batch=2)
    assert [r.name for r in recs] == ["excite0", "excite1", "excite2"]
    assert all({"reference", "actual", "true"} <= set(r.signals) for r in recs)
    assert not np.array_equal(recs[0]["reference"], recs[1]["reference"])


def test_score_of_pid_is_the_tracking_error_after_the_skip_and_before_the_tail(plant):
    desired = stages.sine_desired(50.0, 1 / plant.dt, 2)
    s = stages.score(None, plant, desired, skip_s=0.1)
    yd = desired["desired"]
    end = yd.size - int(round(stages.TAIL_S / plant.dt))
    assert s.end == end
    expected = tracking_errors(yd[:end], s.run["actual"][:end], dt=plant.dt, skip_s=0.1)
    assert s.errors == expected
    assert s.true_errors.erms_um != s.errors.erms_um  # the true position has no sensor noise


def test_score_notes_an_extrapolation_only_when_asked(plant):
    desired = stages.sine_desired(50.0, 1 / plant.dt, 2)
    with pytest.raises(EnvelopeError):
        stages.score(Offset(0.0, refuse=True), plant, desired, skip_s=0.1)
    notes = []
    method = Offset(0.0, refuse=True)
    stages.score(method, plant, desired, skip_s=0.1, notes=notes, what="toy at 50 rad/s")
    assert method.calls == [False, True]
    assert notes == [
        "toy at 50 rad/s: outside its training envelope, compensated anyway (extrapolating): |velocity| too high."
    ]


def test_score_notes_a_run_whose_voltage_sits_at_a_limit():
    # with the amplifier capped at 100 V the reference twin cannot reach the top of the 0-60 um sine
    capped = TwinPlant(TwinPlant().config.replace(amplifier={"v_max": 100.0}))
    capped.reset(0)
    desired = stages.sine_desired(15.0, 1 / capped.dt, 2)
    notes = []
    s = stages.score(Offset(0.0), capped, desired, skip_s=2 * np.pi / 15.0, notes=notes, what="toy at 15 rad/s")
    k = int(round(s.skip_s / capped.dt))
    share = share_at_limits(s.run["voltage"][k : s.end], *capped.config.voltage_range())
    assert share > 0.05 and np.isclose(share, np.mean(s.run["voltage"][k : s.end] >= 100.0 - 1e-6))
    assert notes == [
        f"toy at 15 rad/s: the commanded voltage sat at the loop's limit (-30 or 100 V) for {share:.0%} "
        "of the scored time; there the stage cannot follow the trajectory, so that part of the error "
        "is the stage's reach, not the method's."
    ]


def test_score_notes_nothing_where_the_voltage_stays_inside_its_limits(plant):
    notes = []
    s = stages.score(
        Offset(0.0), plant, stages.sine_desired(15.0, 1 / plant.dt, 2), skip_s=2 * np.pi / 15.0, notes=notes
    )
    assert notes == [] and s.run["voltage"].max() < 150.0


def test_sine_tests_put_pid_and_each_method_in_the_paper_order(plant):
    tests = stages.sine_tests(plant, {"Toy": Offset(1.0)}, periods=2, omegas=(15.0, 50.0), order=("Toy", "PID"))
    assert list(tests) == [15.0, 50.0]
    for w, test in tests.items():
        assert list(test.errors) == ["Toy", "PID"]
        assert test.skip_s == pytest.approx(2 * np.pi / w)
        # a 1 um offset adds about 1 um to the mean error of the measured output
        assert test.errors["Toy"].erms_um > test.errors["PID"].erms_um
    assert tests[50.0].errors["PID"].erms_um == pytest.approx(paper.TABLE3[50.0]["PID"][1], rel=0.05)


def test_table3_markdown_stands_the_paper_beside_the_measured(plant):
    tests = stages.sine_tests(plant, {}, periods=2, omegas=(5.0,))
    table = stages.table3_markdown(tests, ["PID"], unit="um")
    header, _, row = table.splitlines()
    assert "erms (um)" in header
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[:2] == ["5", "PID"]
    assert float(cells[3]) == pytest.approx(tests[5.0].errors["PID"].erms_um, abs=1e-4)
    e = tests[5.0].errors["PID"]
    assert float(cells[4]) == pytest.approx(e.eaver_ratio_of_means_percent, abs=0.01)
    assert float(cells[5]) == pytest.approx(e.eaver_percent, abs=0.01)
    assert float(cells[4]) < float(cells[5])  # the literal mean is dominated by samples near 0 um
    assert cells[7:] == ["0.5664", "0.3764", "1.22"]
