/*
 * fmi3_glue.c -- generic FMI 3.0 Co-Simulation implementation around one
 * model file that implements model.h.  Nothing here knows the quadrotor.
 * It is the FMI 3.0 twin of fmi2_glue.c: the same phases, checks, messages,
 * RK4 sub-stepping and FMU-state block, with the FMI 3.0 calling conventions.
 *
 * - Instances are independent: all mutable data lives in the instance
 *   (FMI 3.0 has no memory callbacks: calloc/free).
 * - Every API call checks the instance's phase (FMI 3.0 Co-Simulation state
 *   machine without event mode: Instantiated, InitializationMode, StepMode,
 *   Terminated, Error); a call in the wrong phase logs a message and returns
 *   fmi3Error, leaving the instance as it was.
 * - Errors and warnings are always reported through the logMessage callback;
 *   the category "logCalls" (informational trace) only when debug logging
 *   is on.
 * - fmi3DoStep integrates the model's state with classic RK4 over
 *   n sub-steps (the model's sub-step parameter), inputs held.  A step that
 *   reaches an inadmissible or non-finite state returns fmi3Error and leaves
 *   the state and time at the last good communication point.
 * - Variable types: MODEL_REAL is Float64, MODEL_INTEGER is Int32.  Every
 *   other type's getter and setter, Model Exchange, Scheduled Execution,
 *   event mode, clocks, configuration mode and derivatives are refused with
 *   a logged message (fmpy and the standard want every function exported).
 * - FMU states: the in-memory FMU state is one contiguous block that is
 *   also its serialized form (header + doubles, native byte order).
 *
 * fmu_config.h is written by build.py and defines FMU_GUID (the
 * instantiation token).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_config.h"
#include "model.h"

#ifndef FMU_GUID
#error "FMU_GUID must be defined by fmu_config.h"
#endif

/* Phases of the Co-Simulation state machine, as bit flags. */
enum {
    PH_INSTANTIATED = 1 << 0,
    PH_INIT = 1 << 1,
    PH_STEP = 1 << 2,
    PH_TERMINATED = 1 << 3,
    PH_ERROR = 1 << 4
};

#define PH_ANY (PH_INSTANTIATED | PH_INIT | PH_STEP | PH_TERMINATED | PH_ERROR)
#define PH_GET (PH_INIT | PH_STEP | PH_TERMINATED | PH_ERROR)
#define PH_SET (PH_INSTANTIATED | PH_INIT | PH_STEP)
#define PH_FMUSTATE PH_ANY

/* Log categories (the same list is declared in modelDescription.xml). */
#define N_CATEGORIES 3
static const char *const CATEGORIES[N_CATEGORIES] = {"logStatusError", "logStatusWarning",
                                                     "logCalls"};
#define CAT_ERROR 0
#define CAT_WARNING 1
#define CAT_CALLS 2

#define MSG_LEN 512

typedef struct {
    char *instance_name;
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment env;
    int logging_on;
    int category_on[N_CATEGORIES];

    int phase;
    double time;
    double start_time;
    double stop_time;
    int stop_time_defined;

    double *values;  /* one per variable, indexed by value reference */
    double *x;       /* state at the current communication point */
    double *work;    /* 6 * n_states scratch: trial state, stage state, k1..k4 */
} Instance;

/* ---------------------------------------------------------------- FMU state */

#define STATE_MAGIC 0x33534d46u /* "FMS3" */

typedef struct {
    unsigned int magic;
    unsigned int guid_hash;
    unsigned int n_variables;
    unsigned int n_states;
    int phase;
    int stop_time_defined;
    double time;
    double start_time;
    double stop_time;
    /* followed by values[n_variables], x[n_states] */
} StateHeader;

static size_t state_size(void)
{
    return sizeof(StateHeader) +
           sizeof(double) * (size_t)(MODEL_INFO.n_variables + MODEL_INFO.n_states);
}

static unsigned int guid_hash(void)
{
    /* FNV-1a over the instantiation token */
    const unsigned char *p = (const unsigned char *)FMU_GUID;
    unsigned int h = 2166136261u;
    while (*p) {
        h ^= *p++;
        h *= 16777619u;
    }
    return h;
}

/* ------------------------------------------------------------------ logging */

static void vlog_message(const Instance *inst, fmi3Status status, int category, const char *fmt,
                         va_list ap)
{
    char raw[MSG_LEN];
    if (!inst || !inst->logger) return;
    if (category == CAT_CALLS && !(inst->logging_on && inst->category_on[CAT_CALLS])) return;
    /* FMI 3.0 messages are plain text (no format string for the master) */
    vsnprintf(raw, sizeof raw, fmt, ap);
    inst->logger(inst->env, status, CATEGORIES[category], raw);
}

