"""Issue #30's hand-planted mutants: id, file, what, the old string and its mutation, and the
tests that should catch it (run by ``plant.py``; the results are in docs/testing.md)."""

# ruff: noqa: E501  (the mutants are lines of code)

SQP = ["tests/test_sqp.py", "tests/test_solver_defaults.py"]
FREE = ["tests/test_free_ends.py"]
OUT = ["tests/test_outputs.py", "tests/test_output_safety.py", "tests/test_writers.py"]
M = []


def mut(id, file, what, old, new, tests):
    M.append(dict(id=id, file=file, what=what, old=old, new=new, tests=tests))


S = "rabbit_pin/solver/sqp.py"
mut(
    "S1",
    S,
    "l1 violation: abs of the equality rows dropped",
    "np.abs(self.e).sum())",
    "self.e.sum())",
    SQP,
)
mut(
    "S2",
    S,
    "convergence test accepts a soft (infeasible-QP) step",
    "m.worst() <= tol and not soft:",
    "m.worst() <= tol:",
    SQP,
)
mut(
    "S3",
    S,
    "second-order correction condition flipped (violation < instead of >)",
    "if ratio < GOOD and trial.violation() > m.violation():",
    "if ratio < GOOD and trial.violation() < m.violation():",
    SQP,
)
mut(
    "S4",
    S,
    "trust radius grows after good steps inside the region too (boundary test dropped)",
    "elif ratio > GOOD and boundary:",
    "elif ratio > GOOD:",
    SQP,
)
mut(
    "S5",
    S,
    "accepted step moves y but keeps the old model (cache not updated)",
    "y, m = y + p, trial",
    "y = y + p",
    SQP,
)
mut(
    "S6",
    S,
    "BFGS gradient difference with its sign flipped",
    "_lagrangian_gradient(trial, lam) - _lagrangian_gradient(m, lam)",
    "_lagrangian_gradient(m, lam) - _lagrangian_gradient(trial, lam)",
    SQP,
)
mut(
    "S7",
    S,
    "BFGS update divides by s.Bs instead of s.r",
    "np.outer(r, r) / float(s @ r)",
    "np.outer(r, r) / sBs",
    SQP,
)
mut(
    "S8",
    S,
    "QP warm active set read from the wrong slice of the multipliers",
    "sense[n : n + len(m.c)][lam[: len(m.c)] > 0.0] = ACTIVE",
    "sense[n : n + len(m.c)][lam[len(m.e) :] > 0.0] = ACTIVE",
    SQP,
)
mut(
    "S9",
    S,
    "predicted reduction: abs of the linearized equalities dropped",
    "np.abs(m.e + m.E @ p).sum()",
    "(m.e + m.E @ p).sum()",
    SQP,
)
mut(
    "S10",
    S,
    "KKT complementarity without abs (lambda >= 0, c <= 0: always <= 0)",
    "np.max(np.abs(lam[:n_ineq] * values[:n_ineq]), initial=0.0)",
    "np.max(lam[:n_ineq] * values[:n_ineq], initial=0.0)",
    SQP,
)
mut(
    "S11",
    S,
    "kkt_check's near-active test with the tolerance's sign lost",
    "near = rows.values >= -ACTIVE_TOL",
    "near = rows.values >= ACTIVE_TOL",
    SQP,
)
mut(
    "S12",
    S,
    "kkt_check counts rows with a zero multiplier as active (> made >=)",
    "lam[: len(values) - n_eq] > 0.0",
    "lam[: len(values) - n_eq] >= 0.0",
    SQP,
)
mut(
    "S13",
    S,
    "cost gradient not divided by the cost scale (unit dropped)",
    "model.g = (g @ T) / scale",
    "model.g = g @ T",
    SQP,
)
mut(
    "S14",
    S,
    "scaling T = inv(L) instead of inv(L^T) (transpose dropped)",
    "np.linalg.cholesky(H + 1e-8 * np.eye(len(x))).T)",
    "np.linalg.cholesky(H + 1e-8 * np.eye(len(x))))",
    SQP,
)

