#!/usr/bin/env python3
"""Same-machine baselines for issue 6: the paper's N = 4 spacecraft Cayley-form right-hand side
(12 -> 12) built with the best existing tools, compiled and timed on this machine.

  (a) CasADi SX -> C (CasADi's own code generator), gcc -O3 -march=native;
  (b) SymPy -> cse -> C (the PyDy practice: symbolic mass matrix and forcing vector, common
      subexpressions eliminated, a numeric Cholesky solve in C), gcc -O3 -march=native;
  (c) a numpy generic (runtime-N) implementation, derivatives by complex step;
  (d) CasADi's `jacobian` of (a) with respect to z = [q, w] (issue 12), generated to C and timed
      the same way, its output checked against central differences of the independent reference
      (results under "casadi_jacobian"; `cayley bench` reports our `rhs_jacobian` as
      ns_per_eval.jacobian in the same rounds).

Every baseline implements exactly the model of `models/models/spacecraft.toml` (the paper's
Eqs. (13)-(36), CONVENTIONS.md) with the parameters as run-time inputs, and the Table 2 route:
q' = A w, p = A^T (J A w + K), dT1/dq at fixed w, the gyroscopic term -vec([P, W]),
g = A^T (f + dT1/dq), (A^T J A) w' = g - gyro - (dp/dq) q'.

Each baseline's output is checked against an independent computation: the hand-written traditional
equations (Euler + two-body on [s', w', x, v]) converted to Cayley variables,
w' = A^-1 (q'' - A' w), with the time derivatives taken by complex step (exact to rounding).

Run:  python3 bench/baselines/run.py [--json FILE] [--models spacecraft,wheels] [--cayley CMD]
The script creates a virtual environment (default ~/.cache/cayley/bench-venv, override with
CAYLEY_BENCH_VENV) and pip-installs the pinned packages of requirements.txt into it on first use.
"""

import os
import subprocess
import sys
import venv

HERE = os.path.dirname(os.path.abspath(__file__))


def bootstrap():
    """Re-executes this script inside a venv that has the pinned requirements."""
    if os.environ.get("CAYLEY_BENCH_BOOTSTRAPPED") == "1":
        return
    env_dir = os.environ.get(
        "CAYLEY_BENCH_VENV", os.path.join(os.path.expanduser("~"), ".cache", "cayley", "bench-venv")
    )
    py = os.path.join(env_dir, "bin", "python")
    req = os.path.join(HERE, "requirements.txt")
    stamp = os.path.join(env_dir, "requirements.installed")
    want = open(req).read()
    if not os.path.exists(py):
        print(f"# creating virtual environment {env_dir}", file=sys.stderr)
        venv.EnvBuilder(with_pip=True).create(env_dir)
    if not os.path.exists(stamp) or open(stamp).read() != want:
        print(f"# pip install -r {req}", file=sys.stderr)
        subprocess.check_call([py, "-m", "pip", "install", "-q", "-r", req])
        with open(stamp, "w") as f:
            f.write(want)
    env = dict(os.environ, CAYLEY_BENCH_BOOTSTRAPPED="1")
    os.execve(py, [py, os.path.abspath(__file__)] + sys.argv[1:], env)


if __name__ == "__main__":
    bootstrap()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

M = 6  # degrees of freedom
N = 4  # M = N (N - 1) / 2

# ----------------------------------------------------------------------------------------------
# Parameters and state: the paper's default case (models/src/spacecraft.rs, CONVENTIONS.md).
# ----------------------------------------------------------------------------------------------

ER_KM = 6378.0
MU = 398600.4415 / ER_KM**3  # ER^3/s^2
R_ORBIT = 8000.0 / ER_KM  # ER
MEAN_MOTION = math.sqrt(MU / R_ORBIT**3)
INERTIA = [[100.0, 0.0, 0.0], [0.0, 200.0, 0.0], [0.0, 0.0, 200.0]]
MASS = 100.0
DAMPING = 0.1
INCLINATION = math.radians(30.0)
T_BENCH = 1800.0  # s: the benchmark state is the default case 30 min (about a quarter orbit) in

# p = [jp00, jp01, jp02, jp11, jp12, jp22, m, mu, n, k]
PARAMS = [
    INERTIA[0][0], INERTIA[0][1], INERTIA[0][2], INERTIA[1][1], INERTIA[1][2], INERTIA[2][2],
    MASS, MU, MEAN_MOTION, DAMPING,
]


def unpack_params(p):
    jp = [[p[0], p[1], p[2]], [p[1], p[3], p[4]], [p[2], p[4], p[5]]]
    return jp, p[6], p[7], p[8], p[9]


# ----------------------------------------------------------------------------------------------
# Small linear algebra on lists: works for CasADi SX scalars, SymPy expressions and numbers.
# ----------------------------------------------------------------------------------------------


def mm(a, b):
    return [[sum_(a[i][k] * b[k][j] for k in range(len(b))) for j in range(len(b[0]))]
            for i in range(len(a))]


def mv(a, v):
    return [sum_(a[i][k] * v[k] for k in range(len(v))) for i in range(len(a))]


def tr(a):
    return [list(r) for r in zip(*a)]


def dot(a, b):
    return sum_(x * y for x, y in zip(a, b))


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def sum_(it):
    it = list(it)
    s = it[0]
    for x in it[1:]:
        s = s + x
    return s


def eye(n):
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]


def madd(a, b, sb=1.0):
    return [[x + sb * y for x, y in zip(ra, rb)] for ra, rb in zip(a, b)]


def mscale(a, s):
    return [[s * x for x in r] for r in a]


def skew3(s):
    return [[0.0, -s[2], s[1]], [s[2], 0.0, -s[0]], [-s[1], s[0], 0.0]]


def skew4(q):
    """CONVENTIONS.md: Q = [[0, -q6, q5, -q4], [q6, 0, -q3, q2], [-q5, q3, 0, -q1], [q4, -q2, q1, 0]]."""
    return [[0.0, -q[5], q[4], -q[3]],
            [q[5], 0.0, -q[2], q[1]],
            [-q[4], q[2], 0.0, -q[0]],
            [q[3], -q[1], q[0], 0.0]]


def vec4(u):
    """Inverse of skew4 (reads the lower/upper entries that hold +q_j)."""
    return [u[3][2], u[1][3], u[2][1], u[3][0], u[0][2], u[1][0]]


