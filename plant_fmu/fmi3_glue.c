/* FMI 3.0 Co-Simulation and Model Exchange API for the AUV plant (maps onto instance.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "auv_config.h" /* AUV_TOKEN (the instantiation token), written by the build */
#include "fmi3Functions.h"
#include "instance.h"

#define UNUSED(x) (void)(x)
#define INST ((Instance *)instance)
#define TIME_VR 1000u /* value reference of "time" (build.py TIME_VR3) */

typedef struct {
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logMessage;
    int event_mode_used;
} Env3;

static void log_fmi3(Instance *inst, Status status, const char *category, const char *message) {
    Env3 *env = (Env3 *)inst->env;
    if (env && env->logMessage) env->logMessage(env->environment, (fmi3Status)status, category, message);
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String instantiationToken, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                int is_cs, int event_mode_used) {
    Env3 *env = (Env3 *)calloc(1, sizeof(Env3));
    if (!env) return NULL;
    env->environment = instanceEnvironment;
    env->logMessage = logMessage;
    env->event_mode_used = event_mode_used;
    Instance *inst = inst_new(instanceName, is_cs, loggingOn ? 1 : 0, log_fmi3, env, calloc, free);
    if (!inst) {
        free(env);
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, AUV_TOKEN) != 0) {
        inst_log(inst, ST_ERROR, "logStatusError", "instantiate: token %s does not match this binary (%s)",
                 instantiationToken ? instantiationToken : "(null)", AUV_TOKEN);
        inst_free(inst);
        free(env);
        return NULL;
    }
    return inst;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    UNUSED(nCategories);
    UNUSED(categories);
    if (!instance) return fmi3Error;
    INST->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    UNUSED(resourcePath);
    UNUSED(visible);
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 0, 0);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    UNUSED(resourcePath);
    UNUSED(visible);
    UNUSED(earlyReturnAllowed);
    UNUSED(requiredIntermediateVariables);
    UNUSED(nRequiredIntermediateVariables);
    UNUSED(intermediateUpdate);
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 1,
                       eventModeUsed ? 1 : 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    UNUSED(instanceName);
    UNUSED(instantiationToken);
    UNUSED(resourcePath);
    UNUSED(visible);
    UNUSED(loggingOn);
    UNUSED(clockUpdate);
    UNUSED(lockPreemption);
    UNUSED(unlockPreemption);
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Scheduled Execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (!instance) return;
    void *env = INST->env;
    inst_free(INST);
    free(env);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    UNUSED(toleranceDefined);
    UNUSED(tolerance);
    UNUSED(stopTimeDefined);
    UNUSED(stopTime);
    return (fmi3Status)inst_enter_init(INST, startTime);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Status st = inst_exit_init(INST);
    if (st == ST_OK && INST->is_cs && ((Env3 *)INST->env)->event_mode_used) INST->phase = PH_EVENT;
    return (fmi3Status)st;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    if (inst_check(INST, "fmi3EnterEventMode", PH_STEP | PH_CONT | PH_EVENT) != ST_OK) return fmi3Error;
    INST->phase = PH_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    if (inst_check(INST, "fmi3Terminate", PH_INIT | PH_RUNNING) != ST_OK) return fmi3Error;
    INST->phase = PH_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    if (!instance) return fmi3Error;
    inst_reset(INST);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    if (!instance) return fmi3Error;
    if (nValues != nValueReferences) {
        inst_log(INST, ST_ERROR, "logStatusError", "fmi3GetFloat64: nValues != nValueReferences (no arrays here)");
        return fmi3Error;
    }
    for (size_t i = 0; i < nValueReferences; i++) {
        if (valueReferences[i] == TIME_VR) { /* the independent variable: element by element */
            for (size_t j = 0; j < nValueReferences; j++) {
                if (valueReferences[j] == TIME_VR) {
                    values[j] = INST->model.time;
                } else if (inst_get_reals(INST, &valueReferences[j], 1, &values[j]) != ST_OK) {
                    return fmi3Error;
                }
            }
            return fmi3OK;
        }
    }
    return (fmi3Status)inst_get_reals(INST, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    if (!instance) return fmi3Error;
    if (nValues != nValueReferences) {
        inst_log(INST, ST_ERROR, "logStatusError", "fmi3SetFloat64: nValues != nValueReferences (no arrays here)");
        return fmi3Error;
    }
    return (fmi3Status)inst_set_reals(INST, valueReferences, nValueReferences, values);
}

