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
        if (!(value >= 0.0)) return "an actuator time constant, rate limit, limit or fin coefficient must be >= 0 (0: none)";
        break;
    case AUV_SHARP:
        if (!(value > 0.0 && value <= 200.0)) return "the fin stall sharpness must be in (0, 200] 1/rad";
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
    /* the thrusters and the fins start producing what is commanded (no start-up transient) */
    memcpy(&m->v[AUV_VR_FORCE0], &m->v[AUV_VR_tau_u], 3 * sizeof(double));
    for (int k = 0; k < AUV_NFINS; k++) {
        double *fin = &m->v[AUV_VR_FIN0 + AUV_FIN_STRIDE * k];
        fin[AUV_FIN_ANGLE] = fmin(fmax(fin[AUV_FIN_CMD], -fin[AUV_FIN_MAX]), fin[AUV_FIN_MAX]);
    }
    auv_update_derivatives(m);
    return NULL;
}

/* The plant has fins, a thrust limit or net buoyancy (else the equations below are the paper's). */
static int actuated(const AuvModel *m) {
    const double *p = m->v;
    if (p[AUV_VR_thrust_max_u] > 0.0 || p[AUV_VR_net_buoyancy] != 0.0) return 1;
    for (int k = 0; k < AUV_NFINS; k++)
        if (p[AUV_VR_FIN0 + AUV_FIN_STRIDE * k + AUV_FIN_AREA] > 0.0) return 1;
    return 0;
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

/* The normalised lift curve (law.plant.lift_curve): alpha below the stall angle a0, blended
 * (Beard & McLain 2012, eq. 4.10, sharpness k) into the flat plate's cn sin(alpha) cos(alpha). */
static double lift_curve(double alpha, double a0, double k, double cn) {
    const double e1 = exp(-k * (alpha - a0));
    const double e2 = exp(k * (alpha + a0));
    const double sigma = (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2));
    return (1.0 - sigma) * alpha + sigma * cn * sin(alpha) * cos(alpha);
}

/* The fins' pitch and yaw moments at deflections angles[k] (law.plant.fin_moments). */
static void fin_moments(const AuvModel *m, const double *s, const double *angles, double *mq, double *nr) {
    const double *p = m->v;
    const double u = s[5], v = s[6], w = s[7], q = s[8], r = s[9];
    const double uu = u * fabs(u);
    const double a0 = p[AUV_VR_fin_stall_angle];
    *mq = 0.0;
    *nr = 0.0;
    for (int k = 0; k < AUV_NFINS; k++) {
        const double *fin = &p[AUV_VR_FIN0 + AUV_FIN_STRIDE * k];
        if (!(fin[AUV_FIN_AREA] > 0.0 && fin[AUV_FIN_SLOPE] > 0.0)) continue; /* an empty slot */
        const double x = fin[AUV_FIN_X], ly = fin[AUV_FIN_LY], lz = fin[AUV_FIN_LZ];
        double d = angles[k];
        if (a0 > 0.0) {
            const double alpha = atan2(-(ly * (v + x * r) + lz * (w - x * q)), fabs(u));
            const double sharp = p[AUV_VR_fin_stall_sharpness];
            const double cn = p[AUV_VR_fin_normal_coefficient] / fin[AUV_FIN_SLOPE];
            d = lift_curve(d + alpha, a0, sharp, cn) - lift_curve(alpha, a0, sharp, cn);
        }
        const double lift_coefficient = 0.5 * p[AUV_VR_rho] * fin[AUV_FIN_AREA] * fin[AUV_FIN_SLOPE];
        const double lift = lift_coefficient * uu * d;
        *mq = *mq - x * lz * lift;
        *nr = *nr + x * ly * lift;
    }
}

/* derivatives_with plus the fins' moments and the net buoyancy (law.plant.plant_rate_actuated). */
static void derivatives_actuated(const AuvModel *m, const double *s, const double *f3, const double *angles,
                                 double *ds) {
    double mq, nr, f[3];
    const double buoy = m->v[AUV_VR_net_buoyancy];
    fin_moments(m, s, angles, &mq, &nr);
    f[0] = f3[0] + buoy * sin(s[3]);
    f[1] = f3[1] + mq;
    f[2] = f3[2] + nr;
    derivatives_with(m, s, f, ds);
    ds[7] = ds[7] - buoy * cos(s[3]) / m->v[AUV_VR_m33];
}

static double clip(double value, double limit) { return fmin(fmax(value, -limit), limit); }

