/*
 * AUV 5-DOF plant: equations, RK4 integrator and the physical-validity checks. No FMI here.
 *
 * The arithmetic follows autopilot/core/dynamics.py operation for operation (same operand order,
 * same sub-step rule), so with IEEE doubles and no FMA contraction the FMU and PythonPlant agree
 * to the last bit or very close to it.
 */
#include "model.h"

#include <math.h>
#include <string.h>

#define AUV_HALF_PI 1.57079632679489661923

int auv_kind(unsigned int vr) {
    switch (vr) {
#define AUV_KIND_(vr_, name, kind, start, unit, desc) case vr_: return kind;
        AUV_VARIABLES(AUV_KIND_)
#undef AUV_KIND_
    default: return -1;
    }
}

void auv_set_defaults(AuvModel *m) {
#define AUV_START_(vr_, name, kind, start, unit, desc) m->v[vr_] = start;
    AUV_VARIABLES(AUV_START_)
#undef AUV_START_
    memcpy(&m->v[AUV_VR_STATE0], &m->v[AUV_VR_START0], AUV_NSTATES * sizeof(double));
    m->time = 0.0;
    auv_update_derivatives(m);
}

const char *auv_check_value(unsigned int vr, double value) {
    int kind = auv_kind(vr);
    if (kind < 0) return "unknown value reference";
    if (!isfinite(value)) return "value is not finite (NaN or infinite)";
    switch (kind) {
    case AUV_MASS:
        if (!(value > 0.0)) return "a mass or inertia must be > 0";
        break;
    case AUV_DAMP:
        if (!(value >= 0.0)) return "a damping or restoring coefficient must be >= 0";
        break;
    case AUV_ACT:
        if (!(value >= 0.0)) return "a thruster time constant or rate limit must be >= 0 (0: none)";
        break;
    case AUV_STEP:
        if (!(value > 0.0)) return "the integrator step h must be > 0";
        break;
    case AUV_START:
        if (vr == AUV_VR_theta0 && !(fabs(value) < AUV_HALF_PI))
            return "theta0 must satisfy |theta0| < pi/2 (Euler-angle singularity)";
        break;
    default:
        break;
    }
    return NULL;
}

const char *auv_check_state(const double *s) {
    for (int i = 0; i < AUV_NSTATES; i++)
        if (!isfinite(s[i])) return "the state became non-finite";
    if (!(fabs(s[3]) < AUV_HALF_PI)) return "pitch reached |theta| >= pi/2 (Euler-angle singularity)";
    return NULL;
}

const char *auv_initialize(AuvModel *m) {
    for (unsigned int vr = 0; vr < AUV_NVARS; vr++) {
        const char *msg = auv_check_value(vr, m->v[vr]);
        if (msg) return msg;
    }
    memcpy(&m->v[AUV_VR_STATE0], &m->v[AUV_VR_START0], AUV_NSTATES * sizeof(double));
    /* the thrusters start producing what is commanded (no start-up transient) */
    memcpy(&m->v[AUV_VR_FORCE0], &m->v[AUV_VR_tau_u], 3 * sizeof(double));
    auv_update_derivatives(m);
    return NULL;
}

/* s' = f(s) with the body forces (tau_u, tau_q, tau_r) = f3. */
static void derivatives_with(const AuvModel *m, const double *s, const double *f3, double *ds) {
    const double *p = m->v;
    const double th = s[3], ps = s[4], u = s[5], v = s[6], w = s[7], q = s[8], r = s[9];
    const double cth = cos(th), sth = sin(th), cps = cos(ps), sps = sin(ps);
    const double cn = p[AUV_VR_current_n], ce = p[AUV_VR_current_e], cd = p[AUV_VR_current_d];
    const double m11 = p[AUV_VR_m11], m22 = p[AUV_VR_m22], m33 = p[AUV_VR_m33];
    const double m55 = p[AUV_VR_m55], m66 = p[AUV_VR_m66];
    const double d11 = p[AUV_VR_d11], d22 = p[AUV_VR_d22], d33 = p[AUV_VR_d33];
    const double d55 = p[AUV_VR_d55], d66 = p[AUV_VR_d66], G = p[AUV_VR_G];
    const double tau_u = f3[0], tau_q = f3[1], tau_r = f3[2];

    /* kinematics: eta1' = Rz(psi) Ry(theta) nu1 + v_current, theta' = q, psi' = r / cos(theta) */
    ds[0] = cps * cth * u - sps * v + sth * cps * w + cn;
    ds[1] = sps * cth * u + cps * v + sth * sps * w + ce;
    ds[2] = -sth * u + cth * w + cd;
    ds[3] = q;
    ds[4] = r / cth;
    /* kinetics (eq. 3) */
    ds[5] = (m22 * v * r - m33 * w * q - d11 * u + tau_u) / m11;
    ds[6] = (-m11 * u * r - d22 * v) / m22;
    ds[7] = (m11 * u * q - d33 * w) / m33;
    ds[8] = ((m33 - m11) * u * w - d55 * q - G * sth + tau_q) / m55;
    ds[9] = ((m11 - m22) * u * v - d66 * r + tau_r) / m66;
}

