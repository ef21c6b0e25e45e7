"""Implicit time stepping of a rotor model (Exudyn generalized-alpha) with a load callback."""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from structures.config import SolverOptions
from structures.kinematics import BladeKinematics, LoadFunction, Stations


def empty_timing() -> dict:
    """Wall time [s] spent in :class:`RotorSimulation`'s Python callbacks, by part:
    ``callbacks`` all of it (Newton residual and end-of-step callbacks), of which
    ``kinematics`` the section kinematics from the nodes, ``load_fn`` the user's load
    function, ``lumping`` the node loads from the station loads, ``set_loads`` setting them in
    Exudyn; the rest of ``callbacks`` is the callbacks' own Python and ``on_step``."""
    return {"callbacks": 0.0, "kinematics": 0.0, "load_fn": 0.0, "lumping": 0.0,
            "set_loads": 0.0}


class RotorSimulation:
    """Implicit time stepping of a :class:`RotorModel` with a user load callback.

    ``load_fn(t, kin) -> (force, moment)`` per unit length ``[nb,ns,3]`` (ground frame) at
    the ``stations`` (moment may be None). With ``options.load_coupling = "step"`` it is called
    once per step, before the step, with the start-of-step state and ``t`` = start of the step
    (the loads are held over the step: one-step lag). With ``"newton"`` it is called before
    every Newton residual with the current iterate and ``t`` = end of the step (except at the
    predictor with ``options.predictor_loads = "previous"``); the call with the converged state
    is the last one of the step. ``on_step(t, kin)`` (optional) is called
    after each completed step with the converged state at ``t`` (commit the aero state there;
    the kinematics passed are kept as ``last_kinematics``); returning ``False`` stops
    :meth:`run` after that step.

    Solver (Exudyn ``MainSolverImplicitSecondOrder``): generalized-alpha with
    ``options.spectral_radius``, modified Newton with the Jacobian updated once per step (load
    derivatives not in the Jacobian), EigenSparse linear solver, one thread, fixed step,
    ``writeSolutionToFile = False``.
    """

    def __init__(self, model, options: SolverOptions | None = None,
                 stations: Stations | None = None, load_fn: LoadFunction | None = None,
                 on_step: Callable[[float, BladeKinematics], bool | None] | None = None):
        exu = model.exu
        self.model = model
        self.options = options = options or SolverOptions()
        if (load_fn is not None or on_step is not None) and stations is None:
            raise ValueError("load_fn/on_step need the stations (RotorModel.stations(s))")
        self.stations = stations
        self.load_fn = load_fn
        self.on_step = on_step
        self.load_calls = 0
        self._step_load_calls = 0
        # steps accepted at the Newton predictor, without a load evaluation at their state
        self.stale_load_steps = 0
        ss = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.generalizedAlpha.spectralRadius = options.spectral_radius
        ti.generalizedAlpha.computeInitialAccelerations = True
        ti.newton.useModifiedNewton = True
        ti.newton.modifiedNewtonJacUpdatePerStep = options.jacobian_update_per_step
        ti.newton.relativeTolerance = options.newton_relative_tolerance
        ti.newton.absoluteTolerance = options.newton_absolute_tolerance
        ti.newton.maxIterations = options.max_newton_iterations
        ti.adaptiveStep = False
        ti.verboseMode = 0
        ti.numberOfSteps = 1
        ti.endTime = options.dt
        ss.solution.file.write = False
        ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
        # False: the fill-reducing ordering is analysed for every matrix. With True SparseLU
        # keeps the ordering of an earlier matrix (until the number of non-zeros changes), so
        # the round-off of a step depends on the run's history and a restart from a checkpoint
        # cannot repeat the run bit for bit; no cost measurable (20 elements, loaded machine)
        ss.linearSolver.reuseAnalyzedPattern = False
        ss.parallel.numberOfThreads = 1
        ss.show.statistics = False
        ss.show.computationTime = False
        self.settings = ss
        mbs = model.mbs
        self._stop = False
        self._start_loads_ready = False
        dt = options.dt
        newton_loads = load_fn is not None and options.load_coupling == "newton"
        skip_predictor = options.predictor_loads == "previous"
        if newton_loads:
            def pre_newton(mbs_, t, newton_it, disc_it):
                tic = time.perf_counter()
                self.model.time = t
                if not (skip_predictor and newton_it == 0):  # else the last step's loads stay
                    self._step_load_calls += 1
                    self._update_loads(t)
                self.timing["callbacks"] += time.perf_counter() - tic
            mbs.SetPreNewtonResidualUserFunction(pre_newton)
        elif load_fn is not None:
            def pre_step(mbs_, t):
                if self._start_loads_ready:  # restart() evaluated them at the true start state
                    self._start_loads_ready = False
                    return True
                tic = time.perf_counter()
                self.model.time = t - dt
                self._update_loads(t - dt)
                self.timing["callbacks"] += time.perf_counter() - tic
                return True
            mbs.SetPreStepUserFunction(pre_step)

        def post_step(mbs_, t):
            tic = time.perf_counter()
            try:
                return finish_step(t)
            finally:
                self.timing["callbacks"] += time.perf_counter() - tic

        def finish_step(t):
            if t <= self.time + 0.5 * dt:
                return True  # SolveSteps also calls it at its start
            self.steps += 1
            self.time = self.model.time = t
            self.model.refresh()  # state-following parameters (modal: geometric stiffness)
            if newton_loads and self._step_load_calls == 0:
                # converged at the predictor: no load evaluation at this state; evaluate it
                # now so that the caller's load state advances (the structure saw the
                # previous step's loads: a one-step lag for this step)
                self.stale_load_steps += 1
                self._update_loads(t)
            self._step_load_calls = 0
            if self.on_step is not None:
                tic = time.perf_counter()
                self.last_kinematics = self.model.kinematics(self.stations)
                self.timing["kinematics"] += time.perf_counter() - tic
                if self.on_step(t, self.last_kinematics) is False:
                    self._stop = True
                    return False
            return True
        mbs.SetPostStepUserFunction(post_step)
        self.solver = exu.MainSolverImplicitSecondOrder()
        self.solver.InitializeSolver(mbs, ss)
        self.time = 0.0
        self.steps = 0
        self.wall_time = 0.0
        self.last_kinematics: BladeKinematics | None = None  # at the last on_step call
        self.timing = empty_timing()

    def _update_loads(self, t: float) -> None:
        self.load_calls += 1
        t0 = time.perf_counter()
        kin = self.model.kinematics(self.stations)
        t1 = time.perf_counter()
        f, m = self.load_fn(t, kin)
        t2 = time.perf_counter()
        fn, mn = self.model.nodal_loads(self.stations, f, m, kin)
        t3 = time.perf_counter()
        self.model.set_node_loads(fn, mn)
        timing = self.timing
        timing["kinematics"] += t1 - t0
        timing["load_fn"] += t2 - t1
        timing["lumping"] += t3 - t2
        timing["set_loads"] += time.perf_counter() - t3

    def run(self, t_end: float) -> float:
        """Step with ``options.dt`` until ``t_end`` (or ``on_step`` returns False); returns
        the time reached."""
        dt = self.options.dt
        n = int(round((t_end - self.time) / dt))
        if n <= 0 or self._stop:
            return self.time
        it = self.solver.it
        t0 = self.time
        it.startTime = t0
        it.currentTime = t0
        it.endTime = t0 + n * dt
        self.settings.timeIntegration.numberOfSteps = n
        self.settings.timeIntegration.endTime = t0 + n * dt
        tic = time.perf_counter()
        ok = self.solver.SolveSteps(self.model.mbs, self.settings)
        self.wall_time += time.perf_counter() - tic
        if not ok and not self._stop:
            raise RuntimeError(f"Exudyn time integration failed between t = {t0:.4f} s and "
                               f"{t0 + n * dt:.4f} s (reached {self.time:.4f} s)")
        return self.time

    def step(self) -> float:
        """One time step (a :meth:`run` of one step; slower per step than one long run)."""
        return self.run(self.time + self.options.dt)

    # ------------------------------------------------------------------ restart
    def integrator_state(self) -> dict:
        """What the next generalized-alpha step starts from: ``time``, coordinates ``q``,
        velocities ``q_t``, accelerations ``q_tt``, the algorithmic accelerations
        ``a_algorithmic`` (Arnold and Bruls 2007, Algorithm 1; Exudyn ``GetAAlgorithmic``), the
        node loads applied (``node_force``, ``node_moment``) and the step counters. Copies;
        :meth:`restart` continues from it."""
        sd = self.model.mbs.systemData
        force, moment = self.model.node_loads
        return {"time": float(self.time), "q": np.array(sd.GetODE2Coordinates()),
                "q_t": np.array(sd.GetODE2Coordinates_t()),
                "q_tt": np.array(sd.GetODE2Coordinates_tt()),
                "a_algorithmic": np.array(self.solver.GetAAlgorithmic()),
                "node_force": np.array(force), "node_moment": np.array(moment),
                "steps": int(self.steps), "stale_load_steps": int(self.stale_load_steps)}

    def restart(self, state: dict) -> None:
        """Re-initialise the integrator to continue from :meth:`integrator_state`.

        Exudyn 1.13.6 has no setter for the algorithmic accelerations A (re-initialising sets
        A to the accelerations). The predictor of the next step (Exudyn's
        ``ComputeNewtonUpdate``) from (q, v, a, A) is ``q1 = q + h v + h^2 (1/2 - beta) A +
        h^2 beta A'``, ``v1 = v + h (1 - gamma) A + h gamma A'``, ``A' = (alpha_f a - alpha_m
        A) / (1 - alpha_m)``. Re-initialised with A = 0 (no initial acceleration solve) from
        ``v* = v + h (1 - gamma) A``, ``q* = q + h v + h^2 (1/2 - beta) A - h v*`` and
        ``a* = a - alpha_m / alpha_f A``, the step has the same predictor and the same A', so
        it continues as the uninterrupted integration to round-off (measured: 5e-13 in the
        coordinates over 70 steps, against 2e-4 after a restart that recomputes the
        accelerations). Loads: the node loads are set as saved; with ``load_coupling = "step"``
        the first step's loads are evaluated here, at the true start state (q, v), since the
        solver's coordinates hold q*, v* until the step starts.
        """
        exu = self.model.exu
        mbs = self.model.mbs
        sd = mbs.systemData
        h = self.options.dt
        t = float(state["time"])
        q, v, a, A = (np.asarray(state[k], float) for k in ("q", "q_t", "q_tt", "a_algorithmic"))
        self.time = self.model.time = t
        self.steps = int(state.get("steps", self.steps))
        self.stale_load_steps = int(state.get("stale_load_steps", self.stale_load_steps))
        self._step_load_calls = 0
        self._stop = False
        self._set_state(q, v, a)  # before the loads: the modal model maps them with the state
        self.model.set_node_loads(np.asarray(state["node_force"], float),
                                  np.asarray(state["node_moment"], float))
        self.model.refresh()
        self._start_loads_ready = False
        if self.load_fn is not None and self.options.load_coupling != "newton":
            self._update_loads(t)
            self._start_loads_ready = True
        ga = self.settings.timeIntegration.generalizedAlpha
        if ga.useNewmark:  # the predictor uses a itself
            q_s, v_s, a_s = q, v, a
        else:
            beta, gamma = self.solver.newmarkBeta, self.solver.newmarkGamma
            v_s = v + h * (1.0 - gamma) * A
            q_s = q + h * v + h * h * (0.5 - beta) * A - h * v_s
            a_s = a - (self.solver.alphaM / self.solver.alphaF) * A
        ti = self.settings.timeIntegration
        ti.startTime, ti.endTime, ti.numberOfSteps = t, t + h, 1
        compute = ga.computeInitialAccelerations
        ga.computeInitialAccelerations = False
        try:
            for conf in (exu.ConfigurationType.Initial, exu.ConfigurationType.Current):
                sd.SetODE2Coordinates(q_s.tolist(), configuration=conf)
                sd.SetODE2Coordinates_t(v_s.tolist(), configuration=conf)
            if not self.solver.InitializeSolver(mbs, self.settings):
                raise RuntimeError("Exudyn could not re-initialise the solver at the restart "
                                   f"t = {t:.4f} s")
        finally:
            ga.computeInitialAccelerations = compute
        sd.SetODE2Coordinates_tt(a_s.tolist(), configuration=exu.ConfigurationType.Current)

    def _set_state(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        sd = self.model.mbs.systemData
        cur = self.model.exu.ConfigurationType.Current
        sd.SetODE2Coordinates(q.tolist(), configuration=cur)
        sd.SetODE2Coordinates_t(v.tolist(), configuration=cur)
        sd.SetODE2Coordinates_tt(a.tolist(), configuration=cur)

    @property
    def newton_iterations(self) -> int:
        return int(self.solver.it.newtonStepsCount)

    @property
    def jacobian_updates(self) -> int:
        return int(self.solver.it.newtonJacobiCount)

    def close(self) -> None:
        self.solver.FinalizeSolver(self.model.mbs, self.settings)