static void log_error(const Instance *inst, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog_message(inst, fmi3Error, CAT_ERROR, fmt, ap);
    va_end(ap);
}

static void log_call(const Instance *inst, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog_message(inst, fmi3OK, CAT_CALLS, fmt, ap);
    va_end(ap);
}

static const char *phase_name(int phase)
{
    switch (phase) {
    case PH_INSTANTIATED: return "Instantiated";
    case PH_INIT: return "InitializationMode";
    case PH_STEP: return "StepMode";
    case PH_TERMINATED: return "Terminated";
    case PH_ERROR: return "Error";
    default: return "unknown";
    }
}

/* Check the phase; log and return 0 when the call is not allowed now. */
static int allowed(const Instance *inst, const char *function, int phases)
{
    if (!inst) return 0;
    if (!(inst->phase & phases)) {
        log_error(inst, "%s: not allowed in phase %s", function, phase_name(inst->phase));
        return 0;
    }
    return 1;
}

#define BEGIN(function, phases)                                                              \
    Instance *inst = (Instance *)instance;                                                   \
    if (!allowed(inst, function, phases)) return fmi3Error

/* ------------------------------------------------------------------- model */

static void set_start_values(Instance *inst)
{
    int i;
    for (i = 0; i < MODEL_INFO.n_variables; i++) inst->values[i] = MODEL_INFO.variables[i].start;
    model_initial_state(inst->values, inst->x);
    model_outputs(inst->x, inst->values);
    inst->time = 0.0;
    inst->start_time = 0.0;
    inst->stop_time = 0.0;
    inst->stop_time_defined = 0;
}

/* RK4 sub-steps per communication step, or 0 when the value is outside
 * 1..max_substeps (a state restored with fmi3SetFMUState is not re-checked). */
static int n_substeps(const Instance *inst)
{
    double v;
    if (MODEL_INFO.vr_substeps < 0) return 1;
    v = inst->values[MODEL_INFO.vr_substeps];
    return (v >= 1.0 && v <= (double)MODEL_INFO.max_substeps) ? (int)v : 0;
}

