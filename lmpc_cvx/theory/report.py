"""The plain-text report of a region of attraction (``lmpc-cvx roa``).

For a vehicle other than the paper's Falcon the report also prints the warnings (a property the
proofs need fails: ``WARNING: ...``) and notes (``note: ...``) of
:func:`~lmpc_cvx.theory.proof_assumptions`; for the Falcon it prints neither.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .gains import GainRow
from .region import RegionOfAttraction


def format_region(
    roa: RegionOfAttraction,
    *,
    printed: RegionOfAttraction | None = None,
    table: Sequence[GainRow] | None = None,
    printed_table: Sequence[GainRow] | None = None,
) -> str:
    """A plain-text report of a region (and optionally the paper's as-printed one and a gain table).

    A failed assumption of the proofs (``roa.assumptions``) is printed as a ``WARNING:`` line
    after the first line, never raised.

    Parameters
    ----------
    roa : RegionOfAttraction
        The region, with the corrected formulas.
    printed : RegionOfAttraction or None
        The same region with the formulas as printed, for comparison.
    table : Sequence of GainRow or None
        A table of :func:`~lmpc_cvx.theory.roa_versus_gains`.
    printed_table : Sequence of GainRow or None
        The same table as printed.

    Returns
    -------
    str
    """
    b, tb, checks = roa.bounds, roa.bounds.trajectory, roa.assumptions
    lines = [
        f"span [{tb.t0:g}, {tb.t1:g}] s, Kp_bar = {roa.at_zero.kp_bar:g}, Kd_bar = {roa.at_zero.kd_bar:g}",
        *([] if checks is None else checks.lines()),
        "Assumption 1: "
        f"p_bar = {tb.p_bar:.6g}, p1 in [{tb.p1_lo:.6g}, {tb.p1_hi:.6g}], p2_hi = {tb.p2_hi:.6g}, "
        f"p3_hi = {tb.p3_hi:.6g}",
        f"{'Proposition 1':14s} {'eta_d':>10s} {'eta_d1':>10s} {'eta_d2':>10s} {'|psi_d1|':>10s} {'|psi_d2|':>10s}",
        f"{'  corrected':14s} {b.eta_d_bar:10.4g} {b.eta_d1_bar:10.4g} {b.eta_d2_bar:10.4g} "
        f"{b.psi_d1_bar:10.4g} {b.psi_d2_bar:10.4g}",
    ]
    if printed is not None:
        p = printed.bounds
        lines.append(
            f"{'  as printed':14s} {p.eta_d_bar:10.4g} {p.eta_d1_bar:10.4g} {p.eta_d2_bar:10.4g} "
            f"{p.psi_d1_bar:10.4g} {p.psi_d2_bar:10.4g}"
        )
    # Proposition 2: u_max/||B^+||_inf under Assumption 2, the per-thruster formula otherwise
    limit = (
        "u_max/||B^+||_inf"
        if checks is None or checks.symmetric_bounds
        else "min_i min(u_hi_i, -u_lo_i)/||row_i(B^+)||_1"
    )
    lines += [
        f"{'  sampled max':14s} {b.eta_d_max:10.4g} {b.eta_d1_max:10.4g} {b.eta_d2_max:10.4g} "
        f"{b.psi_d1_max:10.4g} {b.psi_d2_max:10.4g}",
        f"tau_max = {limit} = {roa.tau_max:.2f} N (Proposition 2); the reference itself needs "
        f"||tau_d||_inf <= {roa.reference_tau_max:.1f} N, |u_d| <= {roa.reference_thrust_max:.1f} N",
    ]

    def region_line(label: str, r: RegionOfAttraction) -> str:
        z = r.at_zero
        state = "EMPTY" if r.empty else f"radius {r.radius:.6g}"
        return (
            f"{label}: lhs(36) at ||gamma(0)||=0 is {z.lhs:.1f} N vs tau_max {z.tau_max:.1f} N -> {state} "
            f"(kappa = {r.transient:.4g})"
        )

    lines.append(region_line("region (42), corrected", roa))
    if printed is not None:
        lines.append(region_line("region (42), as printed", printed))
    if roa.gamma0 is not None and roa.x0 is not None:
        lines.append(
            f"x0 = {np.array2string(roa.x0, precision=4)}: ||gamma(0)||_2 = {roa.gamma0:.6g}, "
            f"{'inside' if roa.inside else 'NOT inside'} (corrected, force margin {roa.margin:.1f} N)"
            + (
                ""
                if printed is None or printed.inside is None
                else f"; {'inside' if printed.inside else 'NOT inside'} as printed (margin {printed.margin:.1f} N)"
            )
        )
    if table:
        lines.append(
            f"{'k (Kp=Kd=kI)':>12s} {'lhs(0) [N]':>11s} {'radius':>12s}"
            + (f" {'as printed':>12s}" if printed_table else "")
        )
        for i, row in enumerate(table):
            extra = f" {printed_table[i].radius:12.6g}" if printed_table else ""
            lines.append(f"{row.k:12g} {row.lhs_at_zero:11.1f} {row.radius:12.6g}{extra}")
    return "\n".join(lines)