def cayley_a(q):
    """A(q), Eqs. (8)-(10): column m is vec(1/2 (I + Q) skew(e_m) (I - Q))."""
    qm = skew4(q)
    ip = madd(eye(4), qm)
    im = madd(eye(4), qm, -1.0)
    cols = []
    for m in range(M):
        e = [1.0 if i == m else 0.0 for i in range(M)]
        cols.append(vec4(mscale(mm(mm(ip, skew4(e)), im), 0.5)))
    return tr(cols)


# ----------------------------------------------------------------------------------------------
# The model (models/models/spacecraft.toml): J, K, T0 of Eq. (21) and f of Eq. (36).
# ----------------------------------------------------------------------------------------------


def mrp_parts(s):
    ss = dot(s, s)
    sk = skew3(s)
    d2 = (1.0 + ss) * (1.0 + ss)
    b = mscale(madd(madd(mscale(eye(3), 1.0 - ss), sk, -2.0),
                    [[2.0 * s[i] * s[j] for j in range(3)] for i in range(3)]), 4.0 / d2)
    c1 = madd(eye(3), mscale(madd(mscale(mm(sk, sk), 8.0), mscale(sk, 4.0 * (1.0 - ss)), -1.0),
                             1.0 / d2))
    return b, c1


def model_jkt0(q, p):
    jp, m, mu, n, k = unpack_params(p)
    b, c1 = mrp_parts(q[0:3])
    bt = tr(b)
    wbar = [n * c1[i][2] for i in range(3)]
    jrot = mm(bt, mm(jp, b))
    j = [[0.0] * 6 for _ in range(6)]
    for r in range(3):
        for c in range(3):
            j[r][c] = jrot[r][c]
        j[3 + r][3 + r] = m
    kk = mv(bt, mv(jp, wbar)) + [0.0, 0.0, 0.0]
    t0 = 0.5 * dot(wbar, mv(jp, wbar))
    return j, kk, t0


def model_f(q, qd, p, sqrt):
    jp, m, mu, n, k = unpack_params(p)
    b, c1 = mrp_parts(q[0:3])
    x = q[3:6]
    wbar = [n * c1[i][2] for i in range(3)]
    w = [bi + wi for bi, wi in zip(mv(b, qd[0:3]), wbar)]
    r = sqrt(dot(x, x))
    mu_r3 = mu / (r * r * r)
    a = [c1[i][0] for i in range(3)]
    g = cross(a, mv(jp, a))
    torque = [3.0 * mu_r3 * gi - k * wi for gi, wi in zip(g, w)]
    force = [-mu_r3 * m * xi for xi in x]
    return mv(tr(b), torque) + force


def table2_parts(model, q, w, p, sqrt):
    """The Table 2 pieces that need no derivative: A, q', J, K, T1, p, M = A^T J A, f, gyro."""
    a = cayley_a(q)
    qd = mv(a, w)
    j, kk, t0 = model.jkt0(q, p)
    jqd_k = [x + y for x, y in zip(mv(j, qd), kk)]
    t1 = 0.5 * dot(qd, mv(j, qd)) + dot(qd, kk) + t0
    mom = mv(tr(a), jqd_k)
    mass = mm(tr(a), mm(j, a))
    f = model.forces(q, qd, p, sqrt)
    pm, om = skew4(mom), skew4(w)
    comm = madd(mm(pm, om), mm(om, pm), -1.0)
    gyro = [-x for x in vec4(comm)]
    return dict(a=a, qd=qd, t1=t1, p=mom, mass=mass, f=f, gyro=gyro)


# ----------------------------------------------------------------------------------------------
# The independent reference: traditional equations converted to Cayley variables.
# ----------------------------------------------------------------------------------------------


def traditional_rhs(y):
    """[s', w', x, v]' (models/src/spacecraft.rs): s' = A'(s)(w - n C1 e3), J'w' = M - w x J'w,
    x' = v, v' = -mu x / |x|^3, M = 3 mu/|x|^3 a x J'a - k w, a = C1 e1."""
    jp, m, mu, n, k = unpack_params(PARAMS)
    s, w, x, v = y[0:3], y[3:6], y[6:9], y[9:12]
    _, c1 = mrp_parts(list(s))
    a = np.array([c1[i][0] for i in range(3)])
    jpm = np.array(jp)
    mu_r3 = mu / (x @ x) ** 1.5
    torque = 3.0 * mu_r3 * np.cross(a, jpm @ a) - k * w
    sdot = mrp_kin(s, w)
    wdot = np.linalg.solve(jpm, torque - np.cross(w, jpm @ w))
    return np.concatenate([sdot, wdot, v, -mu_r3 * x])


def mrp_kin(s, w):
    """s' = A'(s) (w - n C1(s) e3), A' = 1/4 ((1 - s.s) I + 2 [s x] + 2 s s^T); complex-safe."""
    ss = s @ s
    ap = 0.25 * ((1.0 - ss) * np.eye(3) + 2.0 * np.array(skew3(list(s))) + 2.0 * np.outer(s, s))
    _, c1 = mrp_parts(list(s))
    wbar = MEAN_MOTION * np.array([c1[i][2] for i in range(3)])
    return ap @ (w - wbar)


def benchmark_state():
    """The default case integrated to T_BENCH with classical RK4 (h = 0.25 s)."""
    s0 = np.array([0.0, 0.0, math.tan(math.radians(-10.0) / 4.0)])
    _, c1 = mrp_parts(list(s0))
    w0 = MEAN_MOTION * np.array([c1[i][2] for i in range(3)])
    vc = math.sqrt(MU / R_ORBIT)
    x0 = np.array([R_ORBIT, 0.0, 0.0])
    v0 = vc * np.array([0.0, math.cos(INCLINATION), math.sin(INCLINATION)])
    y = np.concatenate([s0, w0, x0, v0])
    h = 0.25
    for _ in range(int(round(T_BENCH / h))):
        k1 = traditional_rhs(y)
        k2 = traditional_rhs(y + 0.5 * h * k1)
        k3 = traditional_rhs(y + 0.5 * h * k2)
        k4 = traditional_rhs(y + h * k3)
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


