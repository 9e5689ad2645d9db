"""Current compensation (docs/controller-current.md) against a sympy derivation and a Lyapunov check.

sympy builds the transformation with the crab terms from its definition, differentiates it along
the plant whose kinematics carry the current (the estimate, moving at its own rate), and the numeric
z-dynamics coefficients and drift terms must reproduce z1', z2' at random states. With the estimate
equal to the true current, V3 of spec D.5 must then decrease exactly as the spec's formula says.
"""

import math
import random

import pytest
import sympy as sp

from autopilot.core.controller import AdaptiveController, ControllerGains, ReferenceSample, true_parameter_vectors
from autopilot.core.current import KAPPA_LIMIT_FRACTION, CurrentTerms, virtual_controls_current
from autopilot.core.dynamics import derivatives
from autopilot.core.params import VehicleParams
from autopilot.core.virtual_controls import VirtualControlGains, virtual_controls, wrap_angle

G = VirtualControlGains(d0=0.8, d1=0.4, d2=0.4, c1=2.0, c2=2.0)
P = VehicleParams()
POSE = sp.symbols("x y z th ps")
VEL = sp.symbols("u v w q r")
REF = sp.symbols("xd yd zd thd psd ud vd wd qd rd")
CUR = sp.symbols("cn ce cd")
CUR_RATE = sp.symbols("dcn dce dcd")
TAU = sp.symbols("tau_u tau_q tau_r")
TAUD = sp.symbols("taud_u taud_q taud_r")
ARGS = (*POSE, *VEL, *REF, *CUR, *CUR_RATE, *TAU, *TAUD)


def _rot(th, ps):
    rz = sp.Matrix([[sp.cos(ps), -sp.sin(ps), 0], [sp.sin(ps), sp.cos(ps), 0], [0, 0, 1]])
    ry = sp.Matrix([[sp.cos(th), 0, sp.sin(th)], [0, 1, 0], [-sp.sin(th), 0, sp.cos(th)]])
    return rz * ry


def _sym_model(s, tau, current):
    """Spec A with the current in the kinematics only: eta1' = R nu_r + V_c (plant_fmu/model.c)."""
    _, _, _, th, ps, u, v, w, q, r = s
    pos_rate = _rot(th, ps) * sp.Matrix([u, v, w]) + sp.Matrix(current)
    p = P
    return (
        *pos_rate, q, r / sp.cos(th),
        (p.m22 * v * r - p.m33 * w * q - p.d11 * u + tau[0]) / p.m11,
        (-p.m11 * u * r - p.d22 * v) / p.m22,
        (p.m11 * u * q - p.d33 * w) / p.m33,
        ((p.m33 - p.m11) * u * w - p.d55 * q - p.G * sp.sin(th) + tau[1]) / p.m55,
        ((p.m11 - p.m22) * u * v - p.d66 * r + tau[2]) / p.m66,
    )


def _sym_sat(x, lim):
    return x / (1 + (x / lim) ** 4) ** sp.Rational(1, 4)


@pytest.fixture(scope="module")
def oracle():
    x, y, z, th, ps = POSE
    xd, yd, zd, thd, psd, ud, vd, wd, qd, rd = REF
    s_sym, sd_sym = (*POSE, *VEL), REF
    d1, d2 = G.d1, G.d2
    R = _rot(th, ps)
    e = R.T * sp.Matrix([x - xd, y - yd, z - zd])
    b = R.T * sp.Matrix(CUR)  # the estimate in body axes
    xe, ye, ze = e
    W = sp.sqrt(1 + xe**2 + ye**2 + ze**2)
    a0 = sp.cos(thd) * ud + sp.sin(thd) * wd
    kappa1 = _sym_sat(b[1] / a0, KAPPA_LIMIT_FRACTION * (1 - d1))
    kappa2 = _sym_sat(b[2] / ud, KAPPA_LIMIT_FRACTION * (1 - d2))
    z1 = (ps - psd) + sp.asin(d1 * ye / W + kappa1)
    z2 = (th - thd) - sp.asin(d2 * ze / W + kappa2)
    flow = (dict(zip(s_sym, _sym_model(s_sym, TAU, CUR))) | dict(zip(sd_sym, _sym_model(sd_sym, TAUD, (0, 0, 0))))
            | dict(zip(CUR, CUR_RATE)))

    def ddt(expr):
        return sum(sp.diff(expr, sym) * rate for sym, rate in flow.items())

    return {
        "z": sp.lambdify(ARGS, [z1, z2], "math", cse=True),
        "zdot": sp.lambdify(ARGS, [ddt(z1), ddt(z2)], "math", cse=True),
        "edot": sp.lambdify(ARGS, list(e.applyfunc(ddt)), "math", cse=True),
    }


