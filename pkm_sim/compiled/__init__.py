"""The compiled (numba) backend: the model, the integrators and whole control periods as kernels
on one float64 workspace per simulation, tested against the readable model (:mod:`pkm_sim.dynamics`,
:mod:`pkm_sim.integrators`) by tests/model/test_fast.py and tests/model/test_formulas.py.

Modules, in import order: :mod:`.layout` (the workspace offsets, no numba), :mod:`.cache` (numba's
on-disk cache and the sources' fingerprint), :mod:`.jit` (numba's options), :mod:`.numerics`
(wrap, det3, the 3x3 inverse and solve), :mod:`.terms` (M, b, g, G, eq. 10-19), :mod:`.solve` (the
KKT system), :mod:`.integrators` (projection, RK4, BDF), :mod:`.step` (one control period),
:mod:`.stepper` (:class:`~.stepper.CompiledStepper`, the simulator's engine), :mod:`.model` (dense
terms and accelerations), :mod:`.inverse_dynamics` (eq. 20), :mod:`.closed_loop` (the PID and N
closed loops), :mod:`.chains` (the chains' IK and rates, the path), :mod:`.flow` (eq. 22),
:mod:`.study_loop` (a study run with its metrics), :mod:`.profile` (the optimised profile's
constraints), :mod:`.warmup` (compile once: ``python -m pkm_sim.compiled.warmup``) and
:mod:`.fallback` (what runs where numba cannot be imported).  Importing this package imports no numba.
"""