def to_cayley(y):
    s, w, x, v = y[0:3], y[3:6], y[6:9], y[9:12]
    q = np.concatenate([s, x])
    qd = np.concatenate([mrp_kin(s, w), v])
    return np.concatenate([q, np.linalg.solve(np.array(cayley_a(list(q))), qd)])


def from_cayley(z):
    """Cayley state -> traditional state (w' = B' s' + n C1 e3, v = x')."""
    q, om = z[0:6], z[6:12]
    qd = np.array(cayley_a(list(q))) @ om
    b, c1 = mrp_parts(list(q[0:3]))
    wbar = MEAN_MOTION * np.array([c1[i][2] for i in range(3)])
    w = np.array(b) @ qd[0:3] + wbar
    return np.concatenate([q[0:3], w, q[3:6], qd[3:6]])


def reference_cayley_rhs(z):
    """[q', w'] from the traditional equations: q'' by complex step of s' = h(s, w') along
    (s', w'), A' w by complex step of A(q) along q'; w' = A^-1 (q'' - A' w)."""
    eps = 1e-30
    y = from_cayley(z)
    yd = traditional_rhs(y)
    q, om = z[0:6], z[6:12]
    a = np.array(cayley_a(list(q)))
    qd = a @ om
    sdd = np.imag(mrp_kin(y[0:3] + 1j * eps * yd[0:3], y[3:6] + 1j * eps * yd[3:6])) / eps
    qdd = np.concatenate([sdd, yd[9:12]])
    adot = np.imag(np.array(cayley_a(list(q + 1j * eps * qd)))) / eps
    return np.concatenate([qd, np.linalg.solve(a, qdd - adot @ om)])