void auv_derivatives(const AuvModel *m, const double *s, double *ds) {
    if (!actuated(m)) {
        derivatives_with(m, s, &m->v[AUV_VR_tau_u], ds);
        return;
    }
    /* model exchange: the commanded forces (surge within its limit), the fins at their commands */
    double f3[3], angles[AUV_NFINS];
    const double lim = m->v[AUV_VR_thrust_max_u];
    memcpy(f3, &m->v[AUV_VR_tau_u], sizeof f3);
    if (lim > 0.0) f3[0] = clip(f3[0], lim);
    for (int k = 0; k < AUV_NFINS; k++) {
        const double *fin = &m->v[AUV_VR_FIN0 + AUV_FIN_STRIDE * k];
        angles[k] = clip(fin[AUV_FIN_CMD], fin[AUV_FIN_MAX]);
    }
    derivatives_actuated(m, s, f3, angles, ds);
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

/* The right-hand side of a sub-step: the paper's, or with the fins at angles (NULL: none). */
static void rhs(const AuvModel *m, const double *s, const double *f3, const double *angles, double *ds) {
    if (angles)
        derivatives_actuated(m, s, f3, angles, ds);
    else
        derivatives_with(m, s, f3, ds);
}

static void rk4_step(const AuvModel *m, double *s, const double *f3, const double *angles, double dt) {
    double k1[AUV_NSTATES], k2[AUV_NSTATES], k3[AUV_NSTATES], k4[AUV_NSTATES], t[AUV_NSTATES];
    int i;
    rhs(m, s, f3, angles, k1);
    for (i = 0; i < AUV_NSTATES; i++) t[i] = s[i] + 0.5 * dt * k1[i];
    rhs(m, t, f3, angles, k2);
    for (i = 0; i < AUV_NSTATES; i++) t[i] = s[i] + 0.5 * dt * k2[i];
    rhs(m, t, f3, angles, k3);
    for (i = 0; i < AUV_NSTATES; i++) t[i] = s[i] + dt * k3[i];
    rhs(m, t, f3, angles, k4);
    const double h6 = dt / 6.0;
    for (i = 0; i < AUV_NSTATES; i++) s[i] = s[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* An actuator's output f one sub-step of hs later (law.plant.follow): the first-order lag towards
 * the held command (lag_gain, 1: none), then at most rate * hs of change (rate 0: no limit). */
static double follow(double f, double cmd, double lag_gain, double rate, double hs) {
    double next = lag_gain == 1.0 ? cmd : f + lag_gain * (cmd - f);
    if (rate > 0.0) {
        const double max_change = rate * hs;
        if (next > f + max_change) next = f + max_change;
        if (next < f - max_change) next = f - max_change;
    }
    return next;
}

/* The acting forces f3 one sub-step of hs later: the exact response of the first-order lag to the
 * held command (gain = 1 - exp(-hs / T), or 1 without a lag), then at most rate * hs of change.
 * Without a lag and a limit the result is the command itself, bit for bit. */
static void thruster_update(const AuvModel *m, double *f3, double lag_gain, double hs) {
    const double *p = m->v;
    const double lim = p[AUV_VR_thrust_max_u];
    for (int i = 0; i < 3; i++) {
        const double rate = p[AUV_VR_RATE0 + i];
        const double cmd = i == 0 && lim > 0.0 ? clip(p[AUV_VR_tau_u], lim) : p[AUV_VR_tau_u + i];
        f3[i] = follow(f3[i], cmd, lag_gain, rate, hs);
    }
}

/* The fins' deflections one sub-step of hs later (law.plant.servo_update): the command within the
 * travel, the servo's lag (gain as the thrusters'), then at most fin_rate_limit * hs of change. */
static void servo_update(const AuvModel *m, double *angles, double lag_gain, double hs) {
    const double rate = m->v[AUV_VR_fin_rate_limit];
    for (int k = 0; k < AUV_NFINS; k++) {
        const double *fin = &m->v[AUV_VR_FIN0 + AUV_FIN_STRIDE * k];
        angles[k] = follow(angles[k], clip(fin[AUV_FIN_CMD], fin[AUV_FIN_MAX]), lag_gain, rate, hs);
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
    const double Ts = m->v[AUV_VR_fin_time_constant];
    const double servo_gain = Ts > 0.0 ? -expm1(-hs / Ts) : 1.0;
    const int fins = actuated(m);
    double s[AUV_NSTATES], f3[3], angles[AUV_NFINS];
    memcpy(s, &m->v[AUV_VR_STATE0], sizeof s);
    memcpy(f3, &m->v[AUV_VR_FORCE0], sizeof f3);
    for (int k = 0; k < AUV_NFINS; k++) angles[k] = m->v[AUV_VR_FIN0 + AUV_FIN_STRIDE * k + AUV_FIN_ANGLE];
    for (int i = 0; i < n; i++) {
        thruster_update(m, f3, lag_gain, hs);
        if (fins) servo_update(m, angles, servo_gain, hs);
        rk4_step(m, s, f3, fins ? angles : NULL, hs);
        const char *msg = auv_check_state(s);
        if (msg) return msg;
    }
    memcpy(&m->v[AUV_VR_STATE0], s, sizeof s);
    memcpy(&m->v[AUV_VR_FORCE0], f3, sizeof f3);
    for (int k = 0; k < AUV_NFINS; k++) m->v[AUV_VR_FIN0 + AUV_FIN_STRIDE * k + AUV_FIN_ANGLE] = angles[k];
    auv_update_derivatives(m);
    return NULL;
}
