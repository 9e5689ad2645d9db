/*
 * AUV 5-DOF plant: the model (equations only). The FMI 2 / FMI 3 glue lives in fmi2_glue.c and
 * fmi3_glue.c and only talks to the model through this header.
 *
 * State s = (x, y, z, theta, psi, u, v, w, q, r); inputs tau_u [N], tau_q [N.m], tau_r [N.m] and the
 * NED water velocity (current_n, current_e, current_d) [m/s]. u, v, w are velocities through the
 * water; the kinematics add the current. Zero current gives the paper's model (spec section A).
 *
 * Thruster dynamics (co-simulation): the forces that act, thrust_tau_u/q/r, follow the commanded
 * tau_u/q/r through a first-order lag (thruster_time_constant) and a rate limit per axis
 * (thruster_rate_u/q/r), updated at every RK4 sub-step and held over it. All four at 0 (the
 * default) make the acting forces the commanded ones exactly, as before. In model exchange the
 * derivatives use the commanded forces (the lag and the limit are a co-simulation feature).
 *
 * The true plant's actuators (autopilot/core/plant_actuators.py, term for term): up to four fins
 * (slot k: finK_*; area 0 = no fin) whose deflections finK_angle follow the commands finK_cmd
 * (clipped to the travel) through the servos' lag and rate limit, and whose speed-squared lift, with
 * stall past fin_stall_angle, adds pitch and yaw moments; the surge force limited to thrust_max_u;
 * the net buoyancy. With no fin, no limit and no buoyancy the plant is the one above, bit for bit.
 * In model exchange the fins sit at their commands within their travel.
 *
 * AUV_VARIABLES is the single table of variables: the C code builds its enum and start values from it
 * and the Python build script (plant_fmu/build.py) parses it to write modelDescription.xml.
 * Columns: value reference, C name, kind, start value, unit, description.
 */
#ifndef AUV_MODEL_H
#define AUV_MODEL_H

#include <stddef.h>

