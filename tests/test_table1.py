import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tdpc_net.controllers.table1 import NO_CASE, OBSERVE_ONLY, PRINTED, RYU, UNMATCHED, WITH_DERIVATIVE, alphas, table1

DT = 0.01
VARIANTS = ("tdpa", "ptdpc", "ptdpc-deriv")
#: the rows each controller of the Table I family uses (tdpc_net/controllers/registry.py)
ROWS = {"tdpa": RYU, "ptdpc": PRINTED, "ptdpc-deriv": WITH_DERIVATIVE, "none": OBSERVE_ONLY}


def run(variant, Wp, P_m, P_s):
    W = Wp + DT * (P_m + P_s)
    r = table1(ROWS[variant], W, Wp, P_m, P_s, DT)
    return W, r, W + r.E_m_J + r.E_s_J   # W⁺ the row leaves


@pytest.mark.parametrize("variant", VARIANTS)
def test_case_1_master_port_active(variant):
    W, r, Wplus = run(variant, 0.001, -0.5, 0.1)   # W = −0.003
    assert (r.case, r.E_s_J) == (1, 0.0)
    assert r.E_m_J == pytest.approx(0.003) and Wplus == pytest.approx(0.0, abs=1e-15)
    # α_m = −W/(ΔT v_m²) with v_m = 0.5
    a_m, a_s, guarded = alphas(r, 0.25, 1.0, DT, 0.0, 0.0)
    assert a_m == pytest.approx(0.003 / (DT * 0.25)) and a_s == 0.0 and not guarded


@pytest.mark.parametrize("variant", VARIANTS)
def test_case_2_slave_port_active(variant):
    W, r, Wplus = run(variant, 0.001, 0.1, -0.5)
    assert (r.case, r.E_m_J) == (2, 0.0)
    assert r.E_s_J == pytest.approx(0.003) and Wplus == pytest.approx(0.0, abs=1e-15)
    a_m, a_s, _ = alphas(r, 1.0, 0.04, DT, 0.0, 0.0)    # f̂ = 0.2 N
    assert a_s == pytest.approx(0.003 / (DT * 0.04))


@pytest.mark.parametrize("variant", VARIANTS)
def test_case_3_both_active_both_sums_negative(variant):
    W, r, Wplus = run(variant, 0.001, -0.2, -0.3)   # cm = −0.001, cs = −0.002
    assert r.case == 3
    assert r.E_m_J == pytest.approx(DT * 0.2)          # α_m = −P_m/v_m²
    assert r.E_s_J == pytest.approx(0.002)             # α_s = −cs/(ΔT f̂²)
    assert Wplus == pytest.approx(0.0, abs=1e-15)


def test_case_4_as_printed_and_as_ryu():
    # Wp = 0.003, P_m = −0.1, P_s = −0.5: cm = 0.002 ≥ 0, cs = −0.002 < 0, W = −0.003
    _, ryu, W_ryu = run("tdpa", 0.003, -0.1, -0.5)
    _, pap, W_pap = run("ptdpc", 0.003, -0.1, -0.5)
    assert ryu.case == pap.case == 4 and ryu.E_m_J == pap.E_m_J == 0.0
    assert ryu.E_s_J == pytest.approx(0.002)           # −cs
    assert pap.E_s_J == pytest.approx(0.001)           # −(Wp + ΔT(P_s − P_m))
    # neither returns W⁺ to 0: Ryu leaves ΔT·P_m, the printed row 2·ΔT·P_m
    assert W_ryu == pytest.approx(DT * -0.1) and W_pap == pytest.approx(2 * DT * -0.1)


def test_case_5_as_printed_and_as_ryu():
    _, ryu, W_ryu = run("tdpa", 0.003, -0.5, -0.1)
    _, pap, W_pap = run("ptdpc-deriv", 0.003, -0.5, -0.1)
    assert ryu.case == pap.case == 5 and ryu.E_s_J == pap.E_s_J == 0.0
    assert ryu.E_m_J == pytest.approx(0.002)           # −cm
    assert pap.E_m_J == pytest.approx(0.001)           # −(Wp + ΔT(P_m − P_s))
    assert W_ryu == pytest.approx(DT * -0.1) and W_pap == pytest.approx(2 * DT * -0.1)