def rel_err(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ----------------------------------------------------------------------------------------------
# The momentum-wheel satellite (models/models/wheels.toml, models/src/wheels.rs).
# ----------------------------------------------------------------------------------------------

# p = [jb00, jb01, jb02, jb11, jb12, jb22, ja, jt, u1, u2, u3, m_ext1, m_ext2, m_ext3]; the inputs
# u (internal wheel moments) and m_ext (external moment) are run-time inputs like the parameters.
WHEELS_PARAMS = [100.0, 0.0, 0.0, 100.0, 0.0, 100.0, 10.0, 1.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0]
WHEELS_T_BENCH = 5.0


def crp_b(q):
    """B' = 2/(1 + q.q) (I - [q x]), the inverse of the CRP kinematics."""
    return mscale(madd(eye(3), skew3(q), -1.0), 2.0 / (1.0 + dot(q, q)))


def wheels_jkt0(q, p):
    """Eq. (40): J = [[B'^T J' B', J_a B'^T], [J_a B', J_a I]], J' = J_b + (J_a + 2 J_t) I."""
    jb = [[p[0], p[1], p[2]], [p[1], p[3], p[4]], [p[2], p[4], p[5]]]
    ja, jt = p[6], p[7]
    jp = madd(jb, mscale(eye(3), ja + 2.0 * jt))
    b = crp_b(q[0:3])
    bt = tr(b)
    j11 = mm(bt, mm(jp, b))
    j = [[0.0] * 6 for _ in range(6)]
    for r in range(3):
        for c in range(3):
            j[r][c] = j11[r][c]
            j[r][3 + c] = ja * bt[r][c]
            j[3 + r][c] = ja * b[r][c]
        j[3 + r][3 + r] = ja
    return j, [0.0] * 6, 0.0


def wheels_f(q, qd, p, sqrt):
    """Eq. (44): f = [B'^T M, u]."""
    return mv(tr(crp_b(q[0:3])), p[11:14]) + list(p[8:11])


def crp_kin(qa, w):
    """q' = 1/2 (I + [q x] + q q^T) w_b; complex-safe."""
    return 0.5 * (w + np.cross(qa, w) + qa * (qa @ w))


def wheels_traditional_rhs(y):
    """[q', w_b, th, th']' (models/src/wheels.rs): (J_b + 2 J_t I) w_b' = M - u - w_b x (J' w_b +
    J_a th'), th'' = u/J_a - w_b'."""
    p = WHEELS_PARAMS
    jb = np.array([[p[0], p[1], p[2]], [p[1], p[3], p[4]], [p[2], p[4], p[5]]])
    ja, jt, u, mext = p[6], p[7], np.array(p[8:11]), np.array(p[11:14])
    qa, w, thd = y[0:3], y[3:6], y[9:12]
    h = (jb + (ja + 2.0 * jt) * np.eye(3)) @ w + ja * thd
    wdot = np.linalg.solve(jb + 2.0 * jt * np.eye(3), mext - u - np.cross(w, h))
    return np.concatenate([crp_kin(qa, w), wdot, thd, u / ja - wdot])


def wheels_state():
    """The paper's case (0.1 rad/s about b1, 5 N m on wheel 2) at 5 s, RK4 with h = 1 ms."""
    y = np.zeros(12)
    y[3] = 0.1
    h = 1e-3
    for _ in range(int(round(WHEELS_T_BENCH / h))):
        k1 = wheels_traditional_rhs(y)
        k2 = wheels_traditional_rhs(y + 0.5 * h * k1)
        k3 = wheels_traditional_rhs(y + 0.5 * h * k2)
        k4 = wheels_traditional_rhs(y + h * k3)
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


def wheels_to_cayley(y):
    q = np.concatenate([y[0:3], y[6:9]])
    qd = np.concatenate([crp_kin(y[0:3], y[3:6]), y[9:12]])
    return np.concatenate([q, np.linalg.solve(np.array(cayley_a(list(q))), qd)])


def wheels_reference_cayley_rhs(z):
    """As reference_cayley_rhs, from the traditional wheel equations."""
    eps = 1e-30
    q, om = z[0:6], z[6:12]
    a = np.array(cayley_a(list(q)))
    qd = a @ om
    wb = np.array(crp_b(list(q[0:3]))) @ qd[0:3]
    y = np.concatenate([q[0:3], wb, q[3:6], qd[3:6]])
    yd = wheels_traditional_rhs(y)
    qadd = np.imag(crp_kin(y[0:3] + 1j * eps * yd[0:3], y[3:6] + 1j * eps * yd[3:6])) / eps
    qdd = np.concatenate([qadd, yd[9:12]])
    adot = np.imag(np.array(cayley_a(list(q + 1j * eps * qd)))) / eps
    return np.concatenate([qd, np.linalg.solve(a, qdd - adot @ om)])


class Model:
    """One benchmarked model: its Eq. (21)-style J, K, T0 and forces, parameters, benchmark state
    and the independent traditional reference."""

    def __init__(self, name, params, t_bench, jkt0, forces, state, to_cay, reference):
        self.name, self.params, self.t_bench = name, params, t_bench
        self.jkt0, self.forces = jkt0, forces
        self.state, self.to_cayley, self.reference = state, to_cay, reference


MODELS = {
    "spacecraft": Model("spacecraft", PARAMS, T_BENCH, model_jkt0, model_f, benchmark_state,
                        to_cayley, reference_cayley_rhs),
    "wheels": Model("wheels", WHEELS_PARAMS, WHEELS_T_BENCH, wheels_jkt0, wheels_f, wheels_state,
                    wheels_to_cayley, wheels_reference_cayley_rhs),
}


# ----------------------------------------------------------------------------------------------
# Counting floating-point operations in generated C (negations free, as in cayley's OpCounts).
# ----------------------------------------------------------------------------------------------

TOKEN = re.compile(r"\d+\.\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|\d+(?:[eE][+-]?\d+)?"
                   r"|[A-Za-z_]\w*|\+=|-=|\*=|/=|==|<=|>=|&&|\|\||->|\+\+|--|[-+*/=(),;\[\]{}<>?:!&]")
CALLS = {"sqrt": "sqrt", "pow": "other", "sin": "trig", "cos": "trig", "tan": "trig",
         "exp": "other", "log": "other", "fabs": "other", "casadi_sq": "mul"}


def count_c_ops(body):
    """Counts +, -, *, / (binary), compound assignments and math calls in C statements."""
    body = re.sub(r"/\*.*?\*/", " ", body, flags=re.S)
    body = re.sub(r"//[^\n]*", " ", body)
    toks = TOKEN.findall(body)
    counts = dict(add=0, mul=0, div=0, sqrt=0, trig=0, other=0)
    prev = None
    for i, t in enumerate(toks):
        unary_ctx = prev is None or prev in ("(", ",", "=", "return", "[", "?", ":", "+", "-", "*",
                                             "/", "+=", "-=", "*=", "/=")
        if t in ("+", "-") and not unary_ctx:
            counts["add"] += 1
        elif t == "*" and not unary_ctx:
            counts["mul"] += 1
        elif t == "/":
            counts["div"] += 1
        elif t in ("+=", "-="):
            counts["add"] += 1
        elif t == "*=":
            counts["mul"] += 1
        elif t == "/=":
            counts["div"] += 1
        elif t in CALLS and i + 1 < len(toks) and toks[i + 1] == "(":
            counts[CALLS[t]] += 1
        prev = t
    counts["flops"] = sum(counts[k] for k in ("add", "mul", "div", "sqrt", "trig", "other"))
    return counts


def function_body(c_source, signature_start):
    """The text between the braces of the C function whose definition starts with the given text."""
    i = c_source.index("{", c_source.index(signature_start))
    depth = 0
    for j in range(i, len(c_source)):
        depth += {"{": 1, "}": -1}.get(c_source[j], 0)
        if depth == 0:
            return c_source[i + 1:j]
    raise ValueError("unbalanced braces")


# ----------------------------------------------------------------------------------------------
# Compiling and timing
# ----------------------------------------------------------------------------------------------

CFLAGS = ["-O3", "-march=native"]
# Every compiled baseline: (result dict, command); main() re-times them in alternating rounds.
TIMED = []


def compile_and_time(workdir, name, c_source, z, p, nout=12):
    src = os.path.join(workdir, f"{name}.c")
    with open(src, "w") as f:
        f.write(c_source)
    exe = os.path.join(workdir, f"{name}_bench")
    harness = os.path.join(HERE, "harness.c")
    t0 = time.perf_counter()
    subprocess.check_call(["gcc", *CFLAGS, "-c", src, "-o", src[:-2] + ".o"])
    harness_o = os.path.join(workdir, f"harness_{nout}.o")
    subprocess.check_call(["gcc", *CFLAGS, f"-DNOUT={nout}", "-c", harness, "-o", harness_o])
    subprocess.check_call(["gcc", "-o", exe, src[:-2] + ".o", harness_o, "-lm"])
    compile_s = time.perf_counter() - t0
    inp = os.path.join(workdir, f"{name}_input.txt")
    with open(inp, "w") as f:
        f.write(" ".join(repr(float(v)) for v in list(z) + list(p)) + "\n")
    res = json.loads(subprocess.check_output([exe, inp]))
    res["compile_s"] = compile_s
    res["round_medians"] = [res["ns_per_eval"]]
    TIMED.append((res, [exe, inp]))
    return res


def median(v):
    v = sorted(v)
    return v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])


def alternate_rounds(rounds, cayley_cmds):
    """Re-times every compiled baseline (and each `cayley bench --json` command of
    `cayley_cmds`, a dict model -> command) in `rounds` alternating rounds, so that all of them see
    the same machine load; each result's ns_per_eval becomes the median of its round medians.
    Returns the `cayley bench` results per model."""
    cayley = {m: [] for m in cayley_cmds}
    for r in range(rounds):
        if r > 0:
            for res, cmd in TIMED:
                again = json.loads(subprocess.check_output(cmd))
                res["round_medians"].append(again["ns_per_eval"])
                res["min"] = min(res["min"], again["min"])
        for m, cmd in cayley_cmds.items():
            cayley[m].append(json.loads(subprocess.check_output(cmd, shell=True)))
    for res, _ in TIMED:
        res["ns_per_eval"] = median(res["round_medians"])
    out = {}
    for m, runs in cayley.items():
        keys = runs[0]["ns_per_eval"].keys()
        out[m] = dict(
            command=cayley_cmds[m],
            rounds=[c["ns_per_eval"] for c in runs],
            ns_per_eval={k: median([c["ns_per_eval"][k] for c in runs]) for k in keys},
            flops=runs[0].get("flops"),
        )
    return out


# ----------------------------------------------------------------------------------------------
# (a) CasADi
# ----------------------------------------------------------------------------------------------



