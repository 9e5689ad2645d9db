/* FMI 2.0 Co-Simulation and Model Exchange API for the AUV plant (maps onto instance.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "auv_config.h" /* AUV_TOKEN (the GUID), written by the build */
#include "fmi2Functions.h"
#include "instance.h"

#define UNUSED(x) (void)(x)
#define INST ((Instance *)c)

typedef struct {
    fmi2CallbackFunctions cb;
} Env2;

static void log_fmi2(Instance *inst, Status status, const char *category, const char *message) {
    Env2 *env = (Env2 *)inst->env;
    if (env && env->cb.logger)
        env->cb.logger(env->cb.componentEnvironment, inst->name, (fmi2Status)status, category, "%s", message);
}


const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    UNUSED(nCategories);
    UNUSED(categories);
    if (!c) return fmi2Error;
    INST->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    UNUSED(fmuResourceLocation);
    UNUSED(visible);
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    Env2 *env = (Env2 *)functions->allocateMemory(1, sizeof(Env2));
    if (!env) return NULL;
    env->cb = *functions;
    Instance *inst = inst_new(instanceName, fmuType == fmi2CoSimulation, loggingOn ? 1 : 0, log_fmi2, env,
                              functions->allocateMemory, functions->freeMemory);
    if (!inst) {
        functions->freeMemory(env);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        inst_log(inst, ST_ERROR, "logStatusError", "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        goto fail;
    }
    if (!fmuGUID || strcmp(fmuGUID, AUV_TOKEN) != 0) {
        inst_log(inst, ST_ERROR, "logStatusError", "fmi2Instantiate: GUID %s does not match this binary (%s)",
                 fmuGUID ? fmuGUID : "(null)", AUV_TOKEN);
        goto fail;
    }
    return inst;
fail:
    inst_free(inst);
    functions->freeMemory(env);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    Env2 *env = (Env2 *)INST->env;
    fmi2CallbackFreeMemory freeMemory = env->cb.freeMemory;
    inst_free(INST);
    freeMemory(env);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    UNUSED(toleranceDefined);
    UNUSED(tolerance);
    UNUSED(stopTimeDefined);
    UNUSED(stopTime);
    if (inst_check(INST, "fmi2SetupExperiment", PH_INSTANTIATED) != ST_OK) return fmi2Error;
    if (!isfinite(startTime)) return fmi2Error;
    INST->model.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (!c) return fmi2Error;
    return (fmi2Status)inst_enter_init(INST, INST->model.time);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return (fmi2Status)inst_exit_init(INST); }

fmi2Status fmi2Terminate(fmi2Component c) {
    if (inst_check(INST, "fmi2Terminate", PH_INIT | PH_RUNNING) != ST_OK) return fmi2Error;
    INST->phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    if (!c) return fmi2Error;
    inst_reset(INST);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return (fmi2Status)inst_get_reals(INST, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return (fmi2Status)inst_set_reals(INST, vr, nvr, value);
}

/* The model has only Real variables. */
static fmi2Status no_such_variable(fmi2Component c, size_t nvr, const char *fname) {
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    inst_log(INST, ST_ERROR, "logStatusError", "%s: this FMU has no variables of this type", fname);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    UNUSED(vr);
    UNUSED(value);
    return no_such_variable(c, nvr, "fmi2GetInteger");
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    UNUSED(vr);
    UNUSED(value);
    return no_such_variable(c, nvr, "fmi2GetBoolean");
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    UNUSED(vr);
    UNUSED(value);
    return no_such_variable(c, nvr, "fmi2GetString");
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    UNUSED(vr);
    UNUSED(value);
    return no_such_variable(c, nvr, "fmi2SetInteger");
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    UNUSED(vr);
    UNUSED(value);
    return no_such_variable(c, nvr, "fmi2SetBoolean");
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    UNUSED(vr);
    UNUSED(value);
    return no_such_variable(c, nvr, "fmi2SetString");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return (fmi2Status)inst_get_fmu_state(INST, FMUstate);
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return (fmi2Status)inst_set_fmu_state(INST, FMUstate);
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return (fmi2Status)inst_free_fmu_state(INST, FMUstate);
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    UNUSED(FMUstate);
    if (!c || !size) return fmi2Error;
    *size = inst_serialized_size();
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    return (fmi2Status)inst_serialize(INST, FMUstate, (unsigned char *)serializedState, size);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    return (fmi2Status)inst_deserialize(INST, (const unsigned char *)serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    UNUSED(vUnknown_ref);
    UNUSED(nUnknown);
    UNUSED(vKnown_ref);
    UNUSED(nKnown);
    UNUSED(dvKnown);
    UNUSED(dvUnknown);
    if (!c) return fmi2Error;
    inst_log(INST, ST_ERROR, "logStatusError", "fmi2GetDirectionalDerivative: not provided");
    return fmi2Error;
}

/* ---- Model Exchange ---- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    if (inst_check(INST, "fmi2EnterEventMode", PH_EVENT | PH_CONT) != ST_OK) return fmi2Error;
    INST->phase = PH_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    if (inst_check(INST, "fmi2NewDiscreteStates", PH_EVENT) != ST_OK || !eventInfo) return fmi2Error;
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    if (inst_check(INST, "fmi2EnterContinuousTimeMode", PH_EVENT) != ST_OK) return fmi2Error;
    INST->phase = PH_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    if (inst_check(INST, "fmi2CompletedIntegratorStep", PH_CONT) != ST_OK) return fmi2Error;
    if (enterEventMode) *enterEventMode = fmi2False;
    if (terminateSimulation) *terminateSimulation = fmi2False;
    const char *msg = auv_check_state(&INST->model.v[AUV_VR_STATE0]);
    if (msg) {
        inst_log(INST, ST_ERROR, "logStatusError", "fmi2CompletedIntegratorStep: %s", msg);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { return (fmi2Status)inst_set_time(INST, time); }

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    return (fmi2Status)inst_set_states(INST, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    return (fmi2Status)inst_get_derivatives(INST, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    UNUSED(eventIndicators);
    if (!c) return fmi2Error;
    return ni == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    return (fmi2Status)inst_get_states(INST, x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    return (fmi2Status)inst_get_nominals(INST, x_nominal, nx);
}

/* ---- Co-Simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    UNUSED(vr);
    UNUSED(order);
    UNUSED(value);
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    inst_log(INST, ST_ERROR, "logStatusError", "fmi2SetRealInputDerivatives: inputs are not interpolated");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    UNUSED(vr);
    UNUSED(order);
    UNUSED(value);
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    inst_log(INST, ST_ERROR, "logStatusError", "fmi2GetRealOutputDerivatives: not provided");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    return (fmi2Status)inst_do_step(INST, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    if (!c) return fmi2Error;
    inst_log(INST, ST_ERROR, "logStatusError", "fmi2CancelStep: steps are synchronous");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    UNUSED(s);
    UNUSED(value);
    if (!c) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (!c || !value) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = INST->model.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    UNUSED(s);
    UNUSED(value);
    if (!c) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (!c || !value) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    UNUSED(s);
    UNUSED(value);
    if (!c) return fmi2Error;
    return fmi2Discard;
}
