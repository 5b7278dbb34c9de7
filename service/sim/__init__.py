"""The Section IV simulator: the I-POMDP, its FPOCs, batched policies, policy gradient and
the Table I / Figs. 6-9 experiments (``digital-eye simulate ...``).

* :mod:`.fpoc` -- foveal-peripheral operating characteristics ``d(e)``.
* :mod:`.ipomdp` -- the batched Gaussian I-POMDP (eqs. 16-18) and the ``SearchEnv`` interface.
* :mod:`.policies` -- batched policies, ``act(belief (E, N), rng) -> (E,)`` (eq. 19 and baselines).
* :mod:`.policy_gradient` -- the trainer (Section IV-A, eqs. 23-26).
* :mod:`.evaluation` -- % correct and fixations to 90 % (Section IV-D).
* :mod:`.experiments` -- Table I / Fig. 7 and the 11 x 11 comparison (Fig. 8b).
* :mod:`.learning` -- Fig. 6 learning curves and the learned kernels (Figs. 7b, 8a, 9).
* :mod:`.records`, :mod:`.plots`, :mod:`.commands` -- JSON results, figures, the CLI.
"""