static int state_finite(const double *x)
{
    int i;
    for (i = 0; i < MODEL_INFO.n_states; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* Check a state the integrator evaluated: finite and admissible. */
static int check_state(const Instance *inst, const double *x, char *msg, size_t len)
{
    if (!state_finite(x)) {
        snprintf(msg, len, "the state became non-finite");
        return 1;
    }
    return model_check_state(inst->values, x, msg, len);
}

/* One classic RK4 step of size h on x (in place); inputs held.  The same
 * arithmetic as fmi2_glue.c, so that both builds give the same bits. */
static int rk4_step(Instance *inst, double *x, double h, char *msg, size_t len)
{
    const int n = MODEL_INFO.n_states;
    double *xs = inst->work + n, *k1 = xs + n, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n;
    int i;
    model_derivatives(inst->values, x, k1);
    for (i = 0; i < n; i++) xs[i] = x[i] + 0.5 * h * k1[i];
    if (check_state(inst, xs, msg, len)) return 1;
    model_derivatives(inst->values, xs, k2);
    for (i = 0; i < n; i++) xs[i] = x[i] + 0.5 * h * k2[i];
    if (check_state(inst, xs, msg, len)) return 1;
    model_derivatives(inst->values, xs, k3);
    for (i = 0; i < n; i++) xs[i] = x[i] + h * k3[i];
    if (check_state(inst, xs, msg, len)) return 1;
    model_derivatives(inst->values, xs, k4);
    for (i = 0; i < n; i++) x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    return check_state(inst, x, msg, len);
}

/* ------------------------------------------------------- inquiry, logging */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    size_t i;
    int k;
    BEGIN("fmi3SetDebugLogging", PH_ANY);
    if (nCategories > 0 && !categories) {
        log_error(inst, "fmi3SetDebugLogging: categories is NULL");
        return fmi3Error;
    }
    for (i = 0; i < nCategories; i++) {
        int found = 0;
        for (k = 0; k < N_CATEGORIES; k++)
            if (categories[i] && strcmp(categories[i], CATEGORIES[k]) == 0) found = 1;
        if (!found) {
            log_error(inst, "fmi3SetDebugLogging: unknown log category '%s'",
                      categories[i] ? categories[i] : "(null)");
            return fmi3Error;
        }
    }
    inst->logging_on = loggingOn ? 1 : 0;
    for (k = 0; k < N_CATEGORIES; k++) {
        if (nCategories == 0) {
            inst->category_on[k] = inst->logging_on;
        } else {
            for (i = 0; i < nCategories; i++)
                if (strcmp(categories[i], CATEGORIES[k]) == 0) inst->category_on[k] = inst->logging_on;
        }
    }
    return fmi3OK;
}

/* ----------------------------------------------------------- life cycle */

static void free_instance(Instance *inst)
{
    free(inst->instance_name);
    free(inst->values);
    free(inst->x);
    free(inst->work);
    free(inst);
}

/* Log through the master's callback before an instance exists. */
static void log_without_instance(fmi3InstanceEnvironment env, fmi3LogMessageCallback logger,
                                 const char *fmt, ...)
{
    Instance tmp;
    va_list ap;
    memset(&tmp, 0, sizeof tmp);
    tmp.logger = logger;
    tmp.env = env;
    va_start(ap, fmt);
    vlog_message(&tmp, fmi3Error, CAT_ERROR, fmt, ap);
    va_end(ap);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Instance *inst;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate; /* no intermediate updates */
    if (!instanceName || !*instanceName) {
        log_without_instance(instanceEnvironment, logMessage,
                             "fmi3InstantiateCoSimulation: instanceName must be a non-empty string");
        return NULL;
    }
    if (eventModeUsed) {
        log_without_instance(instanceEnvironment, logMessage,
                             "fmi3InstantiateCoSimulation: %s has no event mode (hasEventMode = "
                             "false): eventModeUsed must be false",
                             MODEL_INFO.model_name);
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        log_without_instance(instanceEnvironment, logMessage,
                             "fmi3InstantiateCoSimulation: %s provides no intermediate variables",
                             MODEL_INFO.model_name);
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, FMU_GUID) != 0) {
        log_without_instance(instanceEnvironment, logMessage,
                             "fmi3InstantiateCoSimulation: instantiationToken %s does not match "
                             "the FMU's %s",
                             instantiationToken ? instantiationToken : "(null)", FMU_GUID);
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) {
        log_without_instance(instanceEnvironment, logMessage,
                             "fmi3InstantiateCoSimulation: out of memory");
        return NULL;
    }
    inst->logger = logMessage;
    inst->env = instanceEnvironment;
    inst->instance_name = (char *)calloc(strlen(instanceName) + 1, 1);
    inst->values = (double *)calloc((size_t)MODEL_INFO.n_variables, sizeof(double));
    inst->x = (double *)calloc((size_t)MODEL_INFO.n_states, sizeof(double));
    inst->work = (double *)calloc(6 * (size_t)MODEL_INFO.n_states, sizeof(double));
    if (!inst->instance_name || !inst->values || !inst->x || !inst->work) {
        log_without_instance(instanceEnvironment, logMessage,
                             "fmi3InstantiateCoSimulation: out of memory");
        free_instance(inst);
        return NULL;
    }
    strcpy(inst->instance_name, instanceName);
    inst->logging_on = loggingOn ? 1 : 0;
    inst->category_on[CAT_ERROR] = inst->category_on[CAT_WARNING] = 1;
    inst->category_on[CAT_CALLS] = inst->logging_on;
    set_start_values(inst);
    inst->phase = PH_INSTANTIATED;
    log_call(inst, "fmi3InstantiateCoSimulation: %s instantiated", MODEL_INFO.model_name);
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    log_without_instance(instanceEnvironment, logMessage,
                         "fmi3InstantiateModelExchange: %s implements Co-Simulation only",
                         MODEL_INFO.model_name);
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    log_without_instance(instanceEnvironment, logMessage,
                         "fmi3InstantiateScheduledExecution: %s implements Co-Simulation only",
                         MODEL_INFO.model_name);
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (instance) free_instance((Instance *)instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    BEGIN("fmi3EnterInitializationMode", PH_INSTANTIATED);
    (void)toleranceDefined;
    (void)tolerance;
    if (!isfinite(startTime)) {
        log_error(inst, "fmi3EnterInitializationMode: startTime = %g is not finite", startTime);
        return fmi3Error;
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        log_error(inst, "fmi3EnterInitializationMode: stopTime = %g is before startTime = %g",
                  stopTime, startTime);
        return fmi3Error;
    }
    inst->start_time = startTime;
    inst->time = startTime;
    inst->stop_time_defined = stopTimeDefined ? 1 : 0;
    inst->stop_time = stopTimeDefined ? stopTime : 0.0;
    inst->phase = PH_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    char msg[MSG_LEN];
    int i;
    BEGIN("fmi3ExitInitializationMode", PH_INIT);
    for (i = 0; i < MODEL_INFO.n_variables; i++) {
        const ModelVariable *var = &MODEL_INFO.variables[i];
        if (var->causality != MODEL_OUTPUT && !isfinite(inst->values[i])) {
            log_error(inst, "fmi3ExitInitializationMode: %s %s = %g is not finite",
                      var->causality == MODEL_INPUT ? "input" : "parameter", var->name,
                      inst->values[i]);
            inst->phase = PH_ERROR;
            return fmi3Error;
        }
    }
    if (model_validate(inst->values, msg, sizeof msg)) {
        log_error(inst, "fmi3ExitInitializationMode: %s", msg);
        inst->phase = PH_ERROR;
        return fmi3Error;
    }
    model_initial_state(inst->values, inst->x);
    if (check_state(inst, inst->x, msg, sizeof msg)) {
        log_error(inst, "fmi3ExitInitializationMode: initial state rejected: %s", msg);
        inst->phase = PH_ERROR;
        return fmi3Error;
    }
    model_outputs(inst->x, inst->values);
    inst->time = inst->start_time;
    inst->phase = PH_STEP;
    log_call(inst, "fmi3ExitInitializationMode: initialised at t = %g", inst->time);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    BEGIN("fmi3Terminate", PH_STEP);
    inst->phase = PH_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    BEGIN("fmi3Reset", PH_ANY);
    set_start_values(inst);
    inst->phase = PH_INSTANTIATED;
    log_call(inst, "fmi3Reset: back to the start values");
    return fmi3OK;
}

/* ------------------------------------------------------------ get and set */

/* In initialisation mode the outputs follow the parameters set so far. */
static void refresh_initial_outputs(Instance *inst)
{
    if (inst->phase == PH_INIT) {
        model_initial_state(inst->values, inst->x);
        model_outputs(inst->x, inst->values);
    }
}

static const char *type_name(int type) { return type == MODEL_REAL ? "a Float64" : "an Int32"; }

/* The independent variable time (readable only) has the value reference
 * after the model's table. */
#define VR_TIME ((fmi3ValueReference)MODEL_INFO.n_variables)

static int check_vr(const Instance *inst, const char *function, fmi3ValueReference vr, int type)
{
    if (vr >= (fmi3ValueReference)MODEL_INFO.n_variables ||
        MODEL_INFO.variables[vr].type != type) {
        log_error(inst, "%s: value reference %u is not %s variable of %s", function, vr,
                  type_name(type), MODEL_INFO.model_name);
        return 0;
    }
    return 1;
}

static int check_settable(const Instance *inst, const char *function, fmi3ValueReference vr)
{
    const ModelVariable *var = &MODEL_INFO.variables[vr];
    if (var->causality == MODEL_OUTPUT) {
        log_error(inst, "%s: %s is an output and cannot be set", function, var->name);
        return 0;
    }
    if (var->causality == MODEL_PARAMETER && !(inst->phase & (PH_INSTANTIATED | PH_INIT))) {
        log_error(inst, "%s: parameter %s is fixed: it can only be set before initialisation ends",
                  function, var->name);
        return 0;
    }
    return 1;
}

/* The arrays of a get/set call: non-NULL when used, one value per
 * reference (every variable is a scalar). */
static int check_arrays(const Instance *inst, const char *function, size_t nvr, const void *vr,
                        const void *value, size_t nValues)
{
    if (nvr > 0 && (!vr || !value)) {
        log_error(inst, "%s: NULL array argument", function);
        return 0;
    }
    if (nValues != nvr) {
        log_error(inst, "%s: nValues = %lu but %lu value references (all variables are scalars)",
                  function, (unsigned long)nValues, (unsigned long)nvr);
        return 0;
    }
    return 1;
}

/* Check a whole get (settable = 0) or set (settable = 1) call. */
static int check_access(Instance *inst, const char *function, const fmi3ValueReference vr[],
                        size_t nvr, const void *value, size_t nValues, int type, int settable)
{
    size_t i;
    if (!check_arrays(inst, function, nvr, vr, value, nValues)) return 0;
    for (i = 0; i < nvr; i++) {
        if (type == MODEL_REAL && vr[i] == VR_TIME) {
            if (!settable) continue;
            log_error(inst, "%s: time is the independent variable and cannot be set", function);
            return 0;
        }
        if (!check_vr(inst, function, vr[i], type) ||
            (settable && !check_settable(inst, function, vr[i])))
            return 0;
    }
    return 1;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    size_t i;
    BEGIN("fmi3GetFloat64", PH_GET);
    if (!check_access(inst, "fmi3GetFloat64", valueReferences, nValueReferences, values, nValues,
                      MODEL_REAL, 0))
        return fmi3Error;
    refresh_initial_outputs(inst);
    for (i = 0; i < nValueReferences; i++)
        values[i] = valueReferences[i] == VR_TIME ? inst->time : inst->values[valueReferences[i]];
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    size_t i;
    BEGIN("fmi3GetInt32", PH_GET);
    if (!check_access(inst, "fmi3GetInt32", valueReferences, nValueReferences, values, nValues,
                      MODEL_INTEGER, 0))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) values[i] = (fmi3Int32)inst->values[valueReferences[i]];
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    size_t i;
    BEGIN("fmi3SetFloat64", PH_SET);
    if (!check_access(inst, "fmi3SetFloat64", valueReferences, nValueReferences, values, nValues,
                      MODEL_REAL, 1))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) inst->values[valueReferences[i]] = values[i];
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    size_t i;
    BEGIN("fmi3SetInt32", PH_SET);
    if (!check_access(inst, "fmi3SetInt32", valueReferences, nValueReferences, values, nValues,
                      MODEL_INTEGER, 1))
        return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        if ((int)valueReferences[i] == MODEL_INFO.vr_substeps &&
            (values[i] < 1 || values[i] > MODEL_INFO.max_substeps)) {
            log_error(inst, "fmi3SetInt32: %s = %d is outside 1..%d (the declared min and max)",
                      MODEL_INFO.variables[valueReferences[i]].name, (int)values[i],
                      MODEL_INFO.max_substeps);
            return fmi3Error;
        }
    }
    for (i = 0; i < nValueReferences; i++) inst->values[valueReferences[i]] = (double)values[i];
    return fmi3OK;
}

