"""The error kinematics, z-dynamics and virtual-control derivatives against a sympy derivation.

sympy builds eqs. (5), (7) and (11) symbolically from the definitions (rotation matrices, asin
transformation), differentiates them along the true flow of plant and reference, and the numeric
implementation must agree at random states.
"""

import random
from math import isclose

import pytest
import sympy as sp

from autopilot.core.controller import ControllerGains, ReferenceSample, virtual_control_derivatives
from autopilot.core.dynamics import derivatives
from autopilot.core.params import VehicleParams
from autopilot.core.virtual_controls import VirtualControlGains, virtual_controls, wrap_angle

G = VirtualControlGains(d0=0.8, d1=0.4, d2=0.4, c1=2.0, c2=2.0)
P = VehicleParams()

POSE = sp.symbols("x y z th ps")
VEL = sp.symbols("u v w q r")
REF = sp.symbols("xd yd zd thd psd ud vd wd qd rd")
ALL = (*POSE, *VEL, *REF)


def _rot(th, ps):
    rz = sp.Matrix([[sp.cos(ps), -sp.sin(ps), 0], [sp.sin(ps), sp.cos(ps), 0], [0, 0, 1]])
    ry = sp.Matrix([[sp.cos(th), 0, sp.sin(th)], [0, 1, 0], [-sp.sin(th), 0, sp.cos(th)]])
    return rz * ry


def _sym_model(s, tau):
    """Spec A written independently: eta1' = R(theta, psi) nu1, theta' = q, psi' = r / cos(theta), eq. (3)."""
    _, _, _, th, ps, u, v, w, q, r = s
    pos_rate = _rot(th, ps) * sp.Matrix([u, v, w])
    p = P
    return (
        *pos_rate, q, r / sp.cos(th),
        (p.m22 * v * r - p.m33 * w * q - p.d11 * u + tau[0]) / p.m11,
        (-p.m11 * u * r - p.d22 * v) / p.m22,
        (p.m11 * u * q - p.d33 * w) / p.m33,
        ((p.m33 - p.m11) * u * w - p.d55 * q - p.G * sp.sin(th) + tau[1]) / p.m55,
        ((p.m11 - p.m22) * u * v - p.d66 * r + tau[2]) / p.m66,
    )


@pytest.fixture(scope="module")
def oracle():
    x, y, z, th, ps = POSE
    u, v, w, q, r = VEL
    xd, yd, zd, thd, psd, ud, vd, wd, qd, rd = REF
    d0, d1, d2, c1, c2 = G
    e = _rot(th, ps).T * sp.Matrix([x - xd, y - yd, z - zd])  # eq. (5), from its definition
    xe, ye, ze = e
    pse = ps - psd
    W = sp.sqrt(1 + xe**2 + ye**2 + ze**2)
    W1 = sp.sqrt(1 + xe**2 + (1 - d1**2) * ye**2 + ze**2)
    W2 = sp.sqrt(1 + xe**2 + ye**2 + (1 - d2**2) * ze**2)
    z1 = pse + sp.asin(d1 * ye / W)  # eq. (7)
    z2 = (th - thd) - sp.asin(d2 * ze / W)
    # Flow of pose and reference: kinematics + dynamics (spec A, B), symbolic in all states.
    s_sym = (x, y, z, th, ps, u, v, w, q, r)
    sd_sym = (xd, yd, zd, thd, psd, ud, vd, wd, qd, rd)
    tau = sp.symbols("tau_u tau_q tau_r")
    taud = sp.symbols("taud_u taud_q taud_r")
    f = _sym_model(s_sym, tau)
    fd = _sym_model(sd_sym, taud)
    flow = dict(zip(s_sym, f)) | dict(zip(sd_sym, fd))

    def ddt(expr):
        return sum(sp.diff(expr, sym) * rate for sym, rate in flow.items())

    fns = {
        "e": sp.lambdify((*ALL, *tau, *taud), [xe, ye, ze], "math", cse=True),
        "edot": sp.lambdify((*ALL, *tau, *taud), [ddt(xe), ddt(ye), ddt(ze)], "math", cse=True),
        "zdot": sp.lambdify((*ALL, *tau, *taud), [ddt(z1), ddt(z2)], "math", cse=True),
        "z": sp.lambdify(ALL, [z1, z2], "math", cse=True),
    }
    # D.1 symbolically, then its derivative along the known field and its v/w partials.
    A1 = (1 - d1 * (sp.cos(th) * xe + sp.sin(th) * ze) / W1) / sp.cos(th)
    B1 = -d1 * xe * ye / (W1 * W**2)
    A2 = 1 - d2 * xe / W2
    C2 = -d2 * sp.tan(th) * ye / W2
    B2 = d2 * xe * ze / (W2 * W**2)
    at_ref = {u: ud, q: qd, r: rd}
    F1 = ddt(z1).subs(at_ref)  # drift = z1' at u = ud, q = qd, r = rd (spec C.4 definition)
    F2 = ddt(z2).subs(at_ref)
    ude = (-d0 * xe + ((W2 - W) + sp.cos(th) * sp.cos(thd) * (W1 - W)) * ud - sp.cos(th) * d1 * vd * ye
           - (d2 * ze - sp.cos(th) * sp.sin(thd) * (W1 - W)) * wd) / W
    rde = (-c1 * z1 - B1 * ude - F1) / A1
    qde = (-c2 * z2 - C2 * rde - B2 * ude - F2) / A2
    known = {sym: rate for sym, rate in flow.items() if sym not in (u, v, w, q, r)}
    known[v] = 0
    known[w] = 0
    alphas = (ude, rde, qde)
    K = [sum(sp.diff(a, sym) * rate for sym, rate in known.items()) for a in alphas]
    Pvw = [sp.diff(rde, v), sp.diff(rde, w), sp.diff(qde, v), sp.diff(qde, w)]
    fns["K"] = sp.lambdify((*ALL, *tau, *taud), K, "math", cse=True)
    fns["P"] = sp.lambdify(ALL, Pvw, "math", cse=True)
    fns["coef"] = sp.lambdify(ALL, [A1, B1, A2, B2, C2], "math", cse=True)
    return fns