def _random_point(rng: random.Random):
    s = [rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(0, 40), rng.uniform(-0.6, 0.6),
         rng.uniform(-3, 3), rng.uniform(0.5, 8), rng.uniform(-1, 1), rng.uniform(-1, 1),
         rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)]
    sd = [rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(0, 40), rng.uniform(-0.5, 0.5),
          rng.uniform(-3, 3), rng.uniform(1, 8), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5),
          rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)]
    cur = [rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.2, 0.2)]
    cur_rate = [rng.uniform(-0.05, 0.05) for _ in range(3)]
    tau = [rng.uniform(-5e3, 5e3) for _ in range(3)]
    taud = [rng.uniform(-5e3, 5e3) for _ in range(3)]
    return s, sd, cur, cur_rate, tau, taud


def _numeric(s, sd, cur, cur_rate, taud):
    sd_dot = derivatives(sd, *taud, P)
    terms = CurrentTerms(*cur, *cur_rate, sd_dot[3], sd_dot[5], sd_dot[7])
    pse = wrap_angle(s[4] - sd[4])
    return virtual_controls_current(s[0], s[1], s[2], s[3], s[4], s[6], s[7], *sd, pse, G, terms, True)


def test_z_dynamics_with_current_match_sympy(oracle):
    """z1' = F1 + A1 re + B1 ue, z2' = F2 + A2 qe + C2 re + B2 ue along the plant with the current."""
    rng = random.Random(11)
    worst = 0.0
    for _ in range(200):
        s, sd, cur, cur_rate, tau, taud = _random_point(rng)
        sd[4] = s[4] - rng.uniform(-1.5, 1.5)  # keep pse unwrapped so that the oracle's ps - psd agrees
        e = _numeric(s, sd, cur, cur_rate, taud)
        args = (*s, *sd, *cur, *cur_rate, *tau, *taud)
        assert [e.z1, e.z2] == pytest.approx(oracle["z"](*args), abs=1e-12)
        F1 = -G.c1 * e.z1 - e.B1 * e.ude - e.A1 * e.rde
        F2 = -G.c2 * e.z2 - e.C2 * e.rde - e.B2 * e.ude - e.A2 * e.qde
        ue, qe, re = s[5] - sd[5], s[8] - sd[8], s[9] - sd[9]
        z1dot, z2dot = oracle["zdot"](*args)
        pred = (F1 + e.A1 * re + e.B1 * ue, F2 + e.A2 * qe + e.C2 * re + e.B2 * ue)
        worst = max(worst, abs(pred[0] - z1dot), abs(pred[1] - z2dot))
    assert worst < 1e-9


def test_ude_cancels_the_current_along_track_on_z_zero_set(oracle):
    """On z1 = z2 = 0: xe' = -d0 xe / W + (ue - ude) + r ye - q ze, the current included."""
    rng = random.Random(12)
    for _ in range(40):
        s, sd, cur, cur_rate, tau, taud = _random_point(rng)
        sd[4] = s[4]
        for _ in range(100):  # fixed point: psi, theta with z1 = z2 = 0
            e = _numeric(s, sd, cur, cur_rate, taud)
            s[4] -= e.z1
            s[3] -= e.z2
        e = _numeric(s, sd, cur, cur_rate, taud)
        assert abs(e.z1) < 1e-11 and abs(e.z2) < 1e-11
        xe_dot = oracle["edot"](*s, *sd, *cur, *cur_rate, *tau, *taud)[0]
        W = math.sqrt(1 + e.xe**2 + e.ye**2 + e.ze**2)
        pred = -G.d0 * e.xe / W + (s[5] - sd[5] - e.ude) + s[9] * e.ye - s[8] * e.ze
        assert math.isclose(xe_dot, pred, rel_tol=1e-9, abs_tol=1e-10)


def test_zero_estimate_gives_the_paper_virtual_controls():
    rng = random.Random(13)
    for _ in range(100):
        s, sd, _, _, _, taud = _random_point(rng)
        pse = wrap_angle(s[4] - sd[4])
        nominal = virtual_controls(s[0], s[1], s[2], s[3], s[4], s[6], s[7], *sd, pse, G, True)
        with_zero = _numeric(s, sd, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), taud)
        assert with_zero == pytest.approx(nominal, rel=1e-12, abs=1e-12)