#define AUV_VARIABLES(X) \
    X( 0, x,         AUV_STATE,  0.0,    "m",       "north position (NED)") \
    X( 1, y,         AUV_STATE,  0.0,    "m",       "east position (NED)") \
    X( 2, z,         AUV_STATE,  0.0,    "m",       "down position (depth, NED)") \
    X( 3, theta,     AUV_STATE,  0.0,    "rad",     "pitch angle") \
    X( 4, psi,       AUV_STATE,  0.0,    "rad",     "yaw angle") \
    X( 5, u,         AUV_STATE,  0.0,    "m/s",     "surge velocity through the water") \
    X( 6, v,         AUV_STATE,  0.0,    "m/s",     "sway velocity through the water") \
    X( 7, w,         AUV_STATE,  0.0,    "m/s",     "heave velocity through the water") \
    X( 8, q,         AUV_STATE,  0.0,    "rad/s",   "pitch rate") \
    X( 9, r,         AUV_STATE,  0.0,    "rad/s",   "yaw rate") \
    X(10, der_x,     AUV_DER,    0.0,    "m/s",     "time derivative of x") \
    X(11, der_y,     AUV_DER,    0.0,    "m/s",     "time derivative of y") \
    X(12, der_z,     AUV_DER,    0.0,    "m/s",     "time derivative of z") \
    X(13, der_theta, AUV_DER,    0.0,    "rad/s",   "time derivative of theta") \
    X(14, der_psi,   AUV_DER,    0.0,    "rad/s",   "time derivative of psi") \
    X(15, der_u,     AUV_DER,    0.0,    "m/s2",    "time derivative of u") \
    X(16, der_v,     AUV_DER,    0.0,    "m/s2",    "time derivative of v") \
    X(17, der_w,     AUV_DER,    0.0,    "m/s2",    "time derivative of w") \
    X(18, der_q,     AUV_DER,    0.0,    "rad/s2",  "time derivative of q") \
    X(19, der_r,     AUV_DER,    0.0,    "rad/s2",  "time derivative of r") \
    X(20, tau_u,     AUV_INPUT,  0.0,    "N",       "surge force") \
    X(21, tau_q,     AUV_INPUT,  0.0,    "N.m",     "pitch moment") \
    X(22, tau_r,     AUV_INPUT,  0.0,    "N.m",     "yaw moment") \
    X(23, current_n, AUV_INPUT,  0.0,    "m/s",     "ocean current, north component of the water velocity") \
    X(24, current_e, AUV_INPUT,  0.0,    "m/s",     "ocean current, east component of the water velocity") \
    X(25, current_d, AUV_INPUT,  0.0,    "m/s",     "ocean current, down component of the water velocity") \
    X(26, m11,       AUV_MASS,   1116.0, "kg",      "surge mass incl. added mass") \
    X(27, m22,       AUV_MASS,   2133.0, "kg",      "sway mass incl. added mass") \
    X(28, m33,       AUV_MASS,   2133.0, "kg",      "heave mass incl. added mass") \
    X(29, m55,       AUV_MASS,   4061.0, "kg.m2",   "pitch inertia incl. added inertia") \
    X(30, m66,       AUV_MASS,   4061.0, "kg.m2",   "yaw inertia incl. added inertia") \
    X(31, d11,       AUV_DAMP,   25.5,   "kg/s",    "linear surge damping") \
    X(32, d22,       AUV_DAMP,   138.0,  "kg/s",    "linear sway damping") \
    X(33, d33,       AUV_DAMP,   138.0,  "kg/s",    "linear heave damping") \
    X(34, d55,       AUV_DAMP,   490.0,  "kg.m2/s", "linear pitch damping") \
    X(35, d66,       AUV_DAMP,   490.0,  "kg.m2/s", "linear yaw damping") \
    X(36, G,         AUV_DAMP,   69.42,  "N.m",     "pitch restoring moment coefficient rho g nabla GM_L") \
    X(37, x0,        AUV_START,  0.0,    "m",       "initial x") \
    X(38, y0,        AUV_START,  0.0,    "m",       "initial y") \
    X(39, z0,        AUV_START,  0.0,    "m",       "initial z") \
    X(40, theta0,    AUV_START,  0.0,    "rad",     "initial theta, |theta0| < pi/2") \
    X(41, psi0,      AUV_START,  0.0,    "rad",     "initial psi") \
    X(42, u0,        AUV_START,  0.0,    "m/s",     "initial u") \
    X(43, v0,        AUV_START,  0.0,    "m/s",     "initial v") \
    X(44, w0,        AUV_START,  0.0,    "m/s",     "initial w") \
    X(45, q0,        AUV_START,  0.0,    "rad/s",   "initial q") \
    X(46, r0,        AUV_START,  0.0,    "rad/s",   "initial r") \
    X(47, h,         AUV_STEP,   0.0025, "s",       "maximum internal RK4 step (co-simulation)") \
    X(48, thrust_tau_u, AUV_FORCE, 0.0,  "N",       "surge force the thrusters produce (after lag and rate limit)") \
    X(49, thrust_tau_q, AUV_FORCE, 0.0,  "N.m",     "pitch moment the thrusters produce (after lag and rate limit)") \
    X(50, thrust_tau_r, AUV_FORCE, 0.0,  "N.m",     "yaw moment the thrusters produce (after lag and rate limit)") \
    X(51, thruster_time_constant, AUV_ACT, 0.0, "s", "first-order lag of the thrusters' forces (0: none)") \
    X(52, thruster_rate_u, AUV_ACT, 0.0, "N/s",     "rate limit of the surge force (0: none)") \
    X(53, thruster_rate_q, AUV_ACT, 0.0, "N.m/s",   "rate limit of the pitch moment (0: none)") \
    X(54, thruster_rate_r, AUV_ACT, 0.0, "N.m/s",   "rate limit of the yaw moment (0: none)") \
    X(55, rho, AUV_ACT, 1025.0, "kg/m3", "water density (fin lift)") \
    X(56, fin_stall_angle, AUV_ACT, 0.0, "rad", "fin stall angle of the effective angle of attack (0: no stall)") \
    X(57, fin_stall_sharpness, AUV_SHARP, 50.0, "1/rad", "how fast the fin lift blends into the flat-plate lift past the stall angle") \
    X(58, fin_normal_coefficient, AUV_ACT, 1.2, "1", "normal-force coefficient C_N90 of the fins' flat-plate lift beyond stall") \
    X(59, fin_time_constant, AUV_ACT, 0.0, "s", "first-order lag of the fin servos (0: none)") \
    X(60, fin_rate_limit, AUV_ACT, 0.0, "rad/s", "rate limit of the fin servos (0: none)") \
    X(61, thrust_max_u, AUV_ACT, 0.0, "N", "largest |surge force| of the propeller/thrusters (0: no limit)") \
    X(62, net_buoyancy, AUV_FREE, 0.0, "N", "net buoyancy B - W (> 0 floats up)") \
    X(63, fin1_x, AUV_FREE, 0.0, "m", "fin 1: position on the hull axis (aft < 0)") \
    X(64, fin1_ly, AUV_FREE, 0.0, "1", "fin 1: lift direction of a positive deflection, y (unit with lz)") \
    X(65, fin1_lz, AUV_FREE, 0.0, "1", "fin 1: lift direction of a positive deflection, z") \
    X(66, fin1_area, AUV_ACT, 0.0, "m2", "fin 1: planform area (0: no fin in this slot)") \
    X(67, fin1_lift_slope, AUV_ACT, 0.0, "1/rad", "fin 1: lift-curve slope C_La") \
    X(68, fin1_max_angle, AUV_ACT, 0.0, "rad", "fin 1: deflection limit (travel +-)") \
    X(69, fin1_cmd, AUV_INPUT, 0.0, "rad", "fin 1: commanded deflection") \
    X(70, fin1_angle, AUV_FIN, 0.0, "rad", "fin 1: deflection of the servo (after lag, rate limit and travel)") \
    X(71, fin2_x, AUV_FREE, 0.0, "m", "fin 2: position on the hull axis (aft < 0)") \
    X(72, fin2_ly, AUV_FREE, 0.0, "1", "fin 2: lift direction of a positive deflection, y (unit with lz)") \
    X(73, fin2_lz, AUV_FREE, 0.0, "1", "fin 2: lift direction of a positive deflection, z") \
    X(74, fin2_area, AUV_ACT, 0.0, "m2", "fin 2: planform area (0: no fin in this slot)") \
    X(75, fin2_lift_slope, AUV_ACT, 0.0, "1/rad", "fin 2: lift-curve slope C_La") \
    X(76, fin2_max_angle, AUV_ACT, 0.0, "rad", "fin 2: deflection limit (travel +-)") \
    X(77, fin2_cmd, AUV_INPUT, 0.0, "rad", "fin 2: commanded deflection") \
    X(78, fin2_angle, AUV_FIN, 0.0, "rad", "fin 2: deflection of the servo (after lag, rate limit and travel)") \
    X(79, fin3_x, AUV_FREE, 0.0, "m", "fin 3: position on the hull axis (aft < 0)") \
    X(80, fin3_ly, AUV_FREE, 0.0, "1", "fin 3: lift direction of a positive deflection, y (unit with lz)") \
    X(81, fin3_lz, AUV_FREE, 0.0, "1", "fin 3: lift direction of a positive deflection, z") \
    X(82, fin3_area, AUV_ACT, 0.0, "m2", "fin 3: planform area (0: no fin in this slot)") \
    X(83, fin3_lift_slope, AUV_ACT, 0.0, "1/rad", "fin 3: lift-curve slope C_La") \
    X(84, fin3_max_angle, AUV_ACT, 0.0, "rad", "fin 3: deflection limit (travel +-)") \
    X(85, fin3_cmd, AUV_INPUT, 0.0, "rad", "fin 3: commanded deflection") \
    X(86, fin3_angle, AUV_FIN, 0.0, "rad", "fin 3: deflection of the servo (after lag, rate limit and travel)") \
    X(87, fin4_x, AUV_FREE, 0.0, "m", "fin 4: position on the hull axis (aft < 0)") \
    X(88, fin4_ly, AUV_FREE, 0.0, "1", "fin 4: lift direction of a positive deflection, y (unit with lz)") \
    X(89, fin4_lz, AUV_FREE, 0.0, "1", "fin 4: lift direction of a positive deflection, z") \
    X(90, fin4_area, AUV_ACT, 0.0, "m2", "fin 4: planform area (0: no fin in this slot)") \
    X(91, fin4_lift_slope, AUV_ACT, 0.0, "1/rad", "fin 4: lift-curve slope C_La") \
    X(92, fin4_max_angle, AUV_ACT, 0.0, "rad", "fin 4: deflection limit (travel +-)") \
    X(93, fin4_cmd, AUV_INPUT, 0.0, "rad", "fin 4: commanded deflection") \
    X(94, fin4_angle, AUV_FIN, 0.0, "rad", "fin 4: deflection of the servo (after lag, rate limit and travel)")