def casadi_op_counts(fun):
    """Operation counts of an SX Function from its algorithm (one C statement per instruction)."""
    import casadi as ca
    kinds = {ca.OP_ADD: "add", ca.OP_SUB: "add", ca.OP_MUL: "mul", ca.OP_DIV: "div",
             ca.OP_SQ: "mul", ca.OP_SQRT: "sqrt", ca.OP_SIN: "trig", ca.OP_COS: "trig",
             ca.OP_TWICE: "mul", ca.OP_INV: "div"}
    free = {ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_NEG, ca.OP_ASSIGN, ca.OP_PARAMETER}
    counts = dict(add=0, mul=0, div=0, sqrt=0, trig=0, other=0)
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        if op in kinds:
            counts[kinds[op]] += 1
        elif op not in free:
            counts["other"] += 1
    counts["flops"] = sum(counts[k] for k in ("add", "mul", "div", "sqrt", "trig", "other"))
    return counts


def build_casadi(model, solver, cse, jacobian=False):
    """The Table 2 RHS in CasADi SX: dT1/dq by ca.gradient (reverse AD on the expression graph),
    (dp/dq) q' by ca.jtimes (forward AD), (A^T J A) w' = b solved by `solver` (`ca.solve`, or an
    LDL^T unrolled on the SX graph); with `cse`, CasADi's own common-subexpression elimination
    (`ca.cse`) is applied to the outputs before code generation. With `jacobian`, the function
    is CasADi's `ca.jacobian` of that RHS with respect to z = [q, w] (12 x 12, CasADi's sparse
    output: only its structural nonzeros are stored, column by column), named `cayley_jac`."""
    import casadi as ca
    qs = ca.SX.sym("q", M)
    ws = ca.SX.sym("w", M)
    ps = ca.SX.sym("p", len(model.params))
    q = [qs[i] for i in range(M)]
    w = [ws[i] for i in range(M)]
    p = [ps[i] for i in range(len(model.params))]
    parts = table2_parts(model, q, w, p, ca.sqrt)
    qd = ca.vertcat(*parts["qd"])
    t1 = parts["t1"]
    mom = ca.vertcat(*parts["p"])
    dt1 = ca.gradient(t1, qs)
    pdot = ca.jtimes(mom, qs, qd)
    a = ca.SX(M, M)
    for i in range(M):
        for j in range(M):
            a[i, j] = parts["a"][i][j]
    g = ca.mtimes(a.T, ca.vertcat(*parts["f"]) + dt1)
    b = g - ca.vertcat(*parts["gyro"]) - pdot
    mass = ca.SX(M, M)
    for i in range(M):
        for j in range(M):
            mass[i, j] = parts["mass"][i][j]
    if solver == "solve":
        wdot = ca.solve(mass, b)
    else:  # explicit LDL^T of the symmetric matrix, unrolled on the SX graph
        wdot = ldlt_solve([[mass[i, j] for j in range(M)] for i in range(M)],
                          [b[i] for i in range(M)])
        wdot = ca.vertcat(*wdot)
    z = ca.vertcat(qs, ws)
    out = ca.vertcat(qd, wdot)
    if jacobian:
        # z was assembled from qs and ws, so differentiate with respect to both and stack.
        out = ca.horzcat(ca.jacobian(out, qs), ca.jacobian(out, ws))
    if cse:
        out = ca.cse(out)
    return ca.Function("cayley_jac" if jacobian else "cayley_rhs", [z, ps], [out])


def ldlt_solve(a, b):
    """Solves a x = b for symmetric a by an unrolled LDL^T (lower triangle only)."""
    n = len(b)
    lo = [[None] * n for _ in range(n)]
    d = [None] * n
    for j in range(n):
        dj = a[j][j]
        for k in range(j):
            dj = dj - lo[j][k] * lo[j][k] * d[k]
        d[j] = dj
        for i in range(j + 1, n):
            lij = a[i][j]
            for k in range(j):
                lij = lij - lo[i][k] * lo[j][k] * d[k]
            lo[i][j] = lij / dj
    y = list(b)
    for i in range(n):
        for k in range(i):
            y[i] = y[i] - lo[i][k] * y[k]
    x = [y[i] / d[i] for i in range(n)]
    for i in reversed(range(n)):
        for k in range(i + 1, n):
            x[i] = x[i] - lo[k][i] * x[k]
    return x


def run_casadi(model, workdir, z, p, ref):
    import casadi as ca
    results = {}
    for solver, cse in (("solve", False), ("solve", True), ("ldlt", False), ("ldlt", True)):
        t0 = time.perf_counter()
        fun = build_casadi(model, solver, cse)
        variant = solver + ("+cse" if cse else "")
        name = f"{model.name}_casadi_{solver}{'_cse' if cse else ''}"
        cg = ca.CodeGenerator(name + "_gen.c", {"with_header": False})
        cg.add(fun)
        gen_c = cg.dump()
        gen_s = time.perf_counter() - t0
        wrapper = f"""
void bench_rhs(const double z[12], const double *p, double out[12]) {{
  static casadi_real w[{max(fun.sz_w(), 1)}];
  static casadi_int iw[{max(fun.sz_iw(), 1)}];
  const casadi_real *arg[{max(fun.sz_arg(), 2)}] = {{z, p}};
  casadi_real *res[{max(fun.sz_res(), 1)}] = {{out}};
  cayley_rhs(arg, res, iw, w, 0);
}}
"""
        timing = compile_and_time(workdir, name, gen_c + wrapper, z, p)
        direct = np.array(fun(z, p)).ravel()
        results[variant] = dict(
            timing=timing,
            flops=casadi_op_counts(fun),
            c_flops=count_c_ops(function_body(gen_c, "static int casadi_f0")),
            generation_s=gen_s,
            err_vs_traditional=rel_err(timing["out"], ref),
            err_python_vs_c=rel_err(direct, timing["out"]),
            c_lines=gen_c.count("\n"),
        )
    return results


def reference_jacobian(model, z):
    """The Jacobian of the independent reference RHS (traditional equations converted to Cayley
    variables) by central differences, h_j = eps^(1/3) max(|z_j|, 0.1): truncation and rounding
    both ~eps^(2/3) ~ 4e-11 relative, so agreement to ~1e-8 checks every entry."""
    z = np.asarray(z, float)
    cols = []
    for j in range(len(z)):
        h = np.finfo(float).eps ** (1.0 / 3.0) * max(abs(z[j]), 0.1)
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        cols.append((model.reference(zp) - model.reference(zm)) / (zp[j] - zm[j]))
    return np.array(cols).T