W = "rabbit_pin/solver/warm.py"
mut(
    "W1",
    W,
    "neighbour grid not scaled to the new duration",
    "np.clip(grid * (form.end / end), 0.0, form.end)",
    "np.clip(grid, 0.0, form.end)",
    ["tests/test_sqp.py"],
)
mut(
    "W2",
    W,
    "warm re-solve ignores the caller's maxiter",
    "min(maxiter, WARM_MAXITER)",
    "WARM_MAXITER",
    ["tests/test_sqp.py"],
)
mut(
    "W3",
    W,
    "warm re-solve ignores the caller's max_rounds",
    "min(max_rounds, WARM_ROUNDS)",
    "WARM_ROUNDS",
    ["tests/test_sqp.py"],
)

P = "rabbit_pin/solver/planner.py"
mut(
    "P1",
    P,
    "Planner keeps a failed solve as its last optimum",
    "        if sol.success:\n            self.last = sol",
    "        self.last = sol",
    ["tests/test_sqp.py"],
)
mut(
    "P2",
    P,
    "Planner's changes do not stay for the next call",
    "        self.problem_args.update(changes)\n        problem = stair_problem(self.robot, **self.problem_args)",
    "        problem = stair_problem(self.robot, **{**self.problem_args, **changes})",
    ["tests/test_sqp.py"],
)

O = "rabbit_pin/solver/outcome.py"
mut(
    "O1",
    O,
    "dense report's metrics of the problem as given, not as solved (free ends)",
    "met = metrics(robot, p, s.t,",
    "met = metrics(robot, form.problem, s.t,",
    ["tests/test_free_ends.py", "tests/test_reported_figures.py"],
)
mut(
    "O2",
    O,
    "grid_end recorded as the duration (free T: the grid is in s in [0, 1])",
    '"grid_end": float(form.end)',
    '"grid_end": float(p.duration)',
    ["tests/test_sqp.py", "tests/test_free_ends.py"],
)
mut(
    "O3",
    O,
    "success without the optimizer's convergence",
    "success=bool(run.converged and feasible)",
    "success=bool(feasible)",
    ["tests/test_solver_defaults.py", "tests/test_solution.py"],
)

D = "rabbit_pin/solver/driver.py"
mut(
    "D1",
    D,
    "_no_worse trusts convergence alone (dense-grid feasibility check skipped)",
    "    if run.converged and dense_check(form, x, FEASIBILITY_TOL).worst <= FEASIBILITY_TOL:\n        return x\n    form.set_grid(grid)",
    "    if run.converged:\n        return x\n    form.set_grid(grid)",
    ["tests/test_solver_defaults.py", "tests/test_sqp.py"],
)
mut(
    "D2",
    D,
    "_no_worse does not restore the found point's grid",
    "        return x\n    form.set_grid(grid)\n",
    "        return x\n",
    ["tests/test_solver_defaults.py", "tests/test_sqp.py"],
)
mut(
    "D3",
    D,
    "multi-start ignores maxiter (cap = START_MAXITER)",
    "cap = min(maxiter, START_MAXITER)",
    "cap = START_MAXITER",
    ["tests/test_solver_defaults.py", "tests/test_seeds.py"],
)
mut(
    "D4",
    D,
    "cold fallback of a warm re-solve with max_rounds and maxiter swapped",
    'args["max_rounds"],\n        args["maxiter"],',
    'args["maxiter"],\n        args["max_rounds"],',
    ["tests/test_sqp.py"],
)
mut(
    "D5",
    D,
    "early certificate adopted for a retried start",
    'if self.x is None or best.get("retry") or best["start"] != self.start:',
    'if self.x is None or best["start"] != self.start:',
    ["tests/test_solver_defaults.py"],
)
mut(
    "D6",
    D,
    "start count includes the retries",
    'return sum(not r.get("retry", False) for r in records)',
    "return len(records)",
    ["tests/test_solver_defaults.py", "tests/test_seeds.py"],
)
mut(
    "D7",
    D,
    "cold fallback's message does not say the warm re-solve failed",
    "message=why, wall_time",
    "message=cold.message, wall_time",
    ["tests/test_sqp.py"],
)