enum {
#define AUV_ENUM_(vr, name, kind, start, unit, desc) AUV_VR_##name = vr,
    AUV_VARIABLES(AUV_ENUM_)
#undef AUV_ENUM_
    AUV_NVARS
};

#define AUV_NSTATES 10
#define AUV_VR_STATE0 AUV_VR_x     /* states are value references 0..9 */
#define AUV_VR_DER0 AUV_VR_der_x   /* their derivatives 10..19 */
#define AUV_VR_START0 AUV_VR_x0    /* initial-state parameters 37..46 */
#define AUV_VR_FORCE0 AUV_VR_thrust_tau_u  /* acting forces 48..50 */
#define AUV_VR_RATE0 AUV_VR_thruster_rate_u  /* their rate limits 52..54 */
#define AUV_NFINS 4                 /* fin slots, 8 variables each from fin1_x: */
#define AUV_VR_FIN0 AUV_VR_fin1_x
#define AUV_FIN_STRIDE 8
enum { AUV_FIN_X, AUV_FIN_LY, AUV_FIN_LZ, AUV_FIN_AREA, AUV_FIN_SLOPE, AUV_FIN_MAX, AUV_FIN_CMD, AUV_FIN_ANGLE };

/* Variable kinds (what the glue may set and when). */
enum { AUV_STATE, AUV_DER, AUV_INPUT, AUV_MASS, AUV_DAMP, AUV_START, AUV_STEP, AUV_FORCE, AUV_ACT,
       AUV_SHARP, AUV_FREE, AUV_FIN };

