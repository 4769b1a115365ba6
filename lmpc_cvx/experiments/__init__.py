"""The experiments: the paper reproduced, the controllers benchmarked, the backends compared.

By job: :mod:`~lmpc_cvx.experiments.reproduce` (Figs. 2-11 and Tables I-II),
:mod:`~lmpc_cvx.experiments.bench` (every controller side by side on the same closed loop),
with its measurements :mod:`~lmpc_cvx.experiments.summary` (one contender's entry) and
:mod:`~lmpc_cvx.experiments.probe` (the solver calls timed again), its targets
:mod:`~lmpc_cvx.experiments.targets`, its tables :mod:`~lmpc_cvx.experiments.benchtable` and,
over horizons, :mod:`~lmpc_cvx.experiments.horizontable` and the figure of
:mod:`~lmpc_cvx.experiments.benchplot`;
:mod:`~lmpc_cvx.experiments.compare` (every backend on the same QPs) and
:mod:`~lmpc_cvx.experiments.checks` (their arguments, checked before any run). They are what
``lmpc-cvx reproduce``, ``bench``, ``bench-table`` and ``compare`` run; the modules
``lmpc_cvx.reproduce``, ``lmpc_cvx.bench``, ``lmpc_cvx.benchtable`` and ``lmpc_cvx.compare``
re-export their names.
"""