T = "rabbit_pin/solver/starts.py"
mut(
    "T1",
    T,
    "starts posture-major instead of bend-major",
    "for d in bent_starts(tr) for line in lines]",
    "for line in lines for d in bent_starts(tr)]",
    ["tests/test_free_ends.py", "tests/test_solver_defaults.py", "tests/test_seeds.py"],
)
mut(
    "T2",
    T,
    "default starts not multiplied by the posture starts",
    "return len(tr.posture_starts()) * DEFAULT_STARTS",
    "return DEFAULT_STARTS",
    ["tests/test_free_ends.py", "tests/test_seeds.py"],
)
mut(
    "T3",
    T,
    "level ground takes the descent's starts (< made <=)",
    "tr.problem.stairs.rise < 0.0 else",
    "tr.problem.stairs.rise <= 0.0 else",
    ["tests/test_solver_defaults.py", "tests/test_seeds.py"],
)
mut(
    "T4",
    T,
    "retry also for starts whose grid did not grow (> made >=)",
    'len(r["grid"]) > len(tr.grid)',
    'len(r["grid"]) >= len(tr.grid)',
    ["tests/test_solver_defaults.py"],
)
mut(
    "T5",
    T,
    "one random start fewer when a first start is given (off by one)",
    "while len(out) < starts + (first is not None):",
    "while len(out) < starts:",
    ["tests/test_seeds.py", "tests/test_solver_defaults.py"],
)

A = "rabbit_pin/solver/adapters.py"
mut(
    "A1",
    A,
    "SQP certificate's radius 1.0 instead of 1e-2 (wrong default)",
    '"sqp": (({"radius": 1e-2, "maxiter": 100},)',
    '"sqp": (({"radius": 1.0, "maxiter": 100},)',
    SQP,
)
mut(
    "A2",
    A,
    "_sqp ignores the round's maxiter",
    'min(s.maxiter, options.get("maxiter", s.maxiter))',
    'options.get("maxiter", s.maxiter)',
    SQP,
)
mut(
    "A3",
    A,
    "_sqp records the scaled cost (scale dropped)",
    "s.record(T @ y, model.worst(), model.f * max(s.form.cost(s.x), 1e-9))",
    "s.record(T @ y, model.worst(), model.f)",
    SQP,
)

E = "rabbit_pin/formulations/ends.py"
mut(
    "E1",
    E,
    "free duration's lower bound row with the sign of lo lost",
    "h += [1.0, -lo / hi]",
    "h += [1.0, lo / hi]",
    FREE,
)
mut(
    "E2",
    E,
    "foot offset bound: + foot_margin instead of -",
    "half = 0.5 * p.stairs.tread - p.foot_margin\n            scale",
    "half = 0.5 * p.stairs.tread + p.foot_margin\n            scale",
    FREE,
)
mut(
    "E3",
    E,
    "foot row Jacobian: the offset's column dropped",
    "js = J0[0] + e_off",
    "js = J0[0]",
    FREE,
)
mut(
    "E4",
    E,
    "foot row: margin's sign lost at the stance tread's back riser",
    "xs - (-0.5 * w - m)",
    "xs - (-0.5 * w + m)",
    FREE,
)
mut(
    "E5",
    E,
    "duration_on_bound upper test made strict beyond tolerance",
    "T >= hi - tol else None",
    "T >= hi + tol else None",
    FREE,
)
mut(
    "E6",
    E,
    "foot height equality with the rise's sign lost at lift-off",
    "foot.position[0, 1] + h,",
    "foot.position[0, 1] - h,",
    FREE,
)

F = "rabbit_pin/formulations/free_time.py"
mut(
    "F1",
    F,
    "free T: ddq's derivative in T with the factor 2 dropped",
    "jddq = jddq - (2.0 * ddq / T)[:, :, None] * eT",
    "jddq = jddq - (ddq / T)[:, :, None] * eT",
    FREE,
)
mut(
    "F2",
    F,
    "end rows cache never invalidated",
    "if hit is None or not np.array_equal(hit[0], x):",
    "if hit is None:",
    FREE,
)
mut(
    "F3",
    F,
    "warm start keeps a neighbour's foot offset outside this problem's bounds",
    "float(np.clip(solution.problem.stairs.foot_offset, -half, half))",
    "float(solution.problem.stairs.foot_offset)",
    FREE + ["tests/test_sqp.py"],
)
mut("F4", F, "posture starts: duplicate postures not skipped", "and not known:", ":", FREE)
mut(
    "F5",
    F,
    "quadrature weights' derivative in T dropped",
    "dw = np.outer(self.quad_ws, self.ends.unit(self.ends.duration)) if self.free_T else None",
    "dw = None",
    FREE,
)

