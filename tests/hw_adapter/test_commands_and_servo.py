import numpy as np
import pytest

from hw_adapter.commands import PmacCommandError, Session, execute
from hw_adapter.servo import ServoCore


@pytest.fixture(scope="module")
def core():
    return ServoCore()


def run(core, line, session=None):
    return execute(line, session or Session(), core)


def test_identity_and_variable_queries_answer_like_a_turbo_pmac(core):
    assert run(core, "i6=1 i3=2 ver") == ["1.947"]
    assert run(core, "cid") == ["602413"]
    assert run(core, "i20 i21 i22 i23") == ["$78400", "$0", "$0", "$0"]
    assert run(core, "i10") == ["3713707"]
    assert run(core, "i169") == ["20480"]
    assert run(core, "P1..3=2.5 p1..3") == ["2.5", "2.5", "2.5"]
    core.advance(25)
    assert run(core, "m0") == ["25"]  # M0: the servo cycle counter


def test_modal_motor_addressing_and_run_together_commands(core):
    s = Session()
    out = run(core, "#1P#2P", s)
    assert len(out) == 2 and s.motor == 2
    assert run(core, "P", s) == [out[1]]  # #2 is still addressed


def test_unknown_commands_and_bad_numbers_give_controller_error_codes(core):
    with pytest.raises(PmacCommandError) as info:
        run(core, "#1P nonsense")
    assert info.value.code == 3 and str(info.value).startswith("ERR003")
    with pytest.raises(PmacCommandError, match="ERR005"):
        run(core, "#9P")
    with pytest.raises(PmacCommandError, match="ERR005"):
        run(core, "i169=40000")


def test_open_loop_output_sets_the_dac_and_status_bits_and_kill_clears_them():
    core = ServoCore()
    run(core, "#3O50")
    m = core.motors[2]
    assert m.mode == "open" and m.dac == 10240
    status = int(run(core, "#3?")[0][:6], 16)
    assert status & (1 << 19) and status & (1 << 18)  # amplifier enabled, open loop
    run(core, "#3O150")
    assert m.dac == 20480  # clamped at Ixx69
    run(core, "#3K")
    assert m.mode == "killed" and m.dac == 0 and not int(run(core, "#3?")[0][:6], 16) & (1 << 19)
    run(core, "#1O10#2O10\x0b")  # Ctrl-K inside a line kills all
    assert all(mm.mode == "killed" for mm in core.motors)


def test_servo_core_is_deterministic_and_braked_motors_hold_the_platform():
    a, b = ServoCore(), ServoCore()
    for core in (a, b):
        execute("#1O5#2O-5", Session(), core)
        core.advance(200)
    assert np.array_equal(a._counts, b._counts)
    assert np.array_equal(a.plant.y, b.plant.y)
    still = ServoCore()
    still.advance(500)  # killed motors with brakes: the platform stays put
    np.testing.assert_allclose(still.plant.pose, ServoCore().plant.pose, atol=1e-9)


def test_amplifier_fault_kills_the_motor_and_sets_its_status_bit():
    core = ServoCore()
    execute("#4O20", Session(), core)
    core.inject_amplifier_fault(4)
    word2 = int(execute("#4?", Session(), core)[0][6:], 16)
    assert core.motors[3].mode == "killed" and word2 & (1 << 3)
    execute("#4O20", Session(), core)
    assert core.motors[3].mode == "killed"  # stays off until $$$


def test_card_identity_is_configurable_for_controllers_whose_cid_differs():
    assert execute("cid", Session(), ServoCore(cid=603382)) == ["603382"]
