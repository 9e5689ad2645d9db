/* FMI-version-independent glue; see instance.h. */
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SNAPSHOT_MAGIC 0x41555653u /* "AUVS" */

typedef struct {
    unsigned int magic;
    unsigned int size;
    Phase phase;
    AuvModel model;
} Snapshot;

static const char *var_name(unsigned int vr) {
    switch (vr) {
#define AUV_NAME_(vr_, name, kind, start, unit, desc) case vr_: return #name;
        AUV_VARIABLES(AUV_NAME_)
#undef AUV_NAME_
    default: return "?";
    }
}

Instance *inst_new(const char *name, int is_cs, int logging_on, AuvLogFn log, void *env,
                   void *(*alloc)(size_t, size_t), void (*dealloc)(void *)) {
    if (!alloc || !dealloc) return NULL;
    Instance *inst = (Instance *)alloc(1, sizeof(Instance));
    if (!inst) return NULL;
    const char *n = name ? name : "AUVPlant";
    inst->name = (char *)alloc(strlen(n) + 1, 1);
    if (!inst->name) {
        dealloc(inst);
        return NULL;
    }
    strcpy(inst->name, n);
    inst->is_cs = is_cs;
    inst->logging_on = logging_on;
    inst->log = log;
    inst->env = env;
    inst->alloc = alloc;
    inst->dealloc = dealloc;
    inst_reset(inst);
    return inst;
}

void inst_free(Instance *inst) {
    if (!inst) return;
    void (*dealloc)(void *) = inst->dealloc;
    dealloc(inst->name);
    dealloc(inst);
}

void inst_reset(Instance *inst) {
    auv_set_defaults(&inst->model);
    inst->phase = PH_INSTANTIATED;
}

void inst_log(Instance *inst, Status status, const char *category, const char *fmt, ...) {
    if (!inst || !inst->log) return;
    if (status < ST_ERROR && !inst->logging_on) return;
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    inst->log(inst, status, category, buf);
}

Status inst_check(Instance *inst, const char *fname, int mask) {
    if (!inst) return ST_ERROR;
    if (!(inst->phase & mask)) {
        inst_log(inst, ST_ERROR, "logStatusError", "%s: not allowed in the current state (phase %d)", fname,
                 (int)inst->phase);
        return ST_ERROR;
    }
    return ST_OK;
}

static void sync_start_states(Instance *inst) {
    /* Before the end of initialization the states are "calculated" from the initial-state parameters. */
    if (inst->phase & (PH_INSTANTIATED | PH_INIT)) {
        memcpy(&inst->model.v[AUV_VR_STATE0], &inst->model.v[AUV_VR_START0], AUV_NSTATES * sizeof(double));
    }
}

Status inst_set_reals(Instance *inst, const unsigned int *vr, size_t n, const double *value) {
    if (inst_check(inst, "set real", PH_INSTANTIATED | PH_INIT | PH_RUNNING) != ST_OK) return ST_ERROR;
    if (n > 0 && (!vr || !value)) return ST_ERROR;
    /* validate everything first, so a refused call changes nothing */
    for (size_t i = 0; i < n; i++) {
        int kind = auv_kind(vr[i]);
        if (kind < 0) {
            inst_log(inst, ST_ERROR, "logStatusError", "set real: unknown value reference %u", vr[i]);
            return ST_ERROR;
        }
        if (kind == AUV_STATE || kind == AUV_DER || kind == AUV_FORCE || kind == AUV_FIN) {
            inst_log(inst, ST_ERROR, "logStatusError", "set real: %s is an output and cannot be set",
                     var_name(vr[i]));
            return ST_ERROR;
        }
        if (kind != AUV_INPUT && !(inst->phase & (PH_INSTANTIATED | PH_INIT))) {
            inst_log(inst, ST_ERROR, "logStatusError",
                     "set real: parameter %s is fixed and can only be set before the end of initialization",
                     var_name(vr[i]));
            return ST_ERROR;
        }
        const char *msg = auv_check_value(vr[i], value[i]);
        if (msg) {
            inst_log(inst, ST_ERROR, "logStatusError", "set real: refused %s = %g: %s", var_name(vr[i]), value[i],
                     msg);
            return ST_ERROR;
        }
    }
    for (size_t i = 0; i < n; i++) inst->model.v[vr[i]] = value[i];
    return ST_OK;
}