PS = "rabbit_pin/formulations/phase_steps.py"
mut(
    "PS1",
    PS,
    "phase span row the wrong way round (value and Jacobian)",
    "vals += [v, np.array([MIN_SPAN - span])]\n            jacs += [J, -dspan[None, :]]",
    "vals += [v, np.array([span - MIN_SPAN])]\n            jacs += [J, dspan[None, :]]",
    FREE + ["tests/test_formulations_phase.py"],
)
mut(
    "PS2",
    PS,
    "phase ends cache never invalidated",
    "if hit is None or not np.array_equal(hit[0], x):\n            hit = (np.array(x, dtype=float, copy=True), self.samples(",
    "if hit is None:\n            hit = (np.array(x, dtype=float, copy=True), self.samples(",
    FREE + ["tests/test_formulations_phase.py"],
)

PU = "rabbit_pin/formulations/push.py"
mut(
    "PU1",
    PU,
    "pushed rate's derivative through the inertia with its sign flipped",
    "D[self.rate] -= sign * push / inertia[0] ** 2 * dI[0]",
    "D[self.rate] += sign * push / inertia[0] ** 2 * dI[0]",
    FREE + ["tests/test_push_margin.py"],
)
mut(
    "PU2",
    PU,
    "push sigma's derivative not scaled by the push",
    "(dm00[0] * push if jac else None)",
    "(dm00[0] if jac else None)",
    FREE + ["tests/test_push_margin.py"],
)

I = "rabbit_pin/model/impact.py"
mut(
    "I1",
    I,
    "impact Jacobian: d(J_sw^T F) term with its sign flipped",
    "top[2:] -= (c_sw.T * (r_sw @ F)) @ c_sw",
    "top[2:] += (c_sw.T * (r_sw @ F)) @ c_sw",
    FREE + ["tests/test_model_impact.py"],
)
mut(
    "I2",
    I,
    "impact Jacobian: lift-off velocity's dJ/dq term dropped",
    "lift = d_jw(c_st, r_st, wp) @ m.A + J_st @ dy[:nv]",
    "lift = J_st @ dy[:nv]",
    FREE + ["tests/test_model_impact.py"],
)

ST = "rabbit_pin/stairs.py"
mut(
    "ST1",
    ST,
    "tread boxes moved by +offset instead of -offset",
    "lo, hi = (j - 0.5) * w - off, (j + 0.5) * w - off",
    "lo, hi = (j - 0.5) * w + off, (j + 0.5) * w + off",
    FREE + ["tests/test_stairs.py"],
)
mut(
    "ST2",
    ST,
    "foot offset bound made non-strict (a foot on the nosing accepted)",
    "if abs(self.foot_offset) >= 0.5 * self.tread:",
    "if abs(self.foot_offset) > 0.5 * self.tread:",
    FREE + ["tests/test_stairs.py"],
)

B = "rabbit_pin/body.py"
mut(
    "B1",
    B,
    "stairs_of keeps the problem's offset (offset not set on the copy)",
    '    object.__setattr__(stairs, "foot_offset", float(s.foot_offset))\n',
    "",
    FREE + ["tests/test_body_clearance.py"],
)
mut(
    "B2",
    B,
    "body rows' offset column with its sign flipped",
    "shift = offset_column(-gx[..., 0] / scale, s)",
    "shift = offset_column(gx[..., 0] / scale, s)",
    FREE + ["tests/test_body_clearance.py"],
)

L = "rabbit_pin/limits.py"
mut(
    "L1",
    L,
    "torso row q1 - q2 + q3 (sign of q3)",
    "TORSO_ROW = np.array([1.0, -1.0, -1.0, 0.0, 0.0])",
    "TORSO_ROW = np.array([1.0, -1.0, 1.0, 0.0, 0.0])",
    FREE + ["tests/test_limits.py"],
)
mut(
    "L2",
    L,
    "torso rows labelled joint_range",
    '["torso" if name == "torso" else "joint_range"]',
    '["joint_range"]',
    FREE + ["tests/test_limits.py"],
)