def _v3(ctrl, s, ref):
    """V3 of spec D.5 with the true parameters (the estimates' part is added by the caller)."""
    out, _ = ctrl.evaluate(s, ref)
    e, h = out.errors, (lambda a: math.log(math.cosh(a)))
    return (0.5 * P.m11 * e.z1**2 + 0.5 * P.m66 * e.z2**2 + P.m11 * h(out.ue_tilde) + P.m55 * h(out.qe_tilde)
            + P.m66 * h(out.re_tilde))


@pytest.mark.parametrize("current_gain, steady_reference, rel",
                         [(0.0, True, 1e-5), (0.05, True, 1e-5), (0.05, False, 2e-3)])
def test_lyapunov_decreases_with_the_current_known(current_gain, steady_reference, rel):
    """Estimate = true current: dV3/dt along the closed loop with the current equals the spec's formula.

    Exact on a reference at constant speed and pitch with the estimate held. Otherwise the design
    holds the reference accelerations and the estimate's rate constant inside the derivative of the
    crab terms (their own rates, e.g. thd'' and Vh'', are neglected: a few 1e-4 of V3'), hence the
    looser bound; a wrong coefficient in the derivation is off by far more.
    """
    from autopilot.core.reference import CommandedReferenceTorques, VirtualVehicle

    rng = random.Random(14)
    g = ControllerGains(current_gain=current_gain)
    for _ in range(40):
        s = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(15, 25), rng.uniform(-0.2, 0.2),
             rng.uniform(-0.5, 0.5), rng.uniform(1, 3), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3),
             rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1))
        if steady_reference:
            sd = (0.0, 0.0, 20.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0)
            law = CommandedReferenceTorques(2.0, 0.0, rng.uniform(-0.05, 0.05))
        else:
            sd = (0.0, 0.0, 20.0, rng.uniform(-0.1, 0.1), 0.0, rng.uniform(1.5, 2.5), 0.0, 0.0, 0.0, 0.0)
            law = CommandedReferenceTorques(2.0, rng.uniform(-0.1, 0.1), rng.uniform(-0.05, 0.05))
        ref_vehicle = VirtualVehicle(P, sd, law)
        water = (rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-0.05, 0.05))
        ctrl = AdaptiveController(P, g, "saturated", estimate_factor=rng.uniform(0.5, 2.0), current_compensation=True)
        ctrl.current_ned = water
        ref = ref_vehicle.sample()
        out, regs = ctrl.evaluate(s, ref)
        c_rate = ctrl.current_rate(s, ref)
        sig = [math.tanh(a) for a in (out.ue_tilde, out.qe_tilde, out.re_tilde)]
        chans = (ctrl.surge, ctrl.pitch, ctrl.yaw)
        rates = [[-gi * yi * sg for gi, yi in zip(ch.gamma, Y)] for ch, Y, sg in zip(chans, regs, sig)]
        th0 = [list(ch.theta_hat) for ch in chans]
        sdot = derivatives(s, out.tau_u, out.tau_q, out.tau_r, P, water)
        vals = []
        for k in (1e-6, -1e-6):
            s_k = tuple(a + k * b for a, b in zip(s, sdot))
            sd_k = tuple(a + k * b for a, b in zip(ref.sd, ref.sd_dot))
            ref_k = ReferenceSample(sd_k, ref_vehicle.rate(k, sd_k))
            for ch, t0, r in zip(chans, th0, rates):
                ch.theta_hat = [a + k * b for a, b in zip(t0, r)]
            ctrl.current_ned = tuple(a + k * b for a, b in zip(water, c_rate))
            V = _v3(ctrl, s_k, ref_k)
            for ch, truth in zip(chans, true_parameter_vectors(P)):
                V += sum(0.5 * (t - th) ** 2 / gm for t, th, gm in zip(truth, ch.theta_hat, ch.gamma))
            vals.append(V)
        vdot = (vals[0] - vals[1]) / 2e-6
        e = out.errors
        formula = (-P.m11 * g.c1 * e.z1**2 - P.m66 * g.c2 * e.z2**2 - (P.m11 * g.rho_u + P.d11) * sig[0] ** 2
                   - (P.m55 * g.rho_q + P.d55) * sig[1] ** 2 - (P.m66 * g.rho_r + P.d66) * sig[2] ** 2)
        assert formula <= 0.0
        assert vdot == pytest.approx(formula, rel=rel, abs=1e-3)