Status inst_get_reals(Instance *inst, const unsigned int *vr, size_t n, double *value) {
    if (inst_check(inst, "get real", PH_ANY) != ST_OK) return ST_ERROR;
    if (n > 0 && (!vr || !value)) return ST_ERROR;
    int need_der = 0;
    for (size_t i = 0; i < n; i++) {
        int kind = auv_kind(vr[i]);
        if (kind < 0) {
            inst_log(inst, ST_ERROR, "logStatusError", "get real: unknown value reference %u", vr[i]);
            return ST_ERROR;
        }
        if (kind == AUV_DER) need_der = 1;
    }
    sync_start_states(inst);
    if (need_der) auv_update_derivatives(&inst->model);
    for (size_t i = 0; i < n; i++) value[i] = inst->model.v[vr[i]];
    return ST_OK;
}

Status inst_enter_init(Instance *inst, double start_time) {
    if (inst_check(inst, "enter initialization mode", PH_INSTANTIATED) != ST_OK) return ST_ERROR;
    if (!isfinite(start_time)) {
        inst_log(inst, ST_ERROR, "logStatusError", "enter initialization mode: start time is not finite");
        return ST_ERROR;
    }
    inst->model.time = start_time;
    inst->phase = PH_INIT;
    return ST_OK;
}

Status inst_exit_init(Instance *inst) {
    if (inst_check(inst, "exit initialization mode", PH_INIT) != ST_OK) return ST_ERROR;
    const char *msg = auv_initialize(&inst->model);
    if (msg) {
        inst_log(inst, ST_ERROR, "logStatusError", "exit initialization mode: %s", msg);
        return ST_ERROR;
    }
    inst->phase = inst->is_cs ? PH_STEP : PH_EVENT;
    inst_log(inst, ST_OK, "logEvents", "initialized at t = %g s, h = %g s", inst->model.time, inst->model.v[AUV_VR_h]);
    return ST_OK;
}

Status inst_do_step(Instance *inst, double t, double dt) {
    if (inst_check(inst, "do step", PH_STEP) != ST_OK) return ST_ERROR;
    if (!isfinite(t) || !isfinite(dt) || dt < 0.0) {
        inst_log(inst, ST_ERROR, "logStatusError", "do step: bad communication point %g or step %g", t, dt);
        return ST_ERROR;
    }
    const char *msg = auv_advance(&inst->model, dt);
    if (msg) {
        inst_log(inst, ST_ERROR, "logStatusError", "do step at t = %g s: %s", t, msg);
        return ST_ERROR;
    }
    inst->model.time = t + dt;
    return ST_OK;
}

Status inst_set_time(Instance *inst, double t) {
    if (inst_check(inst, "set time", PH_EVENT | PH_CONT) != ST_OK) return ST_ERROR;
    if (!isfinite(t)) {
        inst_log(inst, ST_ERROR, "logStatusError", "set time: time is not finite");
        return ST_ERROR;
    }
    inst->model.time = t;
    return ST_OK;
}

static Status check_n(Instance *inst, const char *fname, size_t n, const void *p) {
    if (n != AUV_NSTATES || !p) {
        inst_log(inst, ST_ERROR, "logStatusError", "%s: expected %d states, got %zu", fname, AUV_NSTATES, n);
        return ST_ERROR;
    }
    return ST_OK;
}

Status inst_set_states(Instance *inst, const double *x, size_t n) {
    if (inst_check(inst, "set continuous states", PH_EVENT | PH_CONT) != ST_OK) return ST_ERROR;
    if (check_n(inst, "set continuous states", n, x) != ST_OK) return ST_ERROR;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(x[i])) {
            inst_log(inst, ST_ERROR, "logStatusError", "set continuous states: state %s is not finite",
                     var_name((unsigned int)i));
            return ST_ERROR;
        }
    }
    memcpy(&inst->model.v[AUV_VR_STATE0], x, n * sizeof(double));
    return ST_OK;
}

Status inst_get_states(Instance *inst, double *x, size_t n) {
    if (inst_check(inst, "get continuous states", PH_ANY) != ST_OK) return ST_ERROR;
    if (check_n(inst, "get continuous states", n, x) != ST_OK) return ST_ERROR;
    sync_start_states(inst);
    memcpy(x, &inst->model.v[AUV_VR_STATE0], n * sizeof(double));
    return ST_OK;
}