MF = "rabbit_pin/outputs/manifest.py"
mut(
    "U1",
    MF,
    "is_ours trusts the size alone (hash check skipped)",
    '    digest = file_digest(path)["sha256"]\n    return any(e["sha256"] == digest for e in known)',
    "    return True",
    OUT,
)
mut(
    "U2",
    MF,
    "manifest written in place, not atomically",
    'replace_with(folder / MANIFEST_NAME, lambda tmp: tmp.write_text(text, encoding="utf-8"))',
    '(folder / MANIFEST_NAME).write_text(text, encoding="utf-8")',
    OUT,
)
mut(
    "U3",
    MF,
    "_guarded needs both a run file name and a step folder (or made and)",
    'return path.name in RUN_FILES or folder_kind(path.parent) == "step"',
    'return path.name in RUN_FILES and folder_kind(path.parent) == "step"',
    OUT,
)
mut(
    "U4",
    MF,
    "record_files keeps manifest entries of files that are gone",
    'files = {n: e for n, e in manifest["files"].items() if regular_file(folder / n)}',
    'files = dict(manifest["files"])',
    OUT,
)

LK = "rabbit_pin/outputs/lock.py"
mut(
    "U5",
    LK,
    "stale stage test ignores the start token (a reused pid's stage kept)",
    "stale = not process_alive(int(m.group(1)), m.group(2))",
    "stale = not process_alive(int(m.group(1)))",
    OUT,
)
mut(
    "U6",
    LK,
    "legacy staging folders removed when young (> made <)",
    "> LEGACY_STAGE_AGE",
    "< LEGACY_STAGE_AGE",
    OUT,
)
mut(
    "U7",
    LK,
    "process_alive: a pid whose start token differs still counts as alive",
    'return now == "x" or now == token',
    "return True",
    OUT,
)

RN = "rabbit_pin/outputs/run.py"
mut(
    "U8",
    RN,
    "a failed run into an empty folder is written as solution.failed.json",
    "if not success and self.has_success:",
    "if not success:",
    OUT,
)
mut(
    "U9",
    RN,
    "solution.json not moved in last",
    '            staged.sort(key=lambda p: p.name == "solution.json")\n',
    "",
    OUT,
)
mut(
    "U10",
    RN,
    "commit's manifest written without the pending entries",
    "write_manifest(self.path, files, pending=new)",
    "write_manifest(self.path, files)",
    OUT,
)

PA = "rabbit_pin/outputs/paths.py"
mut(
    "U11",
    PA,
    "replace_with leaves mkstemp's 0600 mode (chmod dropped)",
    "        os.chmod(tmp, 0o644)\n",
    "",
    OUT,
)
mut(
    "U12",
    PA,
    "replace_with leaves its temporary file on failure",
    "        Path(tmp).unlink(missing_ok=True)\n        raise",
    "        raise",
    OUT,
)

SF = "rabbit_pin/solution_file.py"
mut(
    "U13",
    SF,
    "success check: not (v <= tol) made v > tol (NaN max_violation passes)",
    'if success and not metrics["max_violation"] <= feasibility_tol:',
    'if success and metrics["max_violation"] > feasibility_tol:',
    ["tests/test_file_validation.py", "tests/test_solution.py"],
)
mut(
    "U14",
    SF,
    "time order checked only for successes in time (or made and)",
    "success or basis == time_basis)",
    "success and basis == time_basis)",
    ["tests/test_file_validation.py", "tests/test_solution.py"],
)
mut(
    "U15",
    SF,
    "number lower bound made strict (wall_time 0 refused)",
    "math.isfinite(v)) or (low is not None and v < low)",
    "math.isfinite(v)) or (low is not None and v <= low)",
    ["tests/test_file_validation.py", "tests/test_solution.py"],
)
mut(
    "U16",
    SF,
    "metrics' extremes checked without the saved u (max_abs_u skipped)",
    '        "max_abs_u": np.abs(arr["u"]).max(axis=0),\n',
    "",
    ["tests/test_file_validation.py", "tests/test_solution.py"],
)

SIM = "rabbit_pin/simulate/files.py"
mut(
    "U17",
    SIM,
    "steps' times: a step starting where the last ended is refused (< made <=)",
    'if samples[i]["t"][0] < samples[i - 1]["t"][-1]:',
    'if samples[i]["t"][0] <= samples[i - 1]["t"][-1]:',
    OUT + ["tests/test_simulate.py", "tests/test_viewer.py"],
)
mut(
    "U18",
    SIM,
    "solution hash check on the folder path (a folder's solution never checked)",
    "target = _solution_file(Path(solution_path))",
    "target = Path(solution_path)",
    OUT + ["tests/test_simulate.py", "tests/test_viewer.py"],
)
mut(
    "U19",
    SIM,
    "solution path stored absolute, not relative",
    'extra["solution"] = os.path.relpath(where, path.parent.resolve())',
    'extra["solution"] = str(where)',
    OUT + ["tests/test_simulate.py"],
)

