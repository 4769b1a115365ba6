"""The pytest plugin of lmpc-cvx: ``--lmpc-backends`` and the parameter ``lmpc_backend``.

It is a ``pytest11`` entry point of the package, so pytest loads it wherever lmpc-cvx is
installed. A test with the argument ``lmpc_backend`` runs once per QP backend named by
``--lmpc-backends``: comma-separated names, or ``all`` for every installed one (default:
``osqp``). A backend that is not installed is a skipped test
whose reason names the pip extra that provides it::

    def test_my_vehicle_is_certified(lmpc_backend):
        lmpc = LMPC(model, trajectory, backend=lmpc_backend)
        result = simulate(model, lmpc, trajectory, x0, steps=100)
        assert_contraction(result, model, trajectory)

    $ pytest --lmpc-backends=all
"""

from __future__ import annotations

from typing import Any

import pytest

#: the backend a test of ``lmpc_backend`` runs with when ``--lmpc-backends`` is not given
DEFAULT = "osqp"


def pytest_addoption(parser: Any) -> None:
    """``--lmpc-backends NAMES``.

    Parameters
    ----------
    parser : pytest.Parser
        pytest's parser.
    """
    parser.addoption(
        "--lmpc-backends",
        default=DEFAULT,
        help="QP backends for the tests that take lmpc_backend: comma-separated names or 'all' "
        f"(every installed one); default {DEFAULT}",
    )


def backends(option: str) -> list[Any]:
    """The parameters of ``lmpc_backend`` for the value of ``--lmpc-backends``.

    Parameters
    ----------
    option : str
        Comma-separated backend names, or ``all``.

    Returns
    -------
    list
        One ``pytest.param`` a backend, marked to skip (naming its pip extra) if it is not
        installed.

    Raises
    ------
    pytest.UsageError
        For an empty list or an unknown name (the message lists the known ones).
    """
    from solvers.registry import all_backends, available_backends, backend_class

    if option.strip() == "all":
        return [pytest.param(name, id=name) for name in available_backends()]
    names = [n.strip() for n in option.split(",") if n.strip()]
    known = all_backends()
    unknown = [n for n in names if n not in known]
    if not names or unknown:
        raise pytest.UsageError(
            f"--lmpc-backends: unknown backend {', '.join(unknown) or repr(option)}; known: {', '.join(known)}, all"
        )
    installed = set(available_backends())
    out = []
    for name in names:
        if name in installed:
            out.append(pytest.param(name, id=name))
        else:
            reason = f"{name} is not installed (pip install 'lmpc-cvx[{backend_class(name).extra}]')"
            out.append(pytest.param(name, id=name, marks=pytest.mark.skip(reason=reason)))
    return out


def pytest_configure(config: Any) -> None:
    """Check ``--lmpc-backends`` before any test is collected (a usage error otherwise).

    Parameters
    ----------
    config : pytest.Config
        pytest's configuration.
    """
    config._lmpc_backends = backends(config.getoption("--lmpc-backends"))


def pytest_generate_tests(metafunc: Any) -> None:
    """Parametrize ``lmpc_backend`` over :func:`backends` of the option.

    Parameters
    ----------
    metafunc : pytest.Metafunc
        The test function being collected.
    """
    if "lmpc_backend" in metafunc.fixturenames:
        metafunc.parametrize("lmpc_backend", metafunc.config._lmpc_backends)