def _random_point(rng: random.Random):
    s = [rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(0, 40), rng.uniform(-0.6, 0.6),
         rng.uniform(-3, 3), rng.uniform(0.5, 8), rng.uniform(-1, 1), rng.uniform(-1, 1),
         rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)]
    sd = [rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(0, 40), rng.uniform(-0.5, 0.5),
          rng.uniform(-3, 3), rng.uniform(1, 8), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5),
          rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)]
    tau = [rng.uniform(-5e3, 5e3) for _ in range(3)]
    taud = [rng.uniform(-5e3, 5e3) for _ in range(3)]
    return s, sd, tau, taud


def _numeric(s, sd):
    pse = wrap_angle(s[4] - sd[4])
    return pse, virtual_controls(s[0], s[1], s[2], s[3], s[4], s[6], s[7], *sd, pse, G, True)


def test_error_coordinates_and_z_dynamics_match_sympy(oracle):
    rng = random.Random(1)
    worst = 0.0
    for _ in range(200):
        s, sd, tau, taud = _random_point(rng)
        # Keep psi - psd inside (-pi, pi) so the symbolic (unwrapped) pse equals the wrapped one.
        sd[4] = s[4] - rng.uniform(-3, 3)
        _, e = _numeric(s, sd)
        args = (*s, *sd, *tau, *taud)
        xe, ye, ze = oracle["e"](*args)
        assert (e.xe, e.ye, e.ze) == pytest.approx((xe, ye, ze), abs=1e-9)
        assert [e.z1, e.z2] == pytest.approx(oracle["z"](*s, *sd), abs=1e-12)
        assert [e.A1, e.B1, e.A2, e.B2, e.C2] == pytest.approx(oracle["coef"](*s, *sd), rel=1e-10, abs=1e-13)
        # C.4: z1' = F1 + A1 re + B1 ue, z2' = F2 + A2 qe + C2 re + B2 ue, with F recovered from D.1.
        F1 = -G.c1 * e.z1 - e.B1 * e.ude - e.A1 * e.rde
        F2 = -G.c2 * e.z2 - e.C2 * e.rde - e.B2 * e.ude - e.A2 * e.qde
        ue, qe, re = s[5] - sd[5], s[8] - sd[8], s[9] - sd[9]
        z1dot, z2dot = oracle["zdot"](*args)
        pred = (F1 + e.A1 * re + e.B1 * ue, F2 + e.A2 * qe + e.C2 * re + e.B2 * ue)
        worst = max(worst, abs(pred[0] - z1dot), abs(pred[1] - z2dot))
    assert worst < 1e-10


def test_ude_cancels_reference_velocity_on_z_zero_set(oracle):
    """On z1 = z2 = 0: xe' = -d0 xe / W + (ue - ude) + r ye - q ze (spec D.1)."""
    rng = random.Random(2)
    for _ in range(50):
        s, sd, tau, taud = _random_point(rng)
        for _ in range(60):  # fixed point: choose psi, theta so that z1 = z2 = 0
            _, e = _numeric(s, sd)
            s[4] -= e.z1
            s[3] -= e.z2
        _, e = _numeric(s, sd)
        assert abs(e.z1) < 1e-12 and abs(e.z2) < 1e-12
        xe_dot = oracle["edot"](*s, *sd, *tau, *taud)[0]
        W = (1 + e.xe**2 + e.ye**2 + e.ze**2) ** 0.5
        pred = -G.d0 * e.xe / W + (s[5] - sd[5] - e.ude) + s[9] * e.ye - s[8] * e.ze
        assert isclose(xe_dot, pred, rel_tol=1e-9, abs_tol=1e-10)


@pytest.mark.parametrize("mode", ["fast", "central"])
def test_virtual_control_derivatives_match_analytic(oracle, mode):
    rng = random.Random(3)
    errs = [0.0] * 7
    scale = [0.0] * 7
    for _ in range(150):
        s, sd, _, taud = _random_point(rng)
        sd[4] = s[4] - rng.uniform(-3, 3)
        sd_dot = derivatives(sd, *taud, P)
        got = virtual_control_derivatives(s, ReferenceSample(tuple(sd), sd_dot), ControllerGains(*G, fd_step_s=1e-4), mode)
        # K is along the known field: the oracle's flow uses the plant's own v', w', but K holds
        # v' = w' = 0 by construction (known[v] = known[w] = 0), and tau only enters u', q', r'.
        want = list(oracle["K"](*s, *sd, 0.0, 0.0, 0.0, *taud)) + list(oracle["P"](*s, *sd))
        for i in range(7):
            errs[i] = max(errs[i], abs(got[i] - want[i]))
            scale[i] = max(scale[i], abs(want[i]))
    rel = [e / s for e, s in zip(errs, scale)]
    assert max(rel[:3]) < 1e-6, rel  # central difference, h = 1e-4 (spec E: ~1e-9)
    assert max(rel[3:]) < 1e-8, rel  # exact (closed form) or exact up to round-off (linear in v, w)