/* The types the model has no variables of: a call with references is an
 * error, an empty call is fine. */
static fmi3Status no_variables_of(fmi3Instance instance, const char *function, int phases,
                                  size_t nValueReferences, const char *type)
{
    BEGIN(function, phases);
    if (nValueReferences > 0) {
        log_error(inst, "%s: %s has no %s variables", function, MODEL_INFO.model_name, type);
        return fmi3Error;
    }
    return fmi3OK;
}

#define NO_GET(TYPE, CTYPE)                                                                  \
    fmi3Status fmi3Get##TYPE(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             CTYPE values[], size_t nValues)                                 \
    {                                                                                        \
        (void)vr;                                                                            \
        (void)values;                                                                        \
        (void)nValues;                                                                       \
        return no_variables_of(instance, "fmi3Get" #TYPE, PH_GET, nvr, #TYPE);               \
    }
#define NO_SET(TYPE, CTYPE)                                                                  \
    fmi3Status fmi3Set##TYPE(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             const CTYPE values[], size_t nValues)                           \
    {                                                                                        \
        (void)vr;                                                                            \
        (void)values;                                                                        \
        (void)nValues;                                                                       \
        return no_variables_of(instance, "fmi3Set" #TYPE, PH_SET, nvr, #TYPE);               \
    }
#define NO_TYPE(TYPE, CTYPE) NO_GET(TYPE, CTYPE) NO_SET(TYPE, CTYPE)

NO_TYPE(Float32, fmi3Float32)
NO_TYPE(Int8, fmi3Int8)
NO_TYPE(UInt8, fmi3UInt8)
NO_TYPE(Int16, fmi3Int16)
NO_TYPE(UInt16, fmi3UInt16)
NO_TYPE(UInt32, fmi3UInt32)
NO_TYPE(Int64, fmi3Int64)
NO_TYPE(UInt64, fmi3UInt64)
NO_TYPE(Boolean, fmi3Boolean)
NO_TYPE(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables_of(instance, "fmi3GetBinary", PH_GET, nValueReferences, "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables_of(instance, "fmi3SetBinary", PH_SET, nValueReferences, "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
    return no_variables_of(instance, "fmi3GetClock", PH_GET, nValueReferences, "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
    return no_variables_of(instance, "fmi3SetClock", PH_SET, nValueReferences, "Clock");
}

/* ------------------------------------------------------ dependencies */

/* Outputs are functions of the state only (modelDescription.xml declares
 * dependencies=""): no dependency on any input. */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    BEGIN("fmi3GetNumberOfVariableDependencies", PH_GET);
    if (valueReference >= (fmi3ValueReference)MODEL_INFO.n_variables ||
        MODEL_INFO.variables[valueReference].causality != MODEL_OUTPUT || !nDependencies) {
        log_error(inst, "fmi3GetNumberOfVariableDependencies: value reference %u is not an output "
                  "of %s (or nDependencies is NULL)", valueReference, MODEL_INFO.model_name);
        return fmi3Error;
    }
    *nDependencies = 0;
    return fmi3OK;
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    BEGIN("fmi3GetVariableDependencies", PH_GET);
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    if (dependent >= (fmi3ValueReference)MODEL_INFO.n_variables ||
        MODEL_INFO.variables[dependent].causality != MODEL_OUTPUT || nDependencies != 0) {
        log_error(inst, "fmi3GetVariableDependencies: value reference %u is not an output of %s "
                  "or nDependencies = %lu is not 0", dependent, MODEL_INFO.model_name,
                  (unsigned long)nDependencies);
        return fmi3Error;
    }
    return fmi3OK;
}

/* ------------------------------------------------------------- FMU state */

static void state_store(const Instance *inst, StateHeader *s)
{
    double *data = (double *)(s + 1);
    s->magic = STATE_MAGIC;
    s->guid_hash = guid_hash();
    s->n_variables = (unsigned int)MODEL_INFO.n_variables;
    s->n_states = (unsigned int)MODEL_INFO.n_states;
    s->phase = inst->phase;
    s->stop_time_defined = inst->stop_time_defined;
    s->time = inst->time;
    s->start_time = inst->start_time;
    s->stop_time = inst->stop_time;
    memcpy(data, inst->values, sizeof(double) * (size_t)MODEL_INFO.n_variables);
    memcpy(data + MODEL_INFO.n_variables, inst->x, sizeof(double) * (size_t)MODEL_INFO.n_states);
}

/* Check a state block; return 0 and log when it is not a state of this FMU. */
static int state_valid(const Instance *inst, const char *function, const StateHeader *s)
{
    if (!s) {
        log_error(inst, "%s: FMU state is NULL", function);
        return 0;
    }
    if (s->magic != STATE_MAGIC || s->guid_hash != guid_hash() ||
        s->n_variables != (unsigned int)MODEL_INFO.n_variables ||
        s->n_states != (unsigned int)MODEL_INFO.n_states || !(s->phase & PH_FMUSTATE) ||
        (s->phase & (s->phase - 1)) != 0) {
        log_error(inst, "%s: not an FMU state of this %s FMU (wrong magic, token or sizes)",
                  function, MODEL_INFO.model_name);
        return 0;
    }
    return 1;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    StateHeader *s;
    BEGIN("fmi3GetFMUState", PH_FMUSTATE);
    if (!FMUState) {
        log_error(inst, "fmi3GetFMUState: FMUState pointer is NULL");
        return fmi3Error;
    }
    s = (StateHeader *)*FMUState;
    if (s && !state_valid(inst, "fmi3GetFMUState", s)) return fmi3Error;
    if (!s) {
        s = (StateHeader *)calloc(1, state_size());
        if (!s) {
            log_error(inst, "fmi3GetFMUState: out of memory");
            return fmi3Error;
        }
    }
    state_store(inst, s);
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    const StateHeader *s = (const StateHeader *)FMUState;
    const double *data;
    BEGIN("fmi3SetFMUState", PH_FMUSTATE);
    if (!state_valid(inst, "fmi3SetFMUState", s)) return fmi3Error;
    data = (const double *)(s + 1);
    inst->phase = s->phase;
    inst->stop_time_defined = s->stop_time_defined;
    inst->time = s->time;
    inst->start_time = s->start_time;
    inst->stop_time = s->stop_time;
    memcpy(inst->values, data, sizeof(double) * (size_t)MODEL_INFO.n_variables);
    memcpy(inst->x, data + MODEL_INFO.n_variables, sizeof(double) * (size_t)MODEL_INFO.n_states);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    BEGIN("fmi3FreeFMUState", PH_FMUSTATE);
    if (!FMUState) {
        log_error(inst, "fmi3FreeFMUState: FMUState pointer is NULL");
        return fmi3Error;
    }
    if (*FMUState) {
        if (!state_valid(inst, "fmi3FreeFMUState", (const StateHeader *)*FMUState))
            return fmi3Error;
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    BEGIN("fmi3SerializedFMUStateSize", PH_FMUSTATE);
    if (!state_valid(inst, "fmi3SerializedFMUStateSize", (const StateHeader *)FMUState))
        return fmi3Error;
    if (!size) {
        log_error(inst, "fmi3SerializedFMUStateSize: size pointer is NULL");
        return fmi3Error;
    }
    *size = state_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    BEGIN("fmi3SerializeFMUState", PH_FMUSTATE);
    if (!state_valid(inst, "fmi3SerializeFMUState", (const StateHeader *)FMUState))
        return fmi3Error;
    if (!serializedState || size < state_size()) {
        log_error(inst, "fmi3SerializeFMUState: buffer of %lu bytes is too small (%lu needed)",
                  (unsigned long)size, (unsigned long)state_size());
        return fmi3Error;
    }
    memcpy(serializedState, FMUState, state_size());
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState)
{
    StateHeader header;
    void *s;
    BEGIN("fmi3DeserializeFMUState", PH_FMUSTATE);
    if (!serializedState || !FMUState) {
        log_error(inst, "fmi3DeserializeFMUState: NULL argument");
        return fmi3Error;
    }
    if (size != state_size()) {
        log_error(inst,
                  "fmi3DeserializeFMUState: serialized state has %lu bytes, a state of %s has %lu",
                  (unsigned long)size, MODEL_INFO.model_name, (unsigned long)state_size());
        return fmi3Error;
    }
    memcpy(&header, serializedState, sizeof header);
    if (!state_valid(inst, "fmi3DeserializeFMUState", &header)) return fmi3Error;
    s = *FMUState;
    if (s && !state_valid(inst, "fmi3DeserializeFMUState", (const StateHeader *)s))
        return fmi3Error;
    if (!s) {
        s = calloc(1, state_size());
        if (!s) {
            log_error(inst, "fmi3DeserializeFMUState: out of memory");
            return fmi3Error;
        }
    }
    memcpy(s, serializedState, state_size());
    *FMUState = s;
    return fmi3OK;
}

/* ------------------------------------------------- not provided (logged) */

static fmi3Status not_provided(fmi3Instance instance, const char *function, const char *why)
{
    BEGIN(function, PH_ANY);
    log_error(inst, "%s: not provided by this FMU%s", function, why);
    return fmi3Error;
}

#define NOT_PROVIDED(NAME, WHY, PARAMS)                                                      \
    fmi3Status NAME PARAMS                                                                   \
    {                                                                                        \
        return not_provided(instance, #NAME, WHY);                                           \
    }

/* -Wunused-parameter would flag the ignored arguments of these. */
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif

#define NO_EVENTS " (Co-Simulation without event mode)"
#define NO_CLOCKS " (no clocks)"
#define NO_ME " (Co-Simulation only)"

NOT_PROVIDED(fmi3GetDirectionalDerivative, "",
             (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
              const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
              size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity))
NOT_PROVIDED(fmi3GetAdjointDerivative, "",
             (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
              const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
              size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity))
NOT_PROVIDED(fmi3GetOutputDerivatives, " (inputs are held constant over a step)",
             (fmi3Instance instance, const fmi3ValueReference valueReferences[],
              size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
              size_t nValues))
NOT_PROVIDED(fmi3EnterConfigurationMode, " (no structural parameters)", (fmi3Instance instance))
NOT_PROVIDED(fmi3ExitConfigurationMode, " (no structural parameters)", (fmi3Instance instance))
NOT_PROVIDED(fmi3EnterEventMode, NO_EVENTS, (fmi3Instance instance))
NOT_PROVIDED(fmi3EnterStepMode, NO_EVENTS, (fmi3Instance instance))
NOT_PROVIDED(fmi3EvaluateDiscreteStates, NO_EVENTS, (fmi3Instance instance))
NOT_PROVIDED(fmi3UpdateDiscreteStates, NO_EVENTS,
             (fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
              fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
              fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
              fmi3Float64 *nextEventTime))
NOT_PROVIDED(fmi3GetIntervalDecimal, NO_CLOCKS,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[],
              size_t nValueReferences, fmi3Float64 intervals[],
              fmi3IntervalQualifier qualifiers[]))
NOT_PROVIDED(fmi3GetIntervalFraction, NO_CLOCKS,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[],
              size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
              fmi3IntervalQualifier qualifiers[]))
NOT_PROVIDED(fmi3GetShiftDecimal, NO_CLOCKS,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[],
              size_t nValueReferences, fmi3Float64 shifts[]))
NOT_PROVIDED(fmi3GetShiftFraction, NO_CLOCKS,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[],
              size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]))