def test_case_4_as_printed_can_ask_for_a_negative_alpha():
    # Wp = 0.002, P_m = −0.15, P_s = −0.3: Wp + ΔT(P_s − P_m) = +0.0005
    _, r, _ = run("ptdpc", 0.002, -0.15, -0.3)
    assert r.case == 4 and r.clipped and r.E_s_J == 0.0 and r.E_m_J == 0.0


def test_case_6_energy_derivative():
    # W ≥ 0 but falling: ΔW = ΔT(0.1 − 0.3) = −0.002; W⁺ is held at W⁺(n−1)
    W, r, Wplus = run("ptdpc-deriv", 0.01, 0.1, -0.3)
    assert W > 0 and r.case == 6
    assert r.E_s_J == pytest.approx(0.002) and Wplus == pytest.approx(0.01)
    for variant in ("tdpa", "ptdpc"):
        assert run(variant, 0.01, 0.1, -0.3)[1].case == NO_CASE
    # falling W with the master port outputting energy is not case 6
    assert run("ptdpc-deriv", 0.01, -0.1, -0.1)[1].case == NO_CASE


def test_no_matching_row_and_observe_only():
    # a carried debt with both ports taking energy in: W < 0, no row applies
    _, r, _ = run("ptdpc-deriv", -0.01, 0.1, 0.1)
    assert (r.case, r.E_m_J, r.E_s_J) == (UNMATCHED, 0.0, 0.0)
    _, r, _ = run("none", 0.001, -0.5, 0.1)
    assert (r.case, r.E_m_J, r.E_s_J) == (UNMATCHED, 0.0, 0.0)
    _, r, _ = run("none", 0.01, 0.1, -0.3)
    assert r.case == NO_CASE


def test_guards_veto_the_port_and_carry_the_debt():
    _, r, _ = run("ptdpc", 0.001, 0.1, -0.5)   # case 2, slave port
    a_m, a_s, guarded = alphas(r, 1.0, 1e-8, DT, eps_v2=0.0, eps_f2=1e-6)
    assert (a_m, a_s, guarded) == (0.0, 0.0, True)
    a_m, a_s, guarded = alphas(r, 1.0, 0.0, DT, eps_v2=0.0, eps_f2=0.0)   # exact 0 always vetoed
    assert (a_s, guarded) == (0.0, True)
    _, r, _ = run("ptdpc", 0.001, -0.5, 0.1)   # case 1, master port
    assert alphas(r, 1e-9, 1.0, DT, eps_v2=1e-8, eps_f2=0.0) == (0.0, 0.0, True)


finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=3000, deadline=None)
@given(variant=st.sampled_from(VARIANTS + ("none",)),
       Wp=st.floats(-1.0, 1.0, **finite), P_m=st.floats(-10.0, 10.0, **finite),
       P_s=st.floats(-10.0, 10.0, **finite), dt=st.sampled_from([0.01, 0.001]),
       v_m2=st.floats(0.0, 4.0, **finite), f2=st.floats(0.0, 4.0, **finite))
def test_alphas_never_negative_and_cases_1_to_3_restore_passivity(variant, Wp, P_m, P_s, dt, v_m2, f2):
    W = Wp + dt * (P_m + P_s)
    r = table1(ROWS[variant], W, Wp, P_m, P_s, dt)
    assert r.E_m_J >= 0.0 and r.E_s_J >= 0.0
    a_m, a_s, guarded = alphas(r, v_m2, f2, dt, eps_v2=1e-8, eps_f2=1e-6)
    assert a_m >= 0.0 and a_s >= 0.0
    assert math.isfinite(a_m) and math.isfinite(a_s)
    if r.case in (1, 2, 3):
        scale = abs(Wp) + dt * (abs(P_m) + abs(P_s))
        assert W + r.E_m_J + r.E_s_J >= -(1e-12 * scale + 1e-300)   # rounding (subnormals too)
        if not guarded:   # the α's, applied, dissipate exactly what the row asked
            assert dt * (a_m * v_m2 + a_s * f2) == pytest.approx(r.E_m_J + r.E_s_J, rel=1e-9, abs=1e-18)
    if r.case == 6:
        assert W + r.E_s_J == pytest.approx(Wp, rel=1e-9, abs=1e-15)
