"""The receding-horizon controllers of problem (12) and what they share, by job.

* :mod:`~lmpc_cvx.control.base` - the controller interface: :class:`~lmpc_cvx.Controller`,
  :class:`~lmpc_cvx.StepRecord`, :class:`~lmpc_cvx.SolverInfo`;
* :mod:`~lmpc_cvx.control.horizon` - what the LMPC and the NMPC share in a step: the reference,
  (12e) at the measured state, the certified end, the plan;
* :mod:`~lmpc_cvx.control.certify` - the bounds and contraction check of the applied thrust,
  the fallback and its reasons;
* :mod:`~lmpc_cvx.control.budget` - the per-step time budget and its worker thread;
* :mod:`~lmpc_cvx.control.lmpc` - the LMPC (Algorithm 1), whose steps run through
  :mod:`lmpc_cvx.step`;
* :mod:`~lmpc_cvx.control.route` - the LMPC's QP form and backend when not given
  (``form="auto"``): the measured rule;
* :mod:`~lmpc_cvx.control.nmpc` - the nonlinear MPC reference, on the CasADi NLP of
  :mod:`~lmpc_cvx.control.nlp`.

The modules ``lmpc_cvx.controller``, ``lmpc_cvx.horizon``, ``lmpc_cvx.certify``,
``lmpc_cvx.budget``, ``lmpc_cvx.lmpc`` and ``lmpc_cvx.nmpc`` re-export their names under
their historical paths.
"""