NOT_PROVIDED(fmi3SetIntervalDecimal, NO_CLOCKS,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[],
              size_t nValueReferences, const fmi3Float64 intervals[]))
NOT_PROVIDED(fmi3SetIntervalFraction, NO_CLOCKS,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[],
              size_t nValueReferences, const fmi3UInt64 counters[],
              const fmi3UInt64 resolutions[]))
NOT_PROVIDED(fmi3SetShiftDecimal, NO_CLOCKS,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[],
              size_t nValueReferences, const fmi3Float64 shifts[]))
NOT_PROVIDED(fmi3SetShiftFraction, NO_CLOCKS,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[],
              size_t nValueReferences, const fmi3UInt64 counters[],
              const fmi3UInt64 resolutions[]))
NOT_PROVIDED(fmi3ActivateModelPartition, NO_CLOCKS,
             (fmi3Instance instance, fmi3ValueReference clockReference,
              fmi3Float64 activationTime))
NOT_PROVIDED(fmi3EnterContinuousTimeMode, NO_ME, (fmi3Instance instance))
NOT_PROVIDED(fmi3CompletedIntegratorStep, NO_ME,
             (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
              fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation))
NOT_PROVIDED(fmi3SetTime, NO_ME, (fmi3Instance instance, fmi3Float64 time))
NOT_PROVIDED(fmi3SetContinuousStates, NO_ME,
             (fmi3Instance instance, const fmi3Float64 continuousStates[],
              size_t nContinuousStates))