/* All model data: plain old data, so an FMU state is a memcpy of it. */
typedef struct {
    double v[AUV_NVARS]; /* every variable, indexed by value reference */
    double time;         /* model time [s] */
} AuvModel;

/* Kind of the variable with value reference vr, or -1 if there is none. */
int auv_kind(unsigned int vr);

/* Start values of every variable (states from the initial-state parameters). */
void auv_set_defaults(AuvModel *m);

/* Check a value before it is stored: NULL if acceptable, else a static message. */
const char *auv_check_value(unsigned int vr, double value);

/* Copy the initial-state parameters into the state and check the whole model. */
const char *auv_initialize(AuvModel *m);

/* The right-hand side s' = f(s) with the inputs and parameters held in m->v. */
void auv_derivatives(const AuvModel *m, const double *s, double *ds);

/* Refresh the der_* variables from the current state. */
void auv_update_derivatives(AuvModel *m);

/* Number of equal RK4 sub-steps of a step dt with maximum sub-step h. */
int auv_substeps(double dt, double h);

/* Advance the state by dt with auv_substeps(dt, h) RK4 sub-steps (inputs held constant).
 * Returns NULL on success; on failure (non-finite state, |theta| reaching pi/2) the state is left
 * unchanged and a static message is returned. */
const char *auv_advance(AuvModel *m, double dt);

/* NULL if the state is finite and inside the model's domain (|theta| < pi/2). */
const char *auv_check_state(const double *s);

#endif