/* The model has only Float64 variables: every other type is refused unless the call is empty. */
static fmi3Status no_such_variable(fmi3Instance instance, size_t n, const char *fname) {
    if (!instance) return fmi3Error;
    if (n == 0) return fmi3OK;
    inst_log(INST, ST_ERROR, "logStatusError", "%s: this FMU has no variables of this type", fname);
    return fmi3Error;
}

#define NO_GET(fname, T)                                                                                  \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                     T values[], size_t nValues) {                                                        \
        UNUSED(valueReferences);                                                                          \
        UNUSED(values);                                                                                   \
        UNUSED(nValues);                                                                                  \
        return no_such_variable(instance, nValueReferences, #fname);                                      \
    }
#define NO_SET(fname, T)                                                                                  \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                     const T values[], size_t nValues) {                                                  \
        UNUSED(valueReferences);                                                                          \
        UNUSED(values);                                                                                   \
        UNUSED(nValues);                                                                                  \
        return no_such_variable(instance, nValueReferences, #fname);                                      \
    }

NO_GET(fmi3GetFloat32, fmi3Float32)
NO_GET(fmi3GetInt8, fmi3Int8)
NO_GET(fmi3GetUInt8, fmi3UInt8)
NO_GET(fmi3GetInt16, fmi3Int16)
NO_GET(fmi3GetUInt16, fmi3UInt16)
NO_GET(fmi3GetInt32, fmi3Int32)
NO_GET(fmi3GetUInt32, fmi3UInt32)
NO_GET(fmi3GetInt64, fmi3Int64)
NO_GET(fmi3GetUInt64, fmi3UInt64)
NO_GET(fmi3GetBoolean, fmi3Boolean)
NO_GET(fmi3GetString, fmi3String)
NO_SET(fmi3SetFloat32, fmi3Float32)
NO_SET(fmi3SetInt8, fmi3Int8)
NO_SET(fmi3SetUInt8, fmi3UInt8)
NO_SET(fmi3SetInt16, fmi3Int16)
NO_SET(fmi3SetUInt16, fmi3UInt16)
NO_SET(fmi3SetInt32, fmi3Int32)
NO_SET(fmi3SetUInt32, fmi3UInt32)
NO_SET(fmi3SetInt64, fmi3Int64)
NO_SET(fmi3SetUInt64, fmi3UInt64)
NO_SET(fmi3SetBoolean, fmi3Boolean)
NO_SET(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    UNUSED(valueReferences);
    UNUSED(valueSizes);
    UNUSED(values);
    UNUSED(nValues);
    return no_such_variable(instance, nValueReferences, "fmi3GetBinary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    UNUSED(valueReferences);
    UNUSED(valueSizes);
    UNUSED(values);
    UNUSED(nValues);
    return no_such_variable(instance, nValueReferences, "fmi3SetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    UNUSED(valueReferences);
    UNUSED(values);
    return no_such_variable(instance, nValueReferences, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    UNUSED(valueReferences);
    UNUSED(values);
    return no_such_variable(instance, nValueReferences, "fmi3SetClock");
}

static fmi3Status not_provided(fmi3Instance instance, const char *fname) {
    if (!instance) return fmi3Error;
    inst_log(INST, ST_ERROR, "logStatusError", "%s: not provided by this FMU", fname);
    return fmi3Error;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    UNUSED(valueReference);
    UNUSED(nDependencies);
    return not_provided(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    UNUSED(dependent);
    UNUSED(elementIndicesOfDependent);
    UNUSED(independents);
    UNUSED(elementIndicesOfIndependents);
    UNUSED(dependencyKinds);
    UNUSED(nDependencies);
    return not_provided(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)inst_get_fmu_state(INST, FMUState);
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return (fmi3Status)inst_set_fmu_state(INST, FMUState);
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)inst_free_fmu_state(INST, FMUState);
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    UNUSED(FMUState);
    if (!instance || !size) return fmi3Error;
    *size = inst_serialized_size();
    return fmi3OK;
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return (fmi3Status)inst_serialize(INST, FMUState, serializedState, size);
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return (fmi3Status)inst_deserialize(INST, serializedState, size, FMUState);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    UNUSED(unknowns);
    UNUSED(nUnknowns);
    UNUSED(knowns);
    UNUSED(nKnowns);
    UNUSED(seed);
    UNUSED(nSeed);
    UNUSED(sensitivity);
    UNUSED(nSensitivity);
    return not_provided(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    UNUSED(unknowns);
    UNUSED(nUnknowns);
    UNUSED(knowns);
    UNUSED(nKnowns);
    UNUSED(seed);
    UNUSED(nSeed);
    UNUSED(sensitivity);
    UNUSED(nSensitivity);
    return not_provided(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3EnterConfigurationMode (no structural parameters)");
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return not_provided(instance, "fmi3ExitConfigurationMode (no structural parameters)");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    UNUSED(valueReferences);
    UNUSED(intervals);
    UNUSED(qualifiers);
    return no_such_variable(instance, nValueReferences, "fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    UNUSED(valueReferences);
    UNUSED(counters);
    UNUSED(resolutions);
    UNUSED(qualifiers);
    return no_such_variable(instance, nValueReferences, "fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    UNUSED(valueReferences);
    UNUSED(shifts);
    return no_such_variable(instance, nValueReferences, "fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    UNUSED(valueReferences);
    UNUSED(counters);
    UNUSED(resolutions);
    return no_such_variable(instance, nValueReferences, "fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    UNUSED(valueReferences);
    UNUSED(intervals);
    return no_such_variable(instance, nValueReferences, "fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    UNUSED(valueReferences);
    UNUSED(counters);
    UNUSED(resolutions);
    return no_such_variable(instance, nValueReferences, "fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    UNUSED(valueReferences);
    UNUSED(shifts);
    return no_such_variable(instance, nValueReferences, "fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    UNUSED(valueReferences);
    UNUSED(counters);
    UNUSED(resolutions);
    return no_such_variable(instance, nValueReferences, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    if (inst_check(INST, "fmi3EvaluateDiscreteStates", PH_INIT | PH_RUNNING) != ST_OK) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    if (inst_check(INST, "fmi3UpdateDiscreteStates", PH_EVENT) != ST_OK) return fmi3Error;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---- Model Exchange ---- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    if (inst_check(INST, "fmi3EnterContinuousTimeMode", PH_EVENT) != ST_OK) return fmi3Error;
    if (INST->is_cs) return not_provided(instance, "fmi3EnterContinuousTimeMode in co-simulation");
    INST->phase = PH_CONT;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    if (inst_check(INST, "fmi3CompletedIntegratorStep", PH_CONT) != ST_OK) return fmi3Error;
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    const char *msg = auv_check_state(&INST->model.v[AUV_VR_STATE0]);
    if (msg) {
        inst_log(INST, ST_ERROR, "logStatusError", "fmi3CompletedIntegratorStep: %s", msg);
        return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { return (fmi3Status)inst_set_time(INST, time); }

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    return (fmi3Status)inst_set_states(INST, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    return (fmi3Status)inst_get_derivatives(INST, derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    UNUSED(eventIndicators);
    if (!instance) return fmi3Error;
    return nEventIndicators == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    return (fmi3Status)inst_get_states(INST, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    return (fmi3Status)inst_get_nominals(INST, nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    if (!instance || !nEventIndicators) return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    if (!instance || !nContinuousStates) return fmi3Error;
    *nContinuousStates = AUV_NSTATES;
    return fmi3OK;
}

/* ---- Co-Simulation ---- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    if (inst_check(INST, "fmi3EnterStepMode", PH_EVENT) != ST_OK) return fmi3Error;
    if (!INST->is_cs) return not_provided(instance, "fmi3EnterStepMode in model exchange");
    INST->phase = PH_STEP;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    UNUSED(valueReferences);
    UNUSED(nValueReferences);
    UNUSED(orders);
    UNUSED(values);
    UNUSED(nValues);
    return not_provided(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    if (!instance) return fmi3Error;
    Status st = inst_do_step(INST, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = INST->model.time;
    return (fmi3Status)st;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    UNUSED(clockReference);
    UNUSED(activationTime);
    return not_provided(instance, "fmi3ActivateModelPartition");
}