def run_casadi_jacobian(model, workdir, z, p, solver):
    """CasADi's `jacobian` of the Table 2 RHS (with `ca.cse`), generated to C and timed like the
    RHS; its C output (CasADi's nonzeros, densified here) checked against central differences of
    the independent reference."""
    import casadi as ca
    t0 = time.perf_counter()
    fun = build_casadi(model, solver, True, jacobian=True)
    name = f"{model.name}_casadi_{solver}_cse_jacobian"
    cg = ca.CodeGenerator(name + "_gen.c", {"with_header": False})
    cg.add(fun)
    gen_c = cg.dump()
    gen_s = time.perf_counter() - t0
    sp = fun.sparsity_out(0)
    nnz = sp.nnz()
    wrapper = f"""
void bench_rhs(const double z[12], const double *p, double out[{nnz}]) {{
  static casadi_real w[{max(fun.sz_w(), 1)}];
  static casadi_int iw[{max(fun.sz_iw(), 1)}];
  const casadi_real *arg[{max(fun.sz_arg(), 2)}] = {{z, p}};
  casadi_real *res[{max(fun.sz_res(), 1)}] = {{out}};
  cayley_jac(arg, res, iw, w, 0);
}}
"""
    timing = compile_and_time(workdir, name, gen_c + wrapper, z, p, nout=nnz)
    rows, cols = sp.get_triplet()
    dense = np.zeros((12, 12))
    dense[rows, cols] = timing["out"][:nnz]
    direct = np.array(fun(z, p).full())
    ref = reference_jacobian(model, z)
    timing["out"] = dense.ravel().tolist()
    return dict(
        timing=timing,
        nnz=nnz,
        flops=casadi_op_counts(fun),
        c_flops=count_c_ops(function_body(gen_c, "static int casadi_f0")),
        generation_s=gen_s,
        err_vs_traditional=rel_err(dense, ref),
        err_python_vs_c=rel_err(direct, dense),
        c_lines=gen_c.count("\n"),
    )


# ----------------------------------------------------------------------------------------------
# (b) SymPy -> cse -> C with a numeric Cholesky solve (PyDy practice)
# ----------------------------------------------------------------------------------------------


def sympy_printer():
    from sympy.printing.c import C99CodePrinter

    class Printer(C99CodePrinter):
        """C99 with integer powers as products (what a careful user would do; `pow` calls with
        integer exponents are not expanded by gcc without -ffast-math)."""

        def _print_Pow(self, expr):
            b, e = expr.as_base_exp()
            if e.is_Integer and 0 < abs(int(e)) <= 8:
                base = self.parenthesize(b, 100)
                prod = "*".join([base] * abs(int(e)))
                return prod if e > 0 else f"1.0/({prod})"
            if e == 0.5:
                return f"sqrt({self._print(b)})"
            if e == -0.5:
                return f"1.0/sqrt({self._print(b)})"
            return super()._print_Pow(expr)

    return Printer()


def cholesky_c(n, mat_name, rhs_name, out_name):
    """Unrolled numeric Cholesky solve of the SPD n x n matrix (lower triangle m[i*n+j], i >= j)."""
    lines = []
    for j in range(n):
        s = f"{mat_name}[{j * n + j}]"
        for k in range(j):
            s += f" - ch_l{j}_{k}*ch_l{j}_{k}"
        lines.append(f"const double ch_l{j}_{j} = sqrt({s});")
        lines.append(f"const double ch_il{j} = 1.0/ch_l{j}_{j};")
        for i in range(j + 1, n):
            s = f"{mat_name}[{i * n + j}]"
            for k in range(j):
                s += f" - ch_l{i}_{k}*ch_l{j}_{k}"
            lines.append(f"const double ch_l{i}_{j} = ({s})*ch_il{j};")
    for i in range(n):
        s = f"{rhs_name}[{i}]"
        for k in range(i):
            s += f" - ch_l{i}_{k}*ch_y{k}"
        lines.append(f"const double ch_y{i} = ({s})*ch_il{i};")
    for i in reversed(range(n)):
        s = f"ch_y{i}"
        for k in range(i + 1, n):
            s += f" - ch_l{k}_{i}*ch_x{k}"
        lines.append(f"const double ch_x{i} = ({s})*ch_il{i};")
        lines.append(f"{out_name}[{i}] = ch_x{i};")
    return "\n".join("  " + ln for ln in lines)


def run_sympy(model, workdir, z, p, ref):
    import sympy as sp
    t0 = time.perf_counter()
    q = list(sp.symbols("q0:6", real=True))
    w = list(sp.symbols("w0:6", real=True))
    ps = list(sp.symbols(f"p0:{len(model.params)}", real=True))
    parts = table2_parts(model, q, w, ps, sp.sqrt)
    sympify = lambda x: sp.sympify(x)  # noqa: E731
    qd = [sympify(x) for x in parts["qd"]]
    t1 = sympify(parts["t1"])
    mom = [sympify(x) for x in parts["p"]]
    dt1 = [sp.diff(t1, qi) for qi in q]
    pdot = [sum(sp.diff(pk, q[s]) * qd[s] for s in range(M)) for pk in mom]
    a = parts["a"]
    fpd = [sympify(fr) + dr for fr, dr in zip(parts["f"], dt1)]
    g = [sum(sympify(a[r][k]) * fpd[r] for r in range(M)) for k in range(M)]
    b = [g[k] - sympify(parts["gyro"][k]) - pdot[k] for k in range(M)]
    mass_lower = [sympify(parts["mass"][i][j]) for i in range(M) for j in range(i + 1)]
    derive_s = time.perf_counter() - t0
    t1_ = time.perf_counter()
    repl, reduced = sp.cse(qd + mass_lower + b)
    cse_s = time.perf_counter() - t1_
    pr = sympy_printer()
    lines = ["#include <math.h>",
             "void bench_rhs(const double z[12], const double *p, double out[12]) {"]
    for i in range(M):
        lines.append(f"  const double q{i} = z[{i}];")
        lines.append(f"  const double w{i} = z[{6 + i}];")
    for i in range(len(model.params)):
        lines.append(f"  const double p{i} = p[{i}];")
    body = []
    for sym, ex in repl:
        body.append(f"  const double {sym} = {pr.doprint(ex)};")
    for i in range(M):
        body.append(f"  out[{i}] = {pr.doprint(reduced[i])};")
    body.append(f"  double mm[{M * M}];")
    k = M
    for i in range(M):
        for j in range(i + 1):
            body.append(f"  mm[{i * M + j}] = {pr.doprint(reduced[k])};")
            k += 1
    body.append(f"  double bb[{M}];")
    for i in range(M):
        body.append(f"  bb[{i}] = {pr.doprint(reduced[k])};")
        k += 1
    body.append(cholesky_c(M, "mm", "bb", "out_w"))
    text = "\n".join(lines + ["  double *out_w = out + 6;"] + body + ["}"]) + "\n"
    gen_s = time.perf_counter() - t0
    timing = compile_and_time(workdir, f"{model.name}_sympy_cse", text, z, p)
    ops = count_c_ops("\n".join(body))
    chol_ops = count_c_ops(cholesky_c(M, "mm", "bb", "out_w"))
    return dict(
        timing=timing,
        flops=ops,
        cholesky_flops=chol_ops["flops"],
        generation_s=gen_s,
        derive_s=derive_s,
        cse_s=cse_s,
        err_vs_traditional=rel_err(timing["out"], ref),
        c_lines=text.count("\n"),
    )


