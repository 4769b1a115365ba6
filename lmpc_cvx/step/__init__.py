"""One LMPC step: its buffers, the kernels on them, the pipeline of their calls and the loops around it.

* :mod:`~lmpc_cvx.step.buffers` - the block of arrays, allocated once per controller;
* :mod:`~lmpc_cvx.step.compiled` - the prepare, finish and fused DAQP kernels on that block;
* :mod:`~lmpc_cvx.step.pipeline` - prepare -> the QP -> finish, the calls of a step;
* :mod:`~lmpc_cvx.step.answers` - the one check of a backend's answer;
* :mod:`~lmpc_cvx.step.runner` - the first step's cost scale, SQP, the time budget, fallbacks.
"""
