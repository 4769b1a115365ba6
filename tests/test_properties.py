"""Property-based tests (hypothesis) of the LMPC, its QPs, the backends and the model.

Properties (each over random trajectories, times, states, weights and options):

1. the LMPC's QP is always feasible: its warm start satisfies every constraint and
   Clarabel solves it to OPTIMAL;
2. the applied thrust of ``LMPC.control`` is inside the box exactly and satisfies the
   contraction constraint (12e), recomputed independently, for every native backend;
3. every native backend's first thrust agrees with Clarabel at eps 1e-10 on the same QP
   within the tolerance table of ``tests/test_lmpc.py``, for QPs with a bounded warm start
   and cond(H) <= 1e4 (see the preconditions there); ProxQP's is right or refused as
   primal infeasible (the pinned ``PROXQP_*`` cases: a refusal is a certified fallback);
4. the analytic discrete Jacobians match central finite differences (both integrators);
5. shifting the heading by ``2 pi k`` changes neither the backstepping law, the QP and
   its first thrust, nor the applied thrust.

The runs are deterministic: every test uses :data:`DETERMINISTIC` (``derandomize=True``,
no example database), so CI sees the same examples each time (hypothesis derives them
from the test function's source: editing a test changes its examples).

Counterexamples found by longer random runs are pinned at the end of the module as strict
xfails (``test_known_counterexample_*``), each with its diagnosis in the reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, event, given, settings
from hypothesis import strategies as st

import solvers
from lmpc_cvx import AssumptionViolationError, Backstepping, FalconModel, Trajectory, augmented_reference
from lmpc_cvx.control.certify import CONTRACTION_RTOL
from lmpc_cvx.control.lmpc import LMPC
from lmpc_cvx.formulation import condensed_qp
from lmpc_cvx.model import NU, NX, wrap_angle

# The per-backend tolerance table lives with the deterministic agreement test; import it
# rather than copy it so that the two tests can never disagree on what "agree" means.
from .tolerances import DEFAULT_THRUST_ATOL, THRUST_ATOL

#: Local (not loaded globally, so other hypothesis tests in the session are untouched):
#: derandomized, no database, no deadline (a solve's first call includes solver setup).
DETERMINISTIC = settings(derandomize=True, database=None, deadline=None, print_blob=True)

MODEL = FalconModel()
NATIVE_BACKENDS = [b for b in solvers.available_backends() if not b.startswith("cvxpy")]
#: Backends documented (tests/tolerances.py, UNRELIABLE) to stop now and then with
#: NUMERICAL_ERROR on feasible QPs (HiGHS issue 768).
UNRELIABLE = ("highs",)
#: t + horizon * dt never exceeds this (waypoint splines must cover it, not extrapolate)
T_MAX, HORIZON_MAX, DT_MAX = 30.0, 8, 0.2
T_END = T_MAX + HORIZON_MAX * DT_MAX + 0.5


def _native(name: str) -> Any:
    return pytest.param(name, id=name)


# --------------------------------------------------------------------------- strategies
def _f(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def _vec(n: int, lo: float, hi: float) -> st.SearchStrategy[tuple[float, ...]]:
    return st.tuples(*([_f(lo, hi)] * n))


@st.composite
def trajectory_specs(draw: st.DrawFn) -> tuple:
    """A trajectory as a printable spec; :func:`make_trajectory` builds it.

    All kinds satisfy Assumption 1 (``||p'(t)|| > 0``) by construction, except the
    waypoint splines, whose speed is checked (and the example rejected below 0.05 m/s).
    """
    kind = draw(st.sampled_from(["paper-sine", "paper-eight", "sine", "eight", "circle", "waypoints"]))
    if kind in ("paper-sine", "paper-eight"):
        return (kind,)
    if kind == "sine":  # speed > 0 keeps x_d' > 0
        return (kind, draw(_f(0.1, 1.5)), draw(_f(0.0, 3.0)), draw(_f(0.05, 1.5)))
    if kind == "eight":  # x_d' and y_d' never vanish together for a, w > 0
        return (kind, draw(_f(0.5, 4.0)), draw(_f(0.05, 1.0)))
    if kind == "circle":  # speed radius * |rate| > 0
        rate = draw(_f(0.05, 0.6)) * draw(st.sampled_from([-1.0, 1.0]))
        return (kind, draw(_vec(2, -5.0, 5.0)), draw(_f(0.5, 5.0)), rate, draw(_f(-np.pi, np.pi)))
    # waypoints: progress along a random direction at speed v, with bounded jitter along
    # it and random cross-track offsets; times strictly increasing and covering [0, T_END]
    n = draw(st.integers(6, 12))
    base = np.linspace(-0.5, T_END, n)
    spacing = base[1] - base[0]
    jitter = np.array(draw(_vec(n, -0.3, 0.3))) * spacing
    times = base + jitter
    times[0], times[-1] = base[0], base[-1]
    v = draw(_f(0.2, 1.0))
    along = v * times + np.array(draw(_vec(n, -0.15, 0.15))) * v * spacing
    cross = np.array(draw(_vec(n, -2.0, 2.0)))
    theta = draw(_f(-np.pi, np.pi))
    c, s = np.cos(theta), np.sin(theta)
    xy = np.stack((c * along - s * cross, s * along + c * cross), axis=-1) + np.array(draw(_vec(2, -5.0, 5.0)))
    spec = ("waypoints", tuple(times.tolist()), tuple(map(tuple, xy.tolist())))
    try:
        v_min = make_trajectory(spec).check_speed(0.0, T_END)
    except AssumptionViolationError:  # the spline stops somewhere: not a valid reference
        v_min = 0.0
    assume(v_min > 0.05)  # Assumption 1, with margin
    return spec


def make_trajectory(spec: tuple) -> Trajectory:
    kind = spec[0]
    if kind == "paper-sine":
        return Trajectory.sine()
    if kind == "paper-eight":
        return Trajectory.figure_eight()
    if kind == "sine":
        return Trajectory.sine(speed=spec[1], amplitude=spec[2], omega=spec[3])
    if kind == "eight":
        return Trajectory.figure_eight(amplitude=spec[1], omega=spec[2])
    if kind == "circle":
        (cx, cy), rho, w, phi = spec[1:]

        def deriv(k: int):
            def fn(t):
                a = w * np.asarray(t, dtype=float) + phi + k * np.pi / 2  # d^k/dt^k of cos, sin
                out = rho * w**k * np.stack((np.cos(a), np.sin(a)), axis=-1)
                return out + (np.array([cx, cy]) if k == 0 else 0.0)

            return fn

        return Trajectory.from_callables(deriv(0), deriv(1), deriv(2), deriv(3), name="circle")
    if kind == "waypoints":
        return Trajectory.from_waypoints(np.array(spec[1]), np.array(spec[2]))
    raise AssertionError(spec)


@st.composite
def weights(draw: st.DrawFn, n: int, lo: float, hi: float, *, definite: bool) -> Any:
    """A random positive (semi)definite weight: a diagonal (vector) or, optionally, rotated.

    Diagonals are log-uniform in ``[lo, hi]``; for PSD weights some entries may be zero.
    The rotation is the orthogonal factor of a random matrix (always orthogonal, even
    for a singular draw); the result is symmetrized to remove the rounding of U D U^T.
    """
    d = 10.0 ** np.array(draw(_vec(n, np.log10(lo), np.log10(hi))))
    if not definite:
        d = d * np.array(draw(st.tuples(*([st.sampled_from([1.0, 1.0, 1.0, 0.0])] * n))))
    if not draw(st.booleans()):
        return tuple(d.tolist())
    U, _ = np.linalg.qr(np.array(draw(_vec(n * n, -1.0, 1.0))).reshape(n, n))
    M = (U * d) @ U.T
    return tuple(map(tuple, (0.5 * (M + M.T)).tolist()))


@dataclass(frozen=True)
class Case:
    """One LMPC configuration and measured state (printable, to reproduce a failure)."""

    traj: tuple
    t: float
    offset: tuple[float, float]  #: position minus the reference position at t
    psi: float
    nu: tuple[float, float, float]
    Q: Any = None
    R: Any = None
    P: Any = None
    Kp: Any = 1.0
    Kd: Any = 1.0
    u_max: Any = None
    horizon: int = 5
    dt: float = 0.1
    integrator: str = "euler"
    form: str = "condensed"

    def trajectory(self) -> Trajectory:
        return make_trajectory(self.traj)

    def state(self, trajectory: Trajectory | None = None) -> np.ndarray:
        traj = self.trajectory() if trajectory is None else trajectory
        p = traj.p(self.t)
        return np.array([p[0] + self.offset[0], p[1] + self.offset[1], self.psi, *self.nu])

    def lmpc(self, backend: Any, trajectory: Trajectory | None = None) -> LMPC:
        traj = self.trajectory() if trajectory is None else trajectory
        kwargs = {k: v for k, v in (("Q", self.Q), ("R", self.R), ("P", self.P)) if v is not None}
        return LMPC(
            MODEL,
            traj,
            backend=backend,
            Kp=self.Kp,
            Kd=self.Kd,
            u_max=self.u_max,
            horizon=self.horizon,
            dt=self.dt,
            integrator=self.integrator,
            form=self.form,
            **kwargs,
        )

    @property
    def u_max_vector(self) -> np.ndarray:
        return np.full(NU, MODEL.u_max) if self.u_max is None else np.asarray(self.u_max, dtype=float)


@st.composite
def cases(draw: st.DrawFn, *, random_u_max: bool = False) -> Case:
    """Trajectory, time, a state a few metres off the reference with any heading
    (|psi| <= 20 rad) and velocities up to 2 m/s and 1.5 rad/s, weights spanning orders
    of magnitude (Q, P >= 0 around the paper's 1e2..1e5; R > 0 around its 1e-4; Kp, Kd > 0
    around its 1), horizon, step, integrator and QP form."""
    return Case(
        traj=draw(trajectory_specs()),
        t=draw(_f(0.0, T_MAX)),
        offset=draw(_vec(2, -3.0, 3.0)),
        psi=draw(_f(-20.0, 20.0)),
        nu=(draw(_f(-2.0, 2.0)), draw(_f(-2.0, 2.0)), draw(_f(-1.5, 1.5))),
        Q=draw(weights(NX, 1e-2, 1e6, definite=False)),
        R=draw(weights(NU, 1e-6, 1e-1, definite=True)),
        P=draw(weights(NX, 1e-2, 1e6, definite=False)),
        Kp=draw(weights(3, 1e-1, 1e2, definite=True)),
        Kd=draw(weights(3, 1e-1, 1e2, definite=True)),
        u_max=draw(st.one_of(st.none(), _vec(NU, 50.0, 800.0))) if random_u_max else None,
        horizon=draw(st.integers(1, HORIZON_MAX)),
        dt=draw(_f(0.05, DT_MAX)),
        integrator=draw(st.sampled_from(["euler", "rk4"])),
        form=draw(st.sampled_from(["condensed", "sparse"])),
    )


def _qp_at(ctrl: LMPC, x: np.ndarray, t: float):
    ref = ctrl.reference(t)
    contraction, h_sat = ctrl.contraction_at(x, t, ref)
    lin = ctrl.linearization(x, ref)
    return ctrl.build(x, lin, contraction), lin, ref


def _accurate_clarabel() -> solvers.Backend:
    return solvers.get_backend("clarabel", eps_abs=1e-10, eps_rel=1e-10)


#: A warm start whose velocities exceed 5x the sampled box has diverged (see the pinned
#: ``euler-rollout-diverges``): the explicit integrators are unstable on the quadratic yaw
#: damping at large dt and |r|, and the prediction grows to 1e3 .. 1e300 or overflows.
WARM_START_VELOCITY_BOUND = 10.0


def _bounded_warm_start(ctrl: LMPC, x: np.ndarray, t: float):
    """``(ref, contraction, lin)`` when the warm start stays bounded, else None.

    ``LMPC.control`` itself reports an overflowing prediction as the fallback
    ``"prediction"``; the rollout may then raise (arithmetic or domain errors).
    """
    ref = ctrl.reference(t)
    contraction, _ = ctrl.contraction_at(x, t, ref)
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            lin = ctrl.linearization(x, ref)
    except (ArithmeticError, ValueError):
        return None
    v = lin.x_bar[:, 3:]
    if not (np.all(np.isfinite(v)) and np.abs(v).max() <= WARM_START_VELOCITY_BOUND):
        return None
    return ref, contraction, lin


# ------------------------------------------------------------ 1. the QP is always feasible
#: The warm start is feasible *exactly* in real arithmetic: its thrusts are h_sat clipped to
#: the box (so |w| <= 1; u_max / u_max is exactly 1 in IEEE arithmetic), its first thrust is
#: h_aux itself (so (12e) holds with equality), and its state deviations are zero (so the
#: sparse form's dynamics rows read B_k u_bar_k = B_k u_max w_k). What remains is rounding
#: of O(1) numbers: the (12e) row is normalized to unit norm and |w| <= 1, and the sparse
#: rows' entries are |B_k u| <= dt |M^-1 B| u_max < 5. So a residual of a few 1e-16 is
#: expected; 1e-9 is a loose bound that a genuinely infeasible point (residual >= O(1e-3)
#: for any real violation) could never meet.
WARM_START_RESIDUAL = 1e-9


def check_qp_feasible(case: Case) -> None:
    traj = case.trajectory()
    x = case.state(traj)
    ctrl = case.lmpc(_accurate_clarabel(), traj)
    qp, lin, _ = _qp_at(ctrl, x, case.t)
    z0 = ctrl.builder.initial_point(lin)
    assert qp.primal_residual(z0) <= WARM_START_RESIDUAL
    sol = ctrl.solver.solve(qp)
    assert sol.status.is_optimal, (sol.status, sol.message)
    # optimality against a known feasible point: never worse than the warm start
    f0, f = qp.objective(z0), qp.objective(sol.x)
    assert f <= f0 + 1e-7 * (1.0 + abs(f0)), (f, f0)


@settings(DETERMINISTIC, max_examples=60)
@given(case=cases(random_u_max=True))
def test_warm_start_is_feasible_and_clarabel_solves_the_qp(case: Case) -> None:
    check_qp_feasible(case)


# ---------------------------------------- 2. applied thrust: bounds exact, (12e) certified
@pytest.mark.parametrize("backend", [_native(b) for b in NATIVE_BACKENDS])
@settings(DETERMINISTIC, max_examples=25)
@given(case=cases(random_u_max=True))
def test_applied_thrust_is_bounded_and_contracting(backend: str, case: Case) -> None:
    assume(case.form == "condensed" or backend not in ("daqp", "proxqp"))  # dense-only: the condensed form only
    traj = case.trajectory()
    x = case.state(traj)
    thrust, _record = case.lmpc(backend, traj).control(case.t, x)
    u_max = case.u_max_vector
    assert thrust.shape == (NU,) and np.all(np.isfinite(thrust))
    assert np.all(np.abs(thrust) <= u_max), (thrust, u_max)  # exactly, no tolerance
    # (12e) recomputed independently of the controller's own Contraction
    h, g = Backstepping(MODEL, traj, Kp=case.Kp, Kd=case.Kd).auxiliary(x, case.t)
    h_sat = np.clip(h, -u_max, u_max)
    tol = CONTRACTION_RTOL * float(np.abs(g) @ u_max)
    assert float(g @ (thrust - h_sat)) <= tol, (float(g @ (thrust - h_sat)), tol)


# ------------------------------------------------ 3. backends agree with accurate Clarabel
def check_backends_agree(backend: str, case: Case) -> None:
    traj = case.trajectory()
    x = case.state(traj)
    ctrl = case.lmpc(_accurate_clarabel(), traj)
    qp, _, _ = _qp_at(ctrl, x, case.t)
    a = ctrl.solver.solve(qp)
    assert a.status.is_optimal, (a.status, a.message)
    b = solvers.get_backend(backend).solve(qp)
    if backend in UNRELIABLE and not b.status.is_usable:
        assume(False)  # documented occasional NUMERICAL_ERROR, only for these backends
    if backend == "proxqp" and b.status is solvers.Status.PRIMAL_INFEASIBLE:
        event("proxqp: refused as primal infeasible")  # right or refused: PROXQP_FALSE_INFEASIBLE
        assume(False)
    assert b.status.is_usable, (b.status, b.message)
    ua, ub = ctrl.builder.thrusts(a.x)[0], ctrl.builder.thrusts(b.x)[0]
    atol = THRUST_ATOL.get(backend, DEFAULT_THRUST_ATOL)
    np.testing.assert_allclose(ub, ua, rtol=0.0, atol=atol)


#: Preconditions of property 3. Each excludes a failure class that is reported and pinned
#: below as strict xfails; without them the property fails on ~2 % of the generated QPs,
#: mostly because the *reference* is wrong there, not the backend under test:
#:
#: (a) the warm start stays bounded (:func:`_bounded_warm_start`). Otherwise the QP's data
#:     reach 1e3 .. 1e30 and every solver, the reference included, fails or is off by
#:     >= 1e-3 N; the linearization refuses a diverged warm start (pinned:
#:     ``test_known_divergent_warm_start_is_refused_and_falls_back``).
#: (b) the QP is not ill-conditioned: cond(H) <= 1e4 for the condensed Hessian (the one of
#:     the thrusts alone, for either form). The tolerance table was measured on the paper's
#:     QPs, whose cond(H) is ~160; with R ~ 1e-6 and one Q or P entry >= 1e4 it reaches
#:     1e5 .. 1e7, where Clarabel at 1e-10 (stopping at a relative gap of 1e-10 of |f| ~ 1e4)
#:     is off by up to 0.09 N, and PIQP and OSQP by up to 0.1 N (pinned:
#:     ``*-vs-inaccurate-clarabel``, ``*-ill-conditioned``). 1/3 of the generated QPs exceed it.
#: (c) the reference is not refuted: if two of the active-set-accurate DAQP, ProxQP and
#:     HiGHS agree with each other to 1e-5 N but not with Clarabel at 1e-10 within its own
#:     table entry (1e-3 N), the reference is wrong (rare within (b): pinned
#:     ``daqp-vs-inaccurate-clarabel-sparse``, cond 131). Not circular for DAQP: a *second*
#:     solver must agree with it.
CONDITION_BOUND = 1e4
ARBITERS = ("daqp", "proxqp", "highs")
ARBITER_AGREEMENT = 1e-5  # N


def _condition_number(ctrl: LMPC, lin, contraction) -> float:
    H = condensed_qp(lin, ctrl.weights, ctrl.u_max, contraction).P_dense()
    eig = np.linalg.eigvalsh(H)
    return float(eig.max() / eig.min())


def _reference_refuted(ctrl: LMPC, qp: solvers.QP) -> bool:
    a = ctrl.solver.solve(qp)
    if not a.status.is_optimal:
        return False  # the property reports it
    u_ref = ctrl.builder.thrusts(a.x)[0]
    answers = []
    for name in ARBITERS:
        if name in NATIVE_BACKENDS:
            sol = solvers.get_backend(name).solve(qp)
            if sol.status.is_optimal:
                answers.append(ctrl.builder.thrusts(sol.x)[0])
    for i, u in enumerate(answers):
        for v in answers[i + 1 :]:
            agree = np.abs(u - v).max() <= ARBITER_AGREEMENT
            if agree and np.abs(u - u_ref).max() > THRUST_ATOL["clarabel"]:
                return True
    return False


@pytest.mark.parametrize("backend", [_native(b) for b in NATIVE_BACKENDS if b != "clarabel"])
@settings(DETERMINISTIC, max_examples=25)
@given(case=cases())  # u_max = 500 N: the tolerance table is in newtons at 500 N
def test_backends_agree_with_clarabel_on_random_qps(backend: str, case: Case) -> None:
    traj = case.trajectory()
    x = case.state(traj)
    ctrl = case.lmpc(_accurate_clarabel(), traj)
    warm = _bounded_warm_start(ctrl, x, case.t)
    assume(warm is not None)  # (a)
    _, contraction, lin = warm
    assume(_condition_number(ctrl, lin, contraction) <= CONDITION_BOUND)  # (b)
    assume(not _reference_refuted(ctrl, ctrl.build(x, lin, contraction)))  # (c)
    check_backends_agree(backend, case)


# ------------------------------------------------- 4. Jacobians vs central differences
FD_REL = 1e-6
#: |surge|, |sway|, |r| must stay this far from 0, where D(v) (|.|) has a kink
KINK = 1e-3


def _fd(fun, z: np.ndarray, scale: float, rel: float = 1e-6) -> np.ndarray:
    """Central differences with steps ``rel * max(scale, |z_j|)``.

    ``scale`` is the variable's natural size (1 for the state, u_max for thrusts): with
    a thrust step of 1e-6 N the rounding of x+ (~1e-16) over the step swamps the tiny
    dx+/dthrust (~dt 1e-3), a test artifact measured at ~1e-6 relative error.
    """
    cols = []
    for j in range(z.size):
        h = rel * max(scale, abs(z[j]))
        e = np.zeros_like(z)
        e[j] = h
        cols.append((fun(z + e) - fun(z - e)) / (2.0 * h))
    return np.stack(cols, axis=-1)


def _stage_states(x: np.ndarray, thrust: np.ndarray, dt: float, d: np.ndarray | None, integrator: str):
    """The states at which the step evaluates f (all of them must avoid the kinks)."""
    if integrator == "euler":
        return [x]
    k1 = MODEL.dynamics(x, thrust, d)
    x2 = x + 0.5 * dt * k1
    x3 = x + 0.5 * dt * MODEL.dynamics(x2, thrust, d)
    x4 = x + dt * MODEL.dynamics(x3, thrust, d)
    return [x, x2, x3, x4]


@settings(DETERMINISTIC, max_examples=150)
@given(
    xy=_vec(2, -10.0, 10.0),
    psi=_f(-20.0, 20.0),
    nu=st.tuples(_f(-2.0, 2.0), _f(-2.0, 2.0), _f(-1.5, 1.5)),
    thrust=_vec(NU, -500.0, 500.0),
    dt=_f(0.01, 0.2),
    disturbance=st.one_of(st.none(), _vec(3, -200.0, 200.0)),
    integrator=st.sampled_from(["euler", "rk4"]),
)
def test_step_jacobians_match_central_differences(xy, psi, nu, thrust, dt, disturbance, integrator) -> None:
    x = np.array([*xy, psi, *nu])
    u = np.array(thrust)
    d = None if disturbance is None else np.array(disturbance)
    for stage in _stage_states(x, u, dt, d, integrator):
        assume(np.all(np.abs(stage[3:]) > KINK))
    x_next, A, B = MODEL.step_jacobians(x, u, dt, d, integrator)
    np.testing.assert_allclose(x_next, MODEL.step(x, u, dt, d, integrator), rtol=1e-14, atol=1e-14)
    A_fd = _fd(lambda z: MODEL.step(z, u, dt, d, integrator), x, 1.0)
    B_fd = _fd(lambda w: MODEL.step(x, w, dt, d, integrator), u, MODEL.u_max)
    err_A = np.linalg.norm(A_fd - A) / np.linalg.norm(A)
    err_B = np.linalg.norm(B_fd - B) / np.linalg.norm(B)
    assert err_A < FD_REL, err_A
    assert err_B < FD_REL, err_B


# ------------------------------------------------------- 5. invariance under psi + 2 pi k
#: rounding of psi + 2 pi k (|psi| <= 20 + 2 pi 50 ~ 335 rad: ~1e-13 rad) propagates with
#: the law's sensitivity, relative to the size of what is compared (measured: law 5e-14,
#: QP data 3e-12 over 800 random examples)
LAW_RTOL = 1e-9
#: The QPs are solved by DAQP (active set: the solution is exact to rounding for a given
#: active set), so the thrusts of two QPs whose data differ by rounding differ by rounding
#: amplified by the QP's conditioning (measured: at most 1e-8 N over 800 examples). An
#: interior-point solver is the wrong instrument here: Clarabel at eps 1e-10 is accurate
#: to ~1e-7 in w (solvers/clarabel_.py), and two such solves of QPs equal to 1e-12 were
#: seen to differ by 1.6e-6 N with the same iteration count.
EXACT_BACKEND = "daqp"


def _exact(form: str) -> Any:
    """A new :data:`EXACT_BACKEND` for the form: by name for the condensed one; for the sparse one, which
    DAQP refuses, a subclass that takes it (``dense_only = False``: the QP scattered into its dense arrays,
    solved as exactly)."""
    if form == "condensed":
        return EXACT_BACKEND

    class Taking(solvers.registry.backend_class(EXACT_BACKEND)):  # type: ignore[misc, valid-type]
        dense_only = False

    return Taking()


THRUST_INVARIANCE_ATOL = 1e-6  # N, i.e. 2e-9 of u_max


def _near_branch_cut(heading_errors: np.ndarray) -> bool:
    """Whether a heading error the controller wraps is within 1e-6 of +-pi.

    There the wrapped error (and so the law) is discontinuous by construction, and a
    rounding-level shift may legitimately flip it from +pi to -pi.
    """
    return bool(np.any(np.pi - np.abs(wrap_angle(heading_errors)) < 1e-6))


@pytest.mark.skipif(EXACT_BACKEND not in NATIVE_BACKENDS, reason=f"needs the {EXACT_BACKEND} backend")
@settings(DETERMINISTIC, max_examples=40)
@given(case=cases(), k=st.integers(1, 50) | st.integers(-50, -1))
def test_heading_shift_by_full_turns_changes_nothing(case: Case, k: int) -> None:
    """The law always; the QP and the applied thrust when the warm start stays bounded.

    A diverged warm start (see :func:`_bounded_warm_start`) has no QP to compare (its
    rollout overflows) or a QP with cond(H) up to 1e8, whose solution amplifies the
    rounding of psi + 2 pi k beyond any tight tolerance (seen: 1e-6 N at cond 1.3e8); the
    law at the measured state is still compared there.
    """
    traj = case.trajectory()
    x = case.state(traj)
    x_k = x.copy()
    x_k[2] += 2.0 * np.pi * k
    psi_d = float(augmented_reference(MODEL, traj, case.t).eta[2])
    assume(not _near_branch_cut(np.array([x[2] - psi_d, x_k[2] - psi_d])))

    # the backstepping law, vectorized and scalar paths
    law = Backstepping(MODEL, traj, Kp=case.Kp, Kd=case.Kd)
    h, h_k = law.h(x, case.t), law.h(x_k, case.t)
    np.testing.assert_allclose(h_k, h, rtol=LAW_RTOL, atol=LAW_RTOL * (1.0 + np.abs(h).max()))
    (ha, ga), (ha_k, ga_k) = law.auxiliary(x, case.t), law.auxiliary(x_k, case.t)
    np.testing.assert_allclose(ha_k, ha, rtol=LAW_RTOL, atol=LAW_RTOL * (1.0 + np.abs(ha).max()))
    np.testing.assert_allclose(ga_k, ga, rtol=LAW_RTOL, atol=LAW_RTOL * (1.0 + np.abs(ga).max()))

    # the QP: same data to rounding, same first thrust (fresh controllers and backends,
    # so that no solver state is carried from one solve to the other)
    ctrl, ctrl_k = case.lmpc(_exact(case.form), traj), case.lmpc(_exact(case.form), traj)
    warm, warm_k = _bounded_warm_start(ctrl, x, case.t), _bounded_warm_start(ctrl_k, x_k, case.t)
    assert (warm is None) == (warm_k is None)
    if warm is None:
        event("diverged warm start: law only")
        return
    (ref, contraction, lin), (_, contraction_k, lin_k) = warm, warm_k
    # the law along the rollout and the QP's tracking errors wrap these headings
    assume(not _near_branch_cut(np.concatenate((lin.x_bar[:, 2], lin_k.x_bar[:, 2])) - np.tile(ref.eta[:, 2], 2)))
    qp, qp_k = ctrl.build(x, lin, contraction), ctrl_k.build(x_k, lin_k, contraction_k)
    for name in ("P_dense", "A_dense"):
        a, b = getattr(qp, name)(), getattr(qp_k, name)()
        np.testing.assert_allclose(b, a, rtol=0.0, atol=LAW_RTOL * (1.0 + np.abs(a).max()), err_msg=name)
    for name in ("q", "l", "u"):
        a, b = getattr(qp, name), getattr(qp_k, name)
        fin = np.isfinite(a)
        assert np.array_equal(fin, np.isfinite(b)), name
        if fin.any():
            atol = LAW_RTOL * (1.0 + np.abs(a[fin]).max())
            np.testing.assert_allclose(b[fin], a[fin], rtol=0.0, atol=atol, err_msg=name)
    sol, sol_k = ctrl.solver.solve(qp), ctrl_k.solver.solve(qp_k)
    assert sol.status is sol_k.status, (sol.status, sol_k.status)
    if sol.status.is_usable:
        u_qp, u_qp_k = ctrl.builder.thrusts(sol.x)[0], ctrl_k.builder.thrusts(sol_k.x)[0]
        np.testing.assert_allclose(u_qp_k, u_qp, rtol=0.0, atol=THRUST_INVARIANCE_ATOL)

    # the applied thrust (fresh controllers again)
    u, _ = case.lmpc(_exact(case.form), traj).control(case.t, x)
    u_k, _ = case.lmpc(_exact(case.form), traj).control(case.t, x_k)
    np.testing.assert_allclose(u_k, u, rtol=0.0, atol=THRUST_INVARIANCE_ATOL)


# ------------------------------------------------ known counterexamples (xfail, strict)
# Falsifying examples found by running the properties above with many more random examples
# (derandomize=False, 400-3000 per property), as hypothesis shrank them. Each is pinned as a
# strict xfail, so the suite documents it and reports XPASS (a failure) once it is fixed.
# The deterministic examples of the properties do not hit them.
_I6 = (1.0,) * 6


def _xfail(reason: str) -> pytest.MarkDecorator:
    return pytest.mark.xfail(strict=True, raises=AssertionError, reason=reason)


#: Found by properties 1 and 3: the explicit-Euler warm start diverges: the yaw step
#: r+ = r (1 - dt (Nr + Dr |r|) / Mr) + ... overshoots once |r| > (2 Mr / dt - Nr) / Dr (3.9 rad/s
#: at dt = 0.19, 7.5 at dt = 0.1), which h_sat and the Munk moment (Mv - Mu) u v reach in one step
#: (RK4 diverges the same way at dt ~ 0.19, |r| ~ 7). Here (first case: r = 6.9,
#: -15, 94, -4.2e3, 8.9e6, -3.9e13 rad/s), so the QP along it would be meaningless (data up to
#: 1e13) and solvers disagreed on it. The linearization refuses it (speed beyond
#: PREDICTION_SPEED_LIMIT) and the controller falls back to h_sat with reason "prediction".
# fmt: off
DIVERGENT_WARM_STARTS = {
    "euler-rollout-diverges": Case(
        traj=("paper-sine",), t=0.0, offset=(0.0, 1.0), psi=1.0, nu=(2.0, -1.0, 0.0),
        Q=_I6, R=(0.1,) * 4, P=_I6, horizon=6, dt=0.1875, integrator="euler", form="condensed",
    ),
    # |v_bar| reaches 2e3 and eig(H) 1.7e10 (ProxQP stopped at max_iter on that QP)
    "velocity-2e3": Case(
        traj=("paper-sine",), t=0.0, offset=(0.0, 0.0), psi=0.0, nu=(-2.0, 2.0, 0.0),
        Q=_I6, R=(0.1,) * 4, P=_I6, horizon=6, dt=0.125, integrator="euler", form="condensed",
    ),
    # r reaches -7.5e3 (PIQP was 2.9e-2 N from DAQP on that QP)
    "yaw-rate-7e3": Case(
        traj=("paper-sine",), t=0.0, offset=(0.0, 3.0), psi=0.0, nu=(0.0, -2.0, 0.0),
        Q=_I6, R=(0.1,) * 4, P=_I6, horizon=6, dt=0.1875, integrator="euler", form="condensed",
    ),
}
# fmt: on


@pytest.mark.parametrize("backend", [_native(b) for b in NATIVE_BACKENDS])
@pytest.mark.parametrize("name", list(DIVERGENT_WARM_STARTS))
def test_known_divergent_warm_start_is_refused_and_falls_back(name: str, backend: str) -> None:
    case = DIVERGENT_WARM_STARTS[name]
    traj = case.trajectory()
    x = case.state(traj)
    ctrl = case.lmpc(backend, traj)
    with pytest.raises(ArithmeticError, match="diverged"):
        ctrl.linearization(x, ctrl.reference(case.t))
    thrust, record = ctrl.control(case.t, x)
    _, h_sat = ctrl.contraction_at(x, case.t)
    assert record.fallback_reason == "prediction" and "diverged" in record.solver.message
    np.testing.assert_array_equal(thrust, h_sat)


# In the reasons, distances are the largest difference of the first thrust in newtons; "from
# DAQP" means from DAQP's active-set solution, confirmed in each case by ProxQP or HiGHS to
# <= 5e-7 N. "outside (a)/(b)" means outside the preconditions of property 3, so that only
# the pinned case (not the property) covers it.
# fmt: off
KNOWN_DISAGREEMENTS = [
    # --- the reference (Clarabel at 1e-10) is wrong: outside (b)
    pytest.param(
        "highs",
        Case(traj=("paper-sine",), t=0.0, offset=(0.0, 0.0), psi=0.0, nu=(1.0, -0.25, 0.0),
             Q=((7.0, 0.0, 3.0000000000000004, 2.9999999999999982, 0.0, 0.0),
                (0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
                (3.0000000000000004, 0.0, 2.5, 1.4999999999999991, 0.0, 0.0),
                (2.9999999999999982, 0.0, 1.4999999999999991, 2.4999999999999982, 0.0, 0.0),
                (0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
                (0.0, 0.0, 0.0, 0.0, 0.0, 1.0)),
             R=(1e-06, 1e-05, 1e-06, 0.1), P=(1.0, 1.0, 1.0, 1.0, 1e5, 1.0),
             horizon=1, dt=0.1875, integrator="euler", form="condensed"),
        id="highs-vs-inaccurate-clarabel",
        marks=_xfail("cond(H) = 3.6e4: Clarabel at 1e-10 is 3.5e-3 N from DAQP; HiGHS is 2e-8 N from DAQP "
                     "but so 3.5e-3 N > 1e-3 N from the reference"),
    ),
    pytest.param(
        "daqp",
        Case(traj=("paper-sine",), t=0.0, offset=(0.0, 0.0), psi=0.0, nu=(0.0, 0.0, -0.5),
             Q=(1.0, 1.0, 1.0, 0.0, 1.0, 1e5), R=(1e-06, 1e-06, 0.1, 0.1), P=_I6,
             horizon=1, dt=0.0625, integrator="euler", form="condensed"),
        id="daqp-vs-inaccurate-clarabel",
        marks=_xfail("cond(H) = 2.3e5: Clarabel at 1e-10 is 2.0e-3 N > 1e-3 N from DAQP's exact active-set "
                     "solution (ProxQP: 4e-7 N, Clarabel at 1e-13: 6e-7 N from it)"),
    ),
    pytest.param(
        "daqp",
        Case(traj=("circle", (0.0, 0.0), 1.71875, -0.5999999999999999, -0.6586182345908358), t=29.799643659992768,
             offset=(2.43577844680825, 0.0), psi=14.710808462910208, nu=(1.12618283937097, 1.5179818824462519, 0.0),
             Q=(1.0, 1.0, 283.87359647587544, 763.5060803383345, 1.0, 11564.174700457877),
             R=((0.024397451248118818, 0.0025686562233485813, -0.0029194450215156154, 0.0016364666647973576),
                (0.0025686562233485813, 0.006096669048358516, -0.005072694596532356, -0.0009357533606036677),
                (-0.0029194450215156154, -0.005072694596532356, 0.005151074543966863, 0.0009424069777511901),
                (0.0016364666647973576, -0.0009357533606036677, 0.0009424069777511901, 0.00038340401071057463)),
             P=((3.8452374333360475, 93.53485292997655, 82.36349606582378, -7.435119023502764, -56.58647339624099,
                 -3.3262374578828053),
                (93.53485292997655, 3075.881769137414, 2707.6325515240874, -244.42345522102647, -1860.2340194637472,
                 -109.34733523045887),
                (82.36349606582378, 2707.6325515240874, 2385.2458294354055, -215.23068312902856, -1638.0565376877887,
                 -96.28741087351247),
                (-7.435119023502764, -244.42345522102647, -215.23068312902856, 20.429308164568745, 147.870669734589,
                 8.692058915728095),
                (-56.58647339624099, -1860.2340194637472, -1638.0565376877887, 147.870669734589, 1126.3995655712652,
                 66.15266803915804),
                (-3.3262374578828053, -109.34733523045887, -96.28741087351247, 8.692058915728095, 66.15266803915804,
                 4.888552672825715)),
             Kp=(1.0, 1.0, 0.7498942093324558), Kd=(1.0, 1.0, 0.7498942093324558),
             horizon=2, dt=0.07014360692880049, integrator="euler", form="sparse"),
        id="daqp-vs-inaccurate-clarabel-sparse",
        marks=_xfail("inside (a) and (b), cond(H) = 131 (sparse form; hypothesis could not shrink the rotated "
                     "weights): Clarabel at 1e-10 is 2.0e-3 N > 1e-3 N from DAQP, which ProxQP (2e-12 N) and "
                     "HiGHS (2e-8 N) confirm; PIQP is 1.7e-3 N off too"),
    ),
    # --- ill-conditioned QPs where the backend under test is the inaccurate one: outside (b)
    pytest.param(
        "piqp",
        Case(traj=("waypoints", (-0.5, 6.0200000000000005, 12.540000000000001, 19.060000000000002,
                                 25.580000000000002, 32.1),
                   ((-0.125, 0.0), (1.5050000000000001, 0.5), (3.1350000000000002, 0.0),
                    (4.765000000000001, 0.0), (6.3950000000000005, 0.0), (8.025, 0.0))),
             t=0.0, offset=(0.0, 0.0), psi=0.0, nu=(0.0, 0.0, 0.0),
             Q=(1.0, 1.0, 1.0, 1.0, 1.0, 1e5), R=(9.999999999999999e-06, 1e-06, 0.1, 0.01), P=_I6,
             horizon=1, dt=0.125, integrator="euler", form="condensed"),
        id="piqp-ill-conditioned",
        marks=_xfail("cond(H) = 1.2e5: PIQP (eps 1e-10) is 1.2e-3 N from DAQP, 1.1e-3 N > 1e-3 N from "
                     "Clarabel (itself 7e-5 N from DAQP)"),
    ),
    pytest.param(
        "osqp",
        Case(traj=("paper-sine",), t=0.0, offset=(0.0, 0.0), psi=0.0, nu=(0.0, 0.0, 0.0),
             Q=_I6, R=(1e-06,) * 4, P=(1.0, 1.0, 1.0, 1e5, 1.0, 1.0),
             horizon=1, dt=0.125, integrator="euler", form="condensed"),
        id="osqp-ill-conditioned",
        marks=_xfail("cond(H) = 5.3e4: OSQP (polished) is 0.117 N from DAQP and 0.107 N > 5e-2 N from "
                     "Clarabel (itself 1.6e-2 N from DAQP)"),
    ),
    # --- genuine backend failures on well-conditioned QPs: inside (a) and (b), so the
    #     property itself can hit these (at ~0.1-1 % of the generated QPs)
    pytest.param(
        "osqp",
        Case(traj=("sine", 1.0, 2.0, 1.5), t=0.0, offset=(0.0, 0.0), psi=0.0, nu=(0.0, 0.0, 0.0),
             Q=_I6, R=(0.1, 0.1, 0.0001, 0.1), P=_I6, horizon=1, dt=0.125, integrator="euler", form="condensed"),
        id="osqp-max-iterations",
        marks=_xfail("cond(H) = 970, 4 variables: OSQP stops at max_iter = 20000 (primal residual 1e-3, "
                     "3 N from DAQP); every other backend solves it in <= 24 iterations"),
    ),
    pytest.param(
        "proxqp",
        Case(traj=("paper-sine",), t=0.0, offset=(0.0, 0.0), psi=0.0, nu=(0.0, 1.0, 0.0),
             Q=(1.0, 1.0, 1.0, 1.0, 1.0, 1e6), R=(0.1,) * 4, P=_I6,
             horizon=4, dt=0.1875, integrator="euler", form="condensed"),
        # cond(H) = 1.5e3, max diag(H) > 1e6: unscaled, ProxQP stopped at max_iter = 1000 although its
        # iterate was 2e-11 N from DAQP; the cost scaling (formulation.cost_scale) lets it converge
        id="proxqp-max-iterations",
    ),
    pytest.param(
        "proxqp",
        Case(traj=("circle", (0.0, 0.0), 4.5, -0.39026901334047176, -1.0), t=0.0, offset=(1.0, -2.5),
             psi=0.0, nu=(-1.0, 1.5625, -0.75), Q=(1.0, 1.0, 1.0, 1e6, 1.0, 1.0), R=(0.1, 0.0001, 0.1, 0.1),
             P=_I6, horizon=1, dt=0.11158992304198928, integrator="euler", form="sparse"),
        # cond(H) = 22 (sparse form, N = 1), max diag(H) = 2e6: unscaled, ProxQP reported PRIMAL_INFEASIBLE
        # although the warm start is feasible (residual 1e-16); with the cost scaling it solves it
        id="proxqp-claims-infeasible",
    ),
    pytest.param(
        "hpipm",
        Case(traj=("circle", (0.0, 0.0), 4.125, 0.546875, 2.71875), t=0.0, offset=(2.0, 0.0), psi=0.3125,
             nu=(0.0, 1.75, 1.375), Q=(1.0, 865964.3233600653, 1.0, 1.0, 1.0, 1000.0),
             R=((0.01, 0.0, 0.0, 0.0), (0.0, 0.03162277660168379, 0.0, 0.0), (0.0, 0.0, 0.001, 0.0),
                (0.0, 0.0, 0.0, 0.01)),
             P=(1.0, 1.0, 1.0, 268959.87855750433, 1.0, 1.0), horizon=4, dt=0.07493200903256717,
             integrator="rk4", form="condensed"),
        # inside (a)-(c), cond(H) = 175 (condensed, no stages): HPIPM's robust mode stopped at its
        # 100 iterations 0.197 from Clarabel (speed, balance and speed_abs solve it in 11-40); the
        # backend retries a failed robust interior point with balance's settings
        id="hpipm-robust-max-iterations",
    ),
]
# fmt: on


@pytest.mark.parametrize("backend, case", KNOWN_DISAGREEMENTS)
def test_known_counterexample_backends_agree(backend: str, case: Case) -> None:
    if backend not in NATIVE_BACKENDS:
        pytest.skip(f"{backend} is not installed")
    check_backends_agree(backend, case)


#: Found as a hypothesis FlakyFailure of property 3 (unshrinkable): ProxQP's answer on this
#: fixed, feasible, well-conditioned QP (cond(H) = 246, inside (a)-(c)) is not repeatable.
#: Solving the bitwise-identical QP with fresh backends gave PRIMAL_INFEASIBLE (20
#: iterations) in 20-30 of 30 solves and OPTIMAL (17 iterations) in the rest, with or
#: without OMP_NUM_THREADS=1, and which way varies from process to process. Which answer
#: comes cannot be pinned; what must hold whichever comes is checked below.
# fmt: off
PROXQP_NONDETERMINISTIC = Case(
    traj=("eight", 2.128516075834405, 0.5), t=19.631851410165076,
    offset=(-2.1538469438097687, -1.4670667589617032), psi=-7.5721591172310525,
    nu=(0.10873924396263179, -0.7442715800483242, 0.4097253753424779),
    Q=((521907.2679702217, 4332.477127052819, -140104.13368809453, 304544.14624739176, -370198.67452225846,
        -8810.839096908972),
       (4332.477127052819, 44.867846799997665, -1198.2013070706746, 2511.662286226935, -3073.239892455352,
        -87.87812999607085),
       (-140104.13368809453, -1198.2013070706746, 37750.08636057179, -81687.72077997061, 99378.66402024344,
        2423.5502794833565),
       (304544.14624739176, 2511.662286226935, -81687.72077997061, 177740.72057565016, -216019.4475582115,
        -5113.920341654397),
       (-370198.67452225846, -3073.239892455352, 99378.66402024344, -216019.4475582115, 262589.17640898115,
        6249.848761588981),
       (-8810.839096908972, -87.87812999607085, 2423.5502794833565, -5113.920341654397, 6249.848761588981,
        173.15625905634107)),
    R=((0.010167554586874274, 1.356666016681562e-05, -0.0037466765252294394, 0.0004850056538597339),
       (1.356666016681562e-05, 0.010000912250242074, -0.0003620310876722211, 2.120160780972012e-05),
       (-0.0037466765252294394, -0.0003620310876722211, 0.07529637272877786, -0.016537532890776696),
       (0.0004850056538597339, 2.120160780972012e-05, -0.016537532890776696, 0.009650765395798134)),
    P=((6973.518351682776, -0.587608626105198, 12372.106646149083, 797.8113610392503, 13925.504616174723,
        -15777.48302476539),
       (-0.587608626105198, 0.7441640638037592, 0.19168485226619258, -0.13737360136733956, -0.31548769167824703,
        -0.39637344715046224),
       (12372.106646149083, 0.19168485226619258, 21957.052865369264, 1415.687354284435, 24713.132010779973,
        -27999.51863223962),
       (797.8113610392503, -0.13737360136733956, 1415.687354284435, 91.67226172265116, 1593.991930762124,
        -1805.9769771572119),
       (13925.504616174723, -0.31548769167824703, 24713.132010779973, 1593.991930762124, 27816.224810117226,
        -31514.95081386577),
       (-15777.48302476539, -0.39637344715046224, -27999.51863223962, -1805.9769771572119, -31514.95081386577,
        35706.83876017574)),
    Kp=(54.24908189567582, 0.27478941531023965, 0.1296236486423252),
    Kd=((9.054841242374474, -17.124989388985767, 10.27062074080763),
        (-17.124989388985767, 33.30970131691794, -20.03757309710205),
        (10.27062074080763, -20.03757309710205, 12.288952400335967)),
    horizon=3, dt=0.19964034644384637, integrator="rk4", form="condensed",
)
#: Found by property 3 once the examples changed (hypothesis draws constants from the source of
#: the imported modules, so new library code changes the examples), shrunk: a feasible QP of 4
#: variables, cond(H) = 10, whose optimum has three thrusts at the box's bounds (+-500 N), which
#: DAQP, PIQP, OSQP and HiGHS solve to within 1e-7 N of Clarabel and ProxQP (eps 1e-9) refuses as
#: PRIMAL_INFEASIBLE after 11 iterations, in 30 of 30 fresh solves.
PROXQP_FALSE_INFEASIBLE = Case(
    traj=("eight", 3.5, 0.78125), t=15.0, offset=(-1.5, 1.75), psi=1.0, nu=(0.0, -1.5, 1.25),
    Q=(1.0, 1.0, 1.0, 1.0, 1.0, 1.0), R=(0.1, 0.01, 0.1, 0.01), P=(1.0, 1.0, 100000.0, 1.0, 1.0, 1.0),
    Kp=(1.0, 1.0, 1.0), Kd=(1.0, 1.0, 1.0), u_max=None, horizon=1, dt=0.125, integrator="rk4",
    form="condensed",
)
# fmt: on


@pytest.mark.skipif("proxqp" not in NATIVE_BACKENDS, reason="needs the proxqp backend")
@pytest.mark.parametrize(
    "case", [PROXQP_NONDETERMINISTIC, PROXQP_FALSE_INFEASIBLE], ids=["nondeterministic", "false-infeasible"]
)
def test_known_counterexample_proxqp_is_right_or_refused(case: Case) -> None:
    """On the QPs where ProxQP is not repeatable or refuses a feasible QP, each answer is right or not usable.

    A usable status must come with the reference's thrust (to ProxQP's table tolerance), and the
    LMPC at this state applies a certified thrust whichever answer comes (a refusal is a
    recorded fallback to h_sat, never a wrong thrust). 30 fresh solves, as in the measurement.
    """
    traj = case.trajectory()
    x = case.state(traj)
    reference = case.lmpc(_accurate_clarabel(), traj)
    qp, _, _ = _qp_at(reference, x, case.t)
    _, h_sat = reference.contraction_at(x, case.t)
    a = reference.solver.solve(qp)
    assert a.status.is_optimal, (a.status, a.message)
    ua = reference.builder.thrusts(a.x)[0]
    atol = THRUST_ATOL.get("proxqp", DEFAULT_THRUST_ATOL)
    for _ in range(30):
        b = solvers.get_backend("proxqp").solve(qp)
        if b.status.is_usable:
            np.testing.assert_allclose(reference.builder.thrusts(b.x)[0], ua, rtol=0.0, atol=atol)
        else:
            assert b.status in (solvers.Status.PRIMAL_INFEASIBLE, solvers.Status.MAX_ITERATIONS), b.status
        ctrl = case.lmpc("proxqp", traj)
        thrust, record = ctrl.control(case.t, x)
        assert np.all(np.abs(thrust) <= ctrl.u_max)
        assert record.solver.contraction_satisfied
        if record.status == "ok":
            np.testing.assert_allclose(thrust, ua, rtol=0.0, atol=atol)
        else:
            assert record.fallback_reason in ("infeasible", "not-solved")
            np.testing.assert_array_equal(thrust, h_sat)