Status inst_get_derivatives(Instance *inst, double *dx, size_t n) {
    if (inst_check(inst, "get derivatives", PH_ANY) != ST_OK) return ST_ERROR;
    if (check_n(inst, "get derivatives", n, dx) != ST_OK) return ST_ERROR;
    sync_start_states(inst);
    const char *msg = auv_check_state(&inst->model.v[AUV_VR_STATE0]);
    if (msg) {
        inst_log(inst, ST_ERROR, "logStatusError", "get derivatives at t = %g s: %s", inst->model.time, msg);
        return ST_ERROR;
    }
    auv_update_derivatives(&inst->model);
    memcpy(dx, &inst->model.v[AUV_VR_DER0], n * sizeof(double));
    return ST_OK;
}

Status inst_get_nominals(Instance *inst, double *x, size_t n) {
    if (inst_check(inst, "get nominals", PH_ANY) != ST_OK) return ST_ERROR;
    if (check_n(inst, "get nominals", n, x) != ST_OK) return ST_ERROR;
    for (size_t i = 0; i < n; i++) x[i] = 1.0;
    return ST_OK;
}

Status inst_get_fmu_state(Instance *inst, void **state) {
    if (inst_check(inst, "get FMU state", PH_ANY) != ST_OK) return ST_ERROR;
    if (!state) return ST_ERROR;
    Snapshot *s = (Snapshot *)*state;
    if (!s) {
        s = (Snapshot *)inst->alloc(1, sizeof(Snapshot));
        if (!s) {
            inst_log(inst, ST_ERROR, "logStatusError", "get FMU state: out of memory");
            return ST_ERROR;
        }
        *state = s;
    }
    s->magic = SNAPSHOT_MAGIC;
    s->size = (unsigned int)sizeof(Snapshot);
    s->phase = inst->phase;
    s->model = inst->model;
    return ST_OK;
}

static int valid_snapshot(const Snapshot *s) {
    return s && s->magic == SNAPSHOT_MAGIC && s->size == sizeof(Snapshot) && (s->phase & PH_ANY);
}

Status inst_set_fmu_state(Instance *inst, const void *state) {
    if (inst_check(inst, "set FMU state", PH_ANY) != ST_OK) return ST_ERROR;
    const Snapshot *s = (const Snapshot *)state;
    if (!valid_snapshot(s)) {
        inst_log(inst, ST_ERROR, "logStatusError", "set FMU state: not a state of this FMU");
        return ST_ERROR;
    }
    inst->phase = s->phase;
    inst->model = s->model;
    return ST_OK;
}

Status inst_free_fmu_state(Instance *inst, void **state) {
    if (!inst || !state) return ST_ERROR;
    if (*state) inst->dealloc(*state);
    *state = NULL;
    return ST_OK;
}

size_t inst_serialized_size(void) { return sizeof(Snapshot); }

Status inst_serialize(Instance *inst, const void *state, unsigned char *buf, size_t size) {
    if (inst_check(inst, "serialize FMU state", PH_ANY) != ST_OK) return ST_ERROR;
    if (!valid_snapshot((const Snapshot *)state) || !buf || size < sizeof(Snapshot)) {
        inst_log(inst, ST_ERROR, "logStatusError", "serialize FMU state: bad state or buffer too small");
        return ST_ERROR;
    }
    memcpy(buf, state, sizeof(Snapshot));
    return ST_OK;
}

Status inst_deserialize(Instance *inst, const unsigned char *buf, size_t size, void **state) {
    if (inst_check(inst, "deserialize FMU state", PH_ANY) != ST_OK) return ST_ERROR;
    Snapshot tmp;
    if (!buf || size != sizeof(Snapshot) || !state) {
        inst_log(inst, ST_ERROR, "logStatusError", "deserialize FMU state: wrong size %zu (expected %zu)", size,
                 sizeof(Snapshot));
        return ST_ERROR;
    }
    memcpy(&tmp, buf, sizeof tmp);
    if (!valid_snapshot(&tmp)) {
        inst_log(inst, ST_ERROR, "logStatusError", "deserialize FMU state: not a state of this FMU");
        return ST_ERROR;
    }
    for (int i = 0; i < AUV_NVARS; i++) {
        if (auv_check_value((unsigned int)i, tmp.model.v[i]) && auv_kind((unsigned int)i) != AUV_STATE &&
            auv_kind((unsigned int)i) != AUV_DER) {
            inst_log(inst, ST_ERROR, "logStatusError", "deserialize FMU state: invalid value of %s",
                     var_name((unsigned int)i));
            return ST_ERROR;
        }
    }
    if (!*state) {
        *state = inst->alloc(1, sizeof(Snapshot));
        if (!*state) return ST_ERROR;
    }
    memcpy(*state, &tmp, sizeof tmp);
    return ST_OK;
}