void auv_derivatives(const AuvModel *m, const double *s, double *ds) {
    derivatives_with(m, s, &m->v[AUV_VR_tau_u], ds);
}

void auv_update_derivatives(AuvModel *m) {
    auv_derivatives(m, &m->v[AUV_VR_STATE0], &m->v[AUV_VR_DER0]);
}

int auv_substeps(double dt, double h) {
    /* Same rule as autopilot.core.dynamics.substeps: the 1e-9 slack keeps 0.01/0.0025 at 4. */
    double n = ceil(dt / h - 1e-9);
    if (!(n >= 1.0)) return 1;
    if (n > 1e9) return -1;
    return (int)n;
}

static void rk4_step(const AuvModel *m, double *s, const double *f3, double dt) {
    double k1[AUV_NSTATES], k2[AUV_NSTATES], k3[AUV_NSTATES], k4[AUV_NSTATES], t[AUV_NSTATES];
    int i;
    derivatives_with(m, s, f3, k1);
    for (i = 0; i < AUV_NSTATES; i++) t[i] = s[i] + 0.5 * dt * k1[i];
    derivatives_with(m, t, f3, k2);
    for (i = 0; i < AUV_NSTATES; i++) t[i] = s[i] + 0.5 * dt * k2[i];
    derivatives_with(m, t, f3, k3);
    for (i = 0; i < AUV_NSTATES; i++) t[i] = s[i] + dt * k3[i];
    derivatives_with(m, t, f3, k4);
    const double h6 = dt / 6.0;
    for (i = 0; i < AUV_NSTATES; i++) s[i] = s[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* The acting forces f3 one sub-step of hs later: the exact response of the first-order lag to the
 * held command (gain = 1 - exp(-hs / T), or 1 without a lag), then at most rate * hs of change.
 * Without a lag and a limit the result is the command itself, bit for bit. */
static void thruster_update(const AuvModel *m, double *f3, double lag_gain, double hs) {
    const double *p = m->v;
    for (int i = 0; i < 3; i++) {
        const double cmd = p[AUV_VR_tau_u + i], rate = p[AUV_VR_RATE0 + i];
        double next = lag_gain == 1.0 ? cmd : f3[i] + lag_gain * (cmd - f3[i]);
        if (rate > 0.0) {
            const double max_change = rate * hs;
            if (next > f3[i] + max_change) next = f3[i] + max_change;
            if (next < f3[i] - max_change) next = f3[i] - max_change;
        }
        f3[i] = next;
    }
}

const char *auv_advance(AuvModel *m, double dt) {
    if (!isfinite(dt) || dt < 0.0) return "the step size must be finite and >= 0";
    if (dt == 0.0) return NULL;
    const int n = auv_substeps(dt, m->v[AUV_VR_h]);
    if (n < 0) return "too many sub-steps (communication step / h > 1e9)";
    const double hs = dt / n;
    const double T = m->v[AUV_VR_thruster_time_constant];
    const double lag_gain = T > 0.0 ? -expm1(-hs / T) : 1.0;
    double s[AUV_NSTATES], f3[3];
    memcpy(s, &m->v[AUV_VR_STATE0], sizeof s);
    memcpy(f3, &m->v[AUV_VR_FORCE0], sizeof f3);
    for (int i = 0; i < n; i++) {
        thruster_update(m, f3, lag_gain, hs);
        rk4_step(m, s, f3, hs);
        const char *msg = auv_check_state(s);
        if (msg) return msg;
    }
    memcpy(&m->v[AUV_VR_STATE0], s, sizeof s);
    memcpy(&m->v[AUV_VR_FORCE0], f3, sizeof f3);
    auv_update_derivatives(m);
    return NULL;
}