# ----------------------------------------------------------------------------------------------
# (c) numpy generic implementation (runtime N, complex-step derivatives)
# ----------------------------------------------------------------------------------------------


class NumpyGeneric:
    """A generic Cayley-form RHS for any N, written the way a numpy user would: chi of Eq. (3),
    A(q) from Eq. (8) by batched matrix products, the model's J, K, T0, f as array functions, and
    the q-derivatives (dT1/dq at fixed w, (dp/dq) q') by complex step, all M + 1 perturbed
    evaluations in one batch; numpy.linalg.solve for w'."""

    def __init__(self, m, params):
        n = int(round((1 + math.sqrt(1 + 8 * m)) / 2))
        assert n * (n - 1) // 2 == m
        self.m, self.n = m, n
        chi = np.zeros((m, n, n))
        for i in range(1, n + 1):
            for k in range(1, n + 1):
                if i == k:
                    continue
                x, y = max(i, k), min(i, k)
                zz = y * y / 2 + (0.5 - n) * y - x + n * n / 2 + n / 2 + 1
                chi[int(round(zz)) - 1, i - 1, k - 1] = (-1) ** (i + k) * np.sign(k - i)
        self.chi = chi
        self.basis = np.einsum("jik,cj->cik", chi, np.eye(m))  # skew(e_c), (m, n, n)
        jp, self.mass_, self.mu, self.nm, self.k = unpack_params(params)
        self.jp = np.array(jp)
        self.h = 1e-30

    def skew(self, u):
        return np.einsum("jik,...j->...ik", self.chi, u)

    def vec(self, u):
        return 0.5 * np.einsum("jik,...ik->...j", self.chi, u)

    def a(self, q):
        """A(q) for q of shape (..., m): column c is vec(1/2 (I + Q) skew(e_c) (I - Q))."""
        qm = self.skew(q)
        eye = np.eye(self.n)
        x = (eye + qm)[..., None, :, :] @ self.basis @ (eye - qm)[..., None, :, :]
        return 0.25 * np.einsum("jik,...cik->...jc", self.chi, x)

    def mrp(self, s):
        ss = np.einsum("...i,...i->...", s, s)[..., None, None]
        sk = np.zeros(s.shape[:-1] + (3, 3), dtype=s.dtype)
        sk[..., 0, 1], sk[..., 0, 2], sk[..., 1, 2] = -s[..., 2], s[..., 1], -s[..., 0]
        sk[..., 1, 0], sk[..., 2, 0], sk[..., 2, 1] = s[..., 2], -s[..., 1], s[..., 0]
        d2 = (1.0 + ss) ** 2
        eye = np.eye(3)
        b = 4.0 / d2 * ((1.0 - ss) * eye - 2.0 * sk + 2.0 * s[..., :, None] * s[..., None, :])
        c1 = eye + (8.0 * sk @ sk - 4.0 * (1.0 - ss) * sk) / d2
        return b, c1

    def jkt0(self, q):
        """Eq. (21) for q of shape (..., 6)."""
        b, c1 = self.mrp(q[..., 0:3])
        wbar = self.nm * c1[..., :, 2]
        bt = np.swapaxes(b, -1, -2)
        j = np.zeros(q.shape[:-1] + (6, 6), dtype=q.dtype)
        j[..., 0:3, 0:3] = bt @ self.jp @ b
        j[..., 3:6, 3:6] = self.mass_ * np.eye(3)
        jw = wbar @ self.jp
        k = np.zeros(q.shape, dtype=q.dtype)
        k[..., 0:3] = np.einsum("...ji,...j->...i", b, jw)
        t0 = 0.5 * np.einsum("...i,...i->...", wbar, jw)
        return j, k, t0

    def forces(self, q, qd):
        """Eq. (36): f = [B'^T M, F]."""
        b, c1 = self.mrp(q[0:3])
        x = q[3:6]
        w = b @ qd[0:3] + self.nm * c1[:, 2]
        mu_r3 = self.mu / np.sqrt(x @ x) ** 3
        a = c1[:, 0]
        torque = 3.0 * mu_r3 * np.cross(a, self.jp @ a) - self.k * w
        return np.concatenate([b.T @ torque, -mu_r3 * self.mass_ * x])

    def rhs(self, z):
        m, h = self.m, self.h
        q, w = z[:m], z[m:]
        a = self.a(q)
        qd = a @ w
        # Batch: rows 0..m-1 are q + ih e_r (for dT1/dq_r), row m is q + ih q' (for (dp/dq) q').
        qb = q + 1j * h * np.vstack([np.eye(m), qd])
        ab = self.a(qb)
        jb, kb, t0b = self.jkt0(qb)
        qdb = ab @ w
        jqd = np.einsum("...ij,...j->...i", jb, qdb)
        t1 = 0.5 * np.einsum("...i,...i->...", qdb, jqd) + np.einsum("...i,...i->...", qdb, kb) + t0b
        dt1 = np.imag(t1[:m]) / h
        pdot = np.imag(ab[m].T @ (jqd[m] + kb[m])) / h
        j, k = np.real(jb[m]), np.real(kb[m])
        mom = a.T @ (j @ qd + k)
        pm, om = self.skew(mom), self.skew(w)
        gyro = -self.vec(pm @ om - om @ pm)
        g = a.T @ (self.forces(q, qd) + dt1)
        wdot = np.linalg.solve(a.T @ j @ a, g - gyro - pdot)
        return np.concatenate([qd, wdot])