R = "rabbit_pin/simulate/rigid.py"
ENG = ["tests/test_engines.py", "tests/test_simulate.py", "tests/test_unilateral.py"]
mut(
    "R1",
    R,
    "impact cone admissibility without its tolerance",
    "edge = self.mu * F[1] + 1e-6 * max(1.0, abs(float(F[1])))",
    "edge = self.mu * F[1]",
    ENG,
)
mut(
    "R2",
    R,
    "impact admissibility: the old stance foot's lift-off check dropped",
    "abs(F[0]) <= edge and imp.liftoff_velocity[1] > 0)",
    "abs(F[0]) <= edge)",
    ENG,
)
mut(
    "R3",
    R,
    "push bound made strict (a push of exactly MAX_PUSH refused)",
    "np.all(np.abs(push) <= MAX_PUSH)",
    "np.all(np.abs(push) < MAX_PUSH)",
    ENG + ["tests/test_hostile_inputs.py"],
)
mut(
    "R4",
    R,
    "step slip flag: abs of F_x dropped",
    "np.any(np.abs(fx) > self.mu * fz + tol)",
    "np.any(fx > self.mu * fz + tol)",
    ENG,
)
mut(
    "R5",
    R,
    "initial contact check: abs of F_x dropped",
    "abs(g0[0]) > self.mu * g0[1]:",
    "g0[0] > self.mu * g0[1]:",
    ENG,
)
mut(
    "R6",
    R,
    "mu = 0 accepted (> made >=)",
    "(is_real(mu) and mu > 0)",
    "(is_real(mu) and mu >= 0)",
    ENG + ["tests/test_hostile_inputs.py"],
)

MJ = ["tests/test_engines.py", "tests/test_mujoco.py"]
mut(
    "M1",
    "rabbit_pin/mujoco/run.py",
    "MuJoCo model built with the solution's mu, not the one asked",
    "self.n_stairs + 1, self.mu, self.limit",
    "self.n_stairs + 1, sol.problem.limits.mu, self.limit",
    MJ,
)
mut(
    "M2",
    "rabbit_pin/mujoco/steps.py",
    "monitor's friction needed without abs of F_x",
    "abs(Fa[0]) / Fa[1]",
    "Fa[0] / Fa[1]",
    MJ,
)
mut(
    "M3",
    "rabbit_pin/mujoco/steps.py",
    "impact friction without abs of the tangential impulse",
    "float(abs(imp[0]) / imp[1])",
    "float(imp[0] / imp[1])",
    MJ,
)
mut(
    "M4",
    "rabbit_pin/mujoco/steps.py",
    "slip ending ignores the slide during the impact window",
    "max(self.slide, self.rep.impact_slide) > SLIP_DISTANCE",
    "self.slide > SLIP_DISTANCE",
    MJ,
)
mut(
    "M5",
    "rabbit_pin/mujoco/steps.py",
    "lost contact counted only for a pulling force (<= made <)",
    "if F[1] <= 0.0 else 0.0",
    "if F[1] < 0.0 else 0.0",
    MJ,
)
mut(
    "M6",
    "rabbit_pin/mujoco/cli.py",
    "CLI ignores --mu",
    "mu = sol.problem.limits.mu if args.mu is None else args.mu",
    "mu = sol.problem.limits.mu",
    MJ,
)
mut(
    "M7",
    "rabbit_pin/mujoco/run.py",
    "mu validation: finite check dropped (inf accepted)",
    "if mu is not None and not (np.isfinite(mu) and mu > 0):",
    "if mu is not None and not (mu > 0):",
    MJ,
)

MUTANTS = M

X = "rabbit_pin/solver/starts.py"
mut(
    "X1",
    X,
    "the random starts ignore the seed (always seed 0)",
    "rng = np.random.default_rng(seed)",
    "rng = np.random.default_rng(0)",
    ["tests/test_seeds.py"],
)
mut(
    "X2",
    "rabbit_pin/sweep/point.py",
    "the atlas's max |u| columns labelled in reverse (numbers not)",
    'row.update(zip(U_COLUMNS, map(float, sol.metrics["max_abs_u"]), strict=True))',
    'row.update(zip(U_COLUMNS[::-1], map(float, sol.metrics["max_abs_u"]), strict=True))',
    ["tests/test_columns.py"],
)
