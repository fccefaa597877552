"""The messages: their fields in wire order, SI units in the names, defaults for what older peers lack."""

from tdpc_net.messages import (BackwardPacket, DeviceForce, DeviceState, ForwardPacket, OperatorDisplay, OperatorIntent,
                               RobotCommand, RobotState)


def test_the_fields_are_those_of_docs_design_in_wire_order():
    assert ForwardPacket._fields == ("n", "v_m_mps", "v_pc_mps", "E_in_J", "u_sqrtW")
    assert BackwardPacket._fields == ("n", "f_s_N", "v_s_mps", "prev_applied_n", "prev_v_sd_mps", "E_s_J",
                                      "E_s_cont_J", "E_in_J", "prev_v_sqrtW", "E_out_J", "x_s_m")
    # the device's and the operator's (docs/devices.md, docs/wire.md)
    assert DeviceState._fields == ("x_m_m", "v_m_mps", "f_h_N", "applied_n")
    assert DeviceForce._fields == ("n", "f_m_N", "safe")
    assert OperatorIntent._fields == ("x_cmd_m", "v_cmd_mps", "stamp_ns")
    assert OperatorDisplay._fields == ("n", "f_m_N", "x_m_m", "x_s_m", "W_J", "x_cmd_m")
    assert RobotState._fields == ("x_s_m", "v_s_mps", "f_s_N", "impulse_Ns", "applied_n", "contact", "work_J")
    assert RobotCommand._fields == ("n", "v_sd_mps", "safe", "allowance_J")


def test_every_physical_field_says_its_unit():
    units = ("_mps", "_N", "_J", "_sqrtW", "_m", "_ns", "_Ns")
    for packet in (ForwardPacket, BackwardPacket, DeviceState, DeviceForce, OperatorIntent, OperatorDisplay,
                   RobotState, RobotCommand):
        for name in packet._fields:
            assert name in ("n", "prev_applied_n", "applied_n", "safe", "contact") or name.endswith(units), \
                (packet.__name__, name)


def test_the_energies_and_waves_default_to_zero_for_controllers_that_send_none():
    f = ForwardPacket(3, 0.1, 0.02)
    assert (f.E_in_J, f.u_sqrtW) == (0.0, 0.0)
    b = BackwardPacket(3, 0.5, 0.1, 2, 0.09, 1e-3, 2e-3)
    assert (b.E_in_J, b.prev_v_sqrtW, b.E_out_J) == (0.0, 0.0, 0.0)


def test_a_robot_s_work_and_its_allowance_are_none_where_not_reported():
    assert RobotState(0.0, 0.0, 0.0, 0.0, -1, False).work_J is None         # the slave books v_sd·ΔI
    assert RobotCommand(1, 0.0).allowance_J is None                          # no guard asked
