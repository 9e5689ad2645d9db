/*
 * FMI-version-independent part of the FMI glue: one model instance, its phase (the FMI state
 * machine), checked get/set of values, stepping, and FMU-state snapshots. fmi2_glue.c and
 * fmi3_glue.c map the FMI 2 / FMI 3 API onto these functions. FMI 2 and FMI 3 use the same
 * numeric status codes (OK 0, Warning 1, Discard 2, Error 3, Fatal 4).
 */
#ifndef AUV_INSTANCE_H
#define AUV_INSTANCE_H

#include <stddef.h>

#include "model.h"

typedef enum { ST_OK = 0, ST_WARNING = 1, ST_DISCARD = 2, ST_ERROR = 3, ST_FATAL = 4 } Status;

/* Phases (bit masks, so a function can list where it is allowed). */
typedef enum {
    PH_INSTANTIATED = 1 << 0,
    PH_INIT = 1 << 1,
    PH_STEP = 1 << 2,       /* co-simulation step mode */
    PH_EVENT = 1 << 3,      /* model-exchange event mode */
    PH_CONT = 1 << 4,       /* model-exchange continuous-time mode */
    PH_TERMINATED = 1 << 5,
} Phase;

#define PH_ANY (PH_INSTANTIATED | PH_INIT | PH_STEP | PH_EVENT | PH_CONT | PH_TERMINATED)
#define PH_RUNNING (PH_STEP | PH_EVENT | PH_CONT)

struct Instance;
typedef void (*AuvLogFn)(struct Instance *inst, Status status, const char *category, const char *message);

typedef struct Instance {
    AuvModel model;
    Phase phase;
    int is_cs;       /* 1 co-simulation, 0 model exchange */
    int logging_on;
    char *name;
    AuvLogFn log;    /* version-specific logger adapter */
    void *env;       /* version-specific data (callbacks, environment) */
    void *(*alloc)(size_t n, size_t size);
    void (*dealloc)(void *p);
} Instance;

/* Allocate and set defaults; NULL on failure. */
Instance *inst_new(const char *name, int is_cs, int logging_on, AuvLogFn log, void *env,
                   void *(*alloc)(size_t, size_t), void (*dealloc)(void *));
void inst_free(Instance *inst);
void inst_reset(Instance *inst);

/* Log (errors always, everything else only with logging on). Message is printf-style. */
void inst_log(Instance *inst, Status status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* ST_OK if the instance is non-NULL and in one of the phases in mask, else logs and ST_ERROR. */
Status inst_check(Instance *inst, const char *fname, int mask);

Status inst_set_reals(Instance *inst, const unsigned int *vr, size_t n, const double *value);
Status inst_get_reals(Instance *inst, const unsigned int *vr, size_t n, double *value);

Status inst_enter_init(Instance *inst, double start_time);
Status inst_exit_init(Instance *inst);
Status inst_do_step(Instance *inst, double t, double dt);

/* Model exchange */
Status inst_set_time(Instance *inst, double t);
Status inst_set_states(Instance *inst, const double *x, size_t n);
Status inst_get_states(Instance *inst, double *x, size_t n);
Status inst_get_derivatives(Instance *inst, double *dx, size_t n);
Status inst_get_nominals(Instance *inst, double *x, size_t n);

/* FMU state snapshots */
Status inst_get_fmu_state(Instance *inst, void **state);
Status inst_set_fmu_state(Instance *inst, const void *state);
Status inst_free_fmu_state(Instance *inst, void **state);
size_t inst_serialized_size(void);
Status inst_serialize(Instance *inst, const void *state, unsigned char *buf, size_t size);
Status inst_deserialize(Instance *inst, const unsigned char *buf, size_t size, void **state);

#endif