def run_numpy(z, ref):
    gen = NumpyGeneric(M, PARAMS)
    out = gen.rhs(np.array(z))
    n = 100
    per = []
    for _ in range(21):
        t0 = time.perf_counter()
        for _ in range(n):
            gen.rhs(z)
        per.append((time.perf_counter() - t0) / n * 1e9)
    per.sort()
    return dict(ns_per_eval=per[len(per) // 2], min_ns=per[0],
                err_vs_traditional=rel_err(out, ref), numpy=np.__version__)


# ----------------------------------------------------------------------------------------------


def machine():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", help="also write the results to this file")
    ap.add_argument("--keep", help="keep the generated C and binaries in this directory")
    ap.add_argument("--models", default="spacecraft,wheels",
                    help="comma list of models (default spacecraft,wheels; numpy: spacecraft only)")
    ap.add_argument("--skip", default="", help="comma list of casadi,sympy,numpy to skip")
    ap.add_argument("--cflags", default=" ".join(CFLAGS),
                    help="gcc flags for the generated C (default: -O3 -march=native)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="alternating timing rounds of all compiled baselines (default 3)")
    ap.add_argument("--cayley", metavar="CMD",
                    help="also run this command in every round, with {model} replaced by the "
                         "model name (e.g. 'target/release/cayley bench --model {model} --json')")
    args = ap.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    CFLAGS[:] = args.cflags.split()
    workdir = args.keep or tempfile.mkdtemp(prefix="cayley-baselines-")
    os.makedirs(workdir, exist_ok=True)
    import casadi as ca
    import sympy as sp
    gcc = subprocess.check_output(["gcc", "--version"], text=True).splitlines()[0]
    out = dict(
        machine=machine(), gcc=gcc, cflags=" ".join(CFLAGS),
        versions=dict(casadi=ca.__version__, sympy=sp.__version__, numpy=np.__version__,
                      python=platform.python_version()),
        models={},
    )
    names = [m for m in args.models.split(",") if m]
    for name in names:
        model = MODELS[name]
        y = model.state()
        z = model.to_cayley(y)
        ref = model.reference(z)
        res = dict(state_time_s=model.t_bench, state_traditional=list(map(float, y)),
                   state_cayley=list(map(float, z)), reference_rhs=list(map(float, ref)),
                   params=model.params)
        if "casadi" not in skip:
            res["casadi"] = run_casadi(model, workdir, z, model.params, ref)
            res["casadi_jacobian"] = {
                f"{solver}+cse": run_casadi_jacobian(model, workdir, z, model.params, solver)
                for solver in ("solve", "ldlt")
            }
        if "sympy" not in skip:
            res["sympy"] = run_sympy(model, workdir, z, model.params, ref)
        if "numpy" not in skip and name == "spacecraft":
            res["numpy_generic"] = run_numpy(z, ref)
        out["models"][name] = res
    cmds = {m: args.cayley.format(model=m) for m in names} if args.cayley else {}
    cayley = alternate_rounds(max(args.rounds, 1), cmds)
    for name in names:
        res = out["models"][name]
        if name in cayley:
            res["cayley_bench"] = cayley[name]
        for r in (list(res.get("casadi", {}).values())
                  + list(res.get("casadi_jacobian", {}).values())
                  + ([res["sympy"]] if "sympy" in res else [])):
            t = r.pop("timing")
            r.update(ns_per_eval=t["ns_per_eval"], round_medians=t["round_medians"],
                     min_ns=t["min"], compile_s=t["compile_s"])

    print(f"# N = 4 Cayley-form RHS on {out['machine']}, {gcc}, {' '.join(CFLAGS)}")
    print("# outputs checked against the traditional equations converted to Cayley variables")
    for name in names:
        res = out["models"][name]
        print(f"## {name} (state: default case at t = {res['state_time_s']} s)")
        print(f"{'baseline':<30} {'median ns':>11} {'min ns':>11} {'flops':>6} {'gen s':>7} "
              f"{'rel err':>8}")
        rows = []
        for variant, r in res.get("casadi", {}).items():
            rows.append((f"CasADi {ca.__version__} SX ({variant})", r["ns_per_eval"], r["min_ns"],
                         r["flops"]["flops"], r["generation_s"], r["err_vs_traditional"]))
        # The Jacobians' error is against central differences of the reference (~1e-8).
        for variant, r in res.get("casadi_jacobian", {}).items():
            rows.append((f"CasADi jacobian ({variant})", r["ns_per_eval"], r["min_ns"],
                         r["flops"]["flops"], r["generation_s"], r["err_vs_traditional"]))
        if "sympy" in res:
            r = res["sympy"]
            rows.append((f"SymPy {sp.__version__} cse + Cholesky", r["ns_per_eval"], r["min_ns"],
                         r["flops"]["flops"], r["generation_s"], r["err_vs_traditional"]))
        if "numpy_generic" in res:
            r = res["numpy_generic"]
            rows.append((f"numpy {np.__version__} generic", r["ns_per_eval"], r["min_ns"], None,
                         None, r["err_vs_traditional"]))
        for label, ns, mn, fl, gs, err in rows:
            print(f"{label:<30} {ns:>11.1f} {mn:>11.1f} {fl if fl is not None else '-':>6} "
                  f"{(f'{gs:.3f}' if gs is not None else '-'):>7} {err:>8.1e}")
        if "cayley_bench" in res:
            for k, v in res["cayley_bench"]["ns_per_eval"].items():
                print(f"{'cayley bench: ' + k:<30} {v:>11.1f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    if not args.keep:
        shutil.rmtree(workdir, ignore_errors=True)


if __name__ == "__main__":
    main()
