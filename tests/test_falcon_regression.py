"""The Falcon's numbers did not change when the model became any vehicle.

Every value below was recorded with ``lmpc-cvx reproduce`` before the general vehicle model
reached the controllers (the LMPC on DAQP, the NMPC on IPOPT): the MSE of each axis, the largest
thrust and the final state of the paper's closed-loop runs. Tables I-II print four digits; the
tolerance 1e-9 (relative) is far tighter, so any change of the formulation, the certification or
the integrator fails here, while it leaves room for the last-bit differences of BLAS builds
between machines (on the machine that recorded them the runs are bitwise identical).
"""

from __future__ import annotations

import pytest

from lmpc_cvx import run_scenario

#: (scenario, controller) -> ((mse x, mse y, mse psi), max |thrust|, final state)
RECORDED = {
    ("paper-case1", "backstepping"): (
        (0.01014886507415409, 0.012587416492488906, 0.051054432919209955),
        196.78591128916779,
        (
            9.744596576325046,
            -0.3184006343872853,
            -0.7670343793407226,
            0.6949360219112957,
            0.0031570692730196305,
            0.05122206999710996,
        ),
    ),
    ("paper-case1-disturbed", "backstepping"): (
        (0.04183030864454814, 0.029695213544047482, 0.32066901305595213),
        295.9946799767284,
        (
            9.605377450104957,
            -0.08891486691248507,
            -0.3365524377912214,
            0.7356639060409444,
            -0.24124087789217963,
            0.35103555520933594,
        ),
    ),
    ("paper-case1-disturbed", "lmpc"): (
        (0.0035270582991022317, 0.0006014955261255433, 0.01895067889580469),
        500.0,
        (
            9.755911138818144,
            -0.3182172878186883,
            -0.7622962904746939,
            0.6860092516255353,
            0.005800579566455669,
            0.09077517556667164,
        ),
    ),
    ("paper-case1-disturbed", "nmpc"): (
        (0.003527829274643983, 0.0005994150249152574, 0.018438774458306065),
        499.9999998855158,
        (
            9.755914031306984,
            -0.3182204159318499,
            -0.7623432336221909,
            0.6860089214815098,
            0.005835767749647944,
            0.09081972616902502,
        ),
    ),
    ("paper-case1", "lmpc"): (
        (0.0033449450287170923, 0.0004978613807845244, 0.01805259300310008),
        500.0,
        (
            9.750102047158217,
            -0.3197555511377014,
            -0.760953060430877,
            0.6867657698646102,
            0.003552579865716288,
            0.09309468821356309,
        ),
    ),
    ("paper-case2", "backstepping"): (
        (0.031997254079402716, 0.0033248100273513526, 0.3468844985024158),
        459.48002289984396,
        (
            -0.8444157210028078,
            0.8978202467348372,
            0.3692867039318873,
            0.32153322056206635,
            0.001344421006409745,
            -0.37731783825109266,
        ),
    ),
    ("paper-case2-disturbed", "backstepping"): (
        (0.14825612191123685, 0.09774966111321186, 1.0080522633866806),
        471.8123022079968,
        (
            -1.2090474309263366,
            0.8314930490884982,
            1.4885022346220158,
            0.3092857036256903,
            -0.29042440314162155,
            -0.09479001398406203,
        ),
    ),
    ("paper-case2-disturbed", "lmpc"): (
        (0.005142395314440714, 0.0003157120692265736, 0.24646323462550312),
        500.0,
        (
            -0.8163627128059007,
            0.8943825953633106,
            0.40144705894955235,
            0.3202885892487143,
            -0.015812132185858186,
            -0.4344329597267157,
        ),
    ),
    ("paper-case2-disturbed", "nmpc"): (
        (0.005145502137366332, 0.00031909062941666127, 0.24411757603542697),
        499.9999999454494,
        (
            -0.8163617722045269,
            0.8943808464583495,
            0.4014723776524892,
            0.3203049313885264,
            -0.015808474371319048,
            -0.43458056833701125,
        ),
    ),
    ("paper-case2", "lmpc"): (
        (0.004464920598595994, 0.00025773973918978153, 0.21628969585348037),
        500.0,
        (
            -0.8178908585004666,
            0.8872721183841591,
            0.3742876173024975,
            0.3181021329390946,
            -0.004007406838330687,
            -0.3854954828402609,
        ),
    ),
}

RTOL = 1e-9


@pytest.mark.parametrize(("name", "controller"), sorted(RECORDED))
def test_falcon_runs_are_the_recorded_ones(name: str, controller: str) -> None:
    options = {}
    if controller == "lmpc":
        pytest.importorskip("daqp", reason="the recorded LMPC runs used DAQP (pip install 'lmpc-cvx[daqp]')")
        options = {"backend": "daqp"}
    if controller == "nmpc":
        pytest.importorskip("casadi", reason="the NMPC needs CasADi (pip install 'lmpc-cvx[nmpc]')")
    mse, max_thrust, x_end = RECORDED[(name, controller)]
    result = run_scenario(name, controller, **options)
    assert (result.mse["x"], result.mse["y"], result.mse["psi"]) == pytest.approx(mse, rel=RTOL, abs=0.0)
    assert result.max_abs_thrust == pytest.approx(max_thrust, rel=RTOL)
    assert tuple(result.x[-1]) == pytest.approx(x_end, rel=RTOL, abs=1e-12)