NOT_PROVIDED(fmi3GetContinuousStateDerivatives, NO_ME,
             (fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates))
NOT_PROVIDED(fmi3GetEventIndicators, NO_ME,
             (fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators))
NOT_PROVIDED(fmi3GetContinuousStates, NO_ME,
             (fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates))
NOT_PROVIDED(fmi3GetNominalsOfContinuousStates, NO_ME,
             (fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates))
NOT_PROVIDED(fmi3GetNumberOfEventIndicators, NO_ME,
             (fmi3Instance instance, size_t *nEventIndicators))
NOT_PROVIDED(fmi3GetNumberOfContinuousStates, NO_ME,
             (fmi3Instance instance, size_t *nContinuousStates))

#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

/* ------------------------------------------------------ co-simulation */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    char msg[MSG_LEN];
    double *xw;
    double t_end, h, tol;
    int i, k, n;
    BEGIN("fmi3DoStep", PH_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        log_error(inst, "fmi3DoStep: NULL output argument");
        return fmi3Error;
    }
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = inst->time;
    if (!isfinite(communicationStepSize) || !(communicationStepSize > 0.0)) {
        log_error(inst, "fmi3DoStep: communicationStepSize = %g must be positive and finite",
                  communicationStepSize);
        return fmi3Error;
    }
    tol = 1e-9 * (fabs(inst->time) > 1.0 ? fabs(inst->time) : 1.0);
    if (!isfinite(currentCommunicationPoint) ||
        fabs(currentCommunicationPoint - inst->time) > tol) {
        log_error(inst,
                  "fmi3DoStep: currentCommunicationPoint = %.17g does not match the FMU time "
                  "%.17g",
                  currentCommunicationPoint, inst->time);
        return fmi3Error;
    }
    t_end = currentCommunicationPoint + communicationStepSize;
    if (inst->stop_time_defined && t_end > inst->stop_time + tol) {
        log_error(inst, "fmi3DoStep: step to t = %.10g goes beyond the stop time %.10g", t_end,
                  inst->stop_time);
        return fmi3Error;
    }
    for (i = 0; i < MODEL_INFO.n_variables; i++) {
        const ModelVariable *var = &MODEL_INFO.variables[i];
        if (var->causality == MODEL_INPUT && !isfinite(inst->values[i])) {
            log_error(inst, "fmi3DoStep: input %s = %g is not finite at t = %.10g", var->name,
                      inst->values[i], inst->time);
            return fmi3Error;
        }
    }
    n = n_substeps(inst);
    if (n == 0) {
        log_error(inst, "fmi3DoStep: n_substeps is outside 1..%d", MODEL_INFO.max_substeps);
        return fmi3Error;
    }
    h = communicationStepSize / n;
    xw = inst->work;
    memcpy(xw, inst->x, sizeof(double) * (size_t)MODEL_INFO.n_states);
    for (k = 0; k < n; k++) {
        if (rk4_step(inst, xw, h, msg, sizeof msg)) {
            log_error(inst,
                      "fmi3DoStep: step from t = %.10g to t = %.10g failed in RK4 sub-step %d "
                      "of %d: %s; the state stays at t = %.10g",
                      currentCommunicationPoint, t_end, k + 1, n, msg, inst->time);
            inst->phase = PH_ERROR;
            return fmi3Error;
        }
    }
    memcpy(inst->x, xw, sizeof(double) * (size_t)MODEL_INFO.n_states);
    model_outputs(inst->x, inst->values);
    inst->time = t_end;
    *lastSuccessfulTime = t_end;
    return fmi3OK;
}

/* -------------------------------------------------- model table export */

/* Not part of FMI: lets build.py write modelDescription.xml from the same
 * variable table the FMU uses. */
FMI3_Export const ModelInfo *fmuModelInfo(void);
const ModelInfo *fmuModelInfo(void) { return &MODEL_INFO; }
