/*
 * fmi2_glue.c -- generic FMI 2.0 Co-Simulation implementation around one
 * model file that implements model.h.  Nothing here knows the quadrotor.
 *
 * - Instances are independent: all mutable data lives in the instance, and
 *   memory comes from the master's allocateMemory/freeMemory callbacks.
 * - Every API call checks the instance's phase (FMI 2.0 Co-Simulation state
 *   machine); a call in the wrong phase logs a message and returns
 *   fmi2Error, leaving the instance as it was.
 * - Errors and warnings are always reported through the logger callback;
 *   the category "logCalls" (informational trace) only when debug logging
 *   is on.
 * - fmi2DoStep integrates the model's state with classic RK4 over
 *   n sub-steps (the model's sub-step parameter), inputs held.  A step that
 *   reaches an inadmissible or non-finite state returns fmi2Error and leaves
 *   the state and time at the last good communication point.
 * - FMU states: the in-memory FMU state is one contiguous block that is
 *   also its serialized form (header + doubles, native byte order).
 *
 * fmu_config.h is written by build.py and defines FMU_GUID.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_config.h"
#include "model.h"

#ifndef FMU_GUID
#error "FMU_GUID must be defined by fmu_config.h"
#endif

/* Phases of the Co-Simulation state machine, as bit flags. */
enum {
    PH_INSTANTIATED = 1 << 0,
    PH_INIT = 1 << 1,
    PH_STEP_COMPLETE = 1 << 2,
    PH_TERMINATED = 1 << 3,
    PH_ERROR = 1 << 4
};

#define PH_ANY (PH_INSTANTIATED | PH_INIT | PH_STEP_COMPLETE | PH_TERMINATED | PH_ERROR)
#define PH_GET (PH_INIT | PH_STEP_COMPLETE | PH_TERMINATED | PH_ERROR)
#define PH_SET (PH_INSTANTIATED | PH_INIT | PH_STEP_COMPLETE)
#define PH_FMUSTATE (PH_INSTANTIATED | PH_INIT | PH_STEP_COMPLETE | PH_TERMINATED | PH_ERROR)
#define PH_STATUS (PH_STEP_COMPLETE | PH_TERMINATED | PH_ERROR)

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
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocate;
    fmi2CallbackFreeMemory free_memory;
    fmi2ComponentEnvironment env;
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

#define STATE_MAGIC 0x31534d46u /* "FMS1" */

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
    /* FNV-1a over the GUID string */
    const unsigned char *p = (const unsigned char *)FMU_GUID;
    unsigned int h = 2166136261u;
    while (*p) {
        h ^= *p++;
        h *= 16777619u;
    }
    return h;
}

/* ------------------------------------------------------------------ logging */

static void vlog_message(const Instance *inst, fmi2Status status, int category, const char *fmt,
                         va_list ap)
{
    char raw[MSG_LEN];
    char escaped[2 * MSG_LEN];
    size_t i, j;
    if (!inst || !inst->logger) return;
    if (category == CAT_CALLS && !(inst->logging_on && inst->category_on[CAT_CALLS])) return;
    vsnprintf(raw, sizeof raw, fmt, ap);
    /* the message is a format string for the master: escape '%' */
    for (i = 0, j = 0; raw[i] && j + 2 < sizeof escaped; i++) {
        if (raw[i] == '%') escaped[j++] = '%';
        escaped[j++] = raw[i];
    }
    escaped[j] = '\0';
    inst->logger(inst->env, inst->instance_name, status, CATEGORIES[category], escaped);
}

static void log_error(const Instance *inst, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog_message(inst, fmi2Error, CAT_ERROR, fmt, ap);
    va_end(ap);
}

static void log_call(const Instance *inst, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog_message(inst, fmi2OK, CAT_CALLS, fmt, ap);
    va_end(ap);
}

static const char *phase_name(int phase)
{
    switch (phase) {
    case PH_INSTANTIATED: return "Instantiated";
    case PH_INIT: return "InitializationMode";
    case PH_STEP_COMPLETE: return "StepComplete";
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
    Instance *inst = (Instance *)c;                                                          \
    if (!allowed(inst, function, phases)) return fmi2Error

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
 * 1..max_substeps (a state restored with fmi2SetFMUstate is not re-checked). */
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

/* One classic RK4 step of size h on x (in place); inputs held. */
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

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    size_t i;
    int k;
    BEGIN("fmi2SetDebugLogging", PH_ANY);
    if (nCategories > 0 && !categories) {
        log_error(inst, "fmi2SetDebugLogging: categories is NULL");
        return fmi2Error;
    }
    for (i = 0; i < nCategories; i++) {
        int found = 0;
        for (k = 0; k < N_CATEGORIES; k++)
            if (categories[i] && strcmp(categories[i], CATEGORIES[k]) == 0) found = 1;
        if (!found) {
            log_error(inst, "fmi2SetDebugLogging: unknown log category '%s'",
                      categories[i] ? categories[i] : "(null)");
            return fmi2Error;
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
    return fmi2OK;
}

/* ----------------------------------------------------------- life cycle */

static void free_instance(Instance *inst)
{
    fmi2CallbackFreeMemory free_memory = inst->free_memory;
    if (inst->instance_name) free_memory(inst->instance_name);
    if (inst->values) free_memory(inst->values);
    if (inst->x) free_memory(inst->x);
    if (inst->work) free_memory(inst->work);
    free_memory(inst);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Instance *inst;
    Instance tmp;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              CATEGORIES[CAT_ERROR],
                              "fmi2Instantiate: allocateMemory and freeMemory callbacks are required");
        return NULL;
    }
    /* a temporary instance only to log through the master's logger */
    memset(&tmp, 0, sizeof tmp);
    tmp.logger = functions->logger;
    tmp.env = functions->componentEnvironment;
    tmp.instance_name = (char *)(instanceName ? instanceName : "");
    if (!instanceName || !*instanceName) {
        log_error(&tmp, "fmi2Instantiate: instanceName must be a non-empty string");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        log_error(&tmp, "fmi2Instantiate: %s implements Co-Simulation only", MODEL_INFO.model_name);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, FMU_GUID) != 0) {
        log_error(&tmp, "fmi2Instantiate: GUID %s does not match the FMU's GUID %s",
                  fmuGUID ? fmuGUID : "(null)", FMU_GUID);
        return NULL;
    }
    inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!inst) {
        log_error(&tmp, "fmi2Instantiate: out of memory");
        return NULL;
    }
    memset(inst, 0, sizeof *inst);
    inst->logger = functions->logger;
    inst->allocate = functions->allocateMemory;
    inst->free_memory = functions->freeMemory;
    inst->env = functions->componentEnvironment;
    inst->instance_name = (char *)inst->allocate(strlen(instanceName) + 1, 1);
    inst->values = (double *)inst->allocate((size_t)MODEL_INFO.n_variables, sizeof(double));
    inst->x = (double *)inst->allocate((size_t)MODEL_INFO.n_states, sizeof(double));
    inst->work = (double *)inst->allocate(6 * (size_t)MODEL_INFO.n_states, sizeof(double));
    if (!inst->instance_name || !inst->values || !inst->x || !inst->work) {
        log_error(&tmp, "fmi2Instantiate: out of memory");
        free_instance(inst);
        return NULL;
    }
    strcpy(inst->instance_name, instanceName);
    inst->logging_on = loggingOn ? 1 : 0;
    inst->category_on[CAT_ERROR] = inst->category_on[CAT_WARNING] = 1;
    inst->category_on[CAT_CALLS] = inst->logging_on;
    set_start_values(inst);
    inst->phase = PH_INSTANTIATED;
    log_call(inst, "fmi2Instantiate: %s instantiated", MODEL_INFO.model_name);
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c) free_instance((Instance *)c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    BEGIN("fmi2SetupExperiment", PH_INSTANTIATED);
    (void)toleranceDefined;
    (void)tolerance;
    if (!isfinite(startTime)) {
        log_error(inst, "fmi2SetupExperiment: startTime = %g is not finite", startTime);
        return fmi2Error;
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        log_error(inst, "fmi2SetupExperiment: stopTime = %g is before startTime = %g", stopTime,
                  startTime);
        return fmi2Error;
    }
    inst->start_time = startTime;
    inst->time = startTime;
    inst->stop_time_defined = stopTimeDefined ? 1 : 0;
    inst->stop_time = stopTimeDefined ? stopTime : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    BEGIN("fmi2EnterInitializationMode", PH_INSTANTIATED);
    inst->time = inst->start_time;
    inst->phase = PH_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    char msg[MSG_LEN];
    int i;
    BEGIN("fmi2ExitInitializationMode", PH_INIT);
    for (i = 0; i < MODEL_INFO.n_variables; i++) {
        const ModelVariable *var = &MODEL_INFO.variables[i];
        if (var->causality != MODEL_OUTPUT && !isfinite(inst->values[i])) {
            log_error(inst, "fmi2ExitInitializationMode: %s %s = %g is not finite",
                      var->causality == MODEL_INPUT ? "input" : "parameter", var->name,
                      inst->values[i]);
            inst->phase = PH_ERROR;
            return fmi2Error;
        }
    }
    if (model_validate(inst->values, msg, sizeof msg)) {
        log_error(inst, "fmi2ExitInitializationMode: %s", msg);
        inst->phase = PH_ERROR;
        return fmi2Error;
    }
    model_initial_state(inst->values, inst->x);
    if (check_state(inst, inst->x, msg, sizeof msg)) {
        log_error(inst, "fmi2ExitInitializationMode: initial state rejected: %s", msg);
        inst->phase = PH_ERROR;
        return fmi2Error;
    }
    model_outputs(inst->x, inst->values);
    inst->time = inst->start_time;
    inst->phase = PH_STEP_COMPLETE;
    log_call(inst, "fmi2ExitInitializationMode: initialised at t = %g", inst->time);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    BEGIN("fmi2Terminate", PH_STEP_COMPLETE);
    inst->phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN("fmi2Reset", PH_ANY);
    set_start_values(inst);
    inst->phase = PH_INSTANTIATED;
    log_call(inst, "fmi2Reset: back to the start values");
    return fmi2OK;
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

static int check_vr(const Instance *inst, const char *function, fmi2ValueReference vr, int type)
{
    if (vr >= (fmi2ValueReference)MODEL_INFO.n_variables ||
        MODEL_INFO.variables[vr].type != type) {
        log_error(inst, "%s: value reference %u is not a%s variable of %s", function, vr,
                  type == MODEL_REAL ? " Real" : "n Integer", MODEL_INFO.model_name);
        return 0;
    }
    return 1;
}

static int check_settable(const Instance *inst, const char *function, fmi2ValueReference vr)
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

static int check_arrays(const Instance *inst, const char *function, size_t nvr,
                        const void *vr, const void *value)
{
    if (nvr > 0 && (!vr || !value)) {
        log_error(inst, "%s: NULL array argument", function);
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    size_t i;
    BEGIN("fmi2GetReal", PH_GET);
    if (!check_arrays(inst, "fmi2GetReal", nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (!check_vr(inst, "fmi2GetReal", vr[i], MODEL_REAL)) return fmi2Error;
    refresh_initial_outputs(inst);
    for (i = 0; i < nvr; i++) value[i] = inst->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    size_t i;
    BEGIN("fmi2GetInteger", PH_GET);
    if (!check_arrays(inst, "fmi2GetInteger", nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (!check_vr(inst, "fmi2GetInteger", vr[i], MODEL_INTEGER)) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = (fmi2Integer)inst->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    BEGIN("fmi2GetBoolean", PH_GET);
    (void)vr;
    (void)value;
    if (nvr > 0) {
        log_error(inst, "fmi2GetBoolean: %s has no Boolean variables", MODEL_INFO.model_name);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    BEGIN("fmi2GetString", PH_GET);
    (void)vr;
    (void)value;
    if (nvr > 0) {
        log_error(inst, "fmi2GetString: %s has no String variables", MODEL_INFO.model_name);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    size_t i;
    BEGIN("fmi2SetReal", PH_SET);
    if (!check_arrays(inst, "fmi2SetReal", nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (!check_vr(inst, "fmi2SetReal", vr[i], MODEL_REAL) ||
            !check_settable(inst, "fmi2SetReal", vr[i]))
            return fmi2Error;
    for (i = 0; i < nvr; i++) inst->values[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    size_t i;
    BEGIN("fmi2SetInteger", PH_SET);
    if (!check_arrays(inst, "fmi2SetInteger", nvr, vr, value)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (!check_vr(inst, "fmi2SetInteger", vr[i], MODEL_INTEGER) ||
            !check_settable(inst, "fmi2SetInteger", vr[i]))
            return fmi2Error;
        if ((int)vr[i] == MODEL_INFO.vr_substeps &&
            (value[i] < 1 || value[i] > MODEL_INFO.max_substeps)) {
            log_error(inst, "fmi2SetInteger: %s = %d is outside 1..%d (the declared min and max)",
                      MODEL_INFO.variables[vr[i]].name, (int)value[i], MODEL_INFO.max_substeps);
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; i++) inst->values[vr[i]] = (double)value[i];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    BEGIN("fmi2SetBoolean", PH_SET);
    (void)vr;
    (void)value;
    if (nvr > 0) {
        log_error(inst, "fmi2SetBoolean: %s has no Boolean variables", MODEL_INFO.model_name);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    BEGIN("fmi2SetString", PH_SET);
    (void)vr;
    (void)value;
    if (nvr > 0) {
        log_error(inst, "fmi2SetString: %s has no String variables", MODEL_INFO.model_name);
        return fmi2Error;
    }
    return fmi2OK;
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
        log_error(inst, "%s: not an FMU state of this %s FMU (wrong magic, GUID or sizes)",
                  function, MODEL_INFO.model_name);
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    StateHeader *s;
    BEGIN("fmi2GetFMUstate", PH_FMUSTATE);
    if (!FMUstate) {
        log_error(inst, "fmi2GetFMUstate: FMUstate pointer is NULL");
        return fmi2Error;
    }
    s = (StateHeader *)*FMUstate;
    if (s && !state_valid(inst, "fmi2GetFMUstate", s)) return fmi2Error;
    if (!s) {
        s = (StateHeader *)inst->allocate(1, state_size());
        if (!s) {
            log_error(inst, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
    }
    state_store(inst, s);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    const StateHeader *s = (const StateHeader *)FMUstate;
    const double *data;
    BEGIN("fmi2SetFMUstate", PH_FMUSTATE);
    if (!state_valid(inst, "fmi2SetFMUstate", s)) return fmi2Error;
    data = (const double *)(s + 1);
    inst->phase = s->phase;
    inst->stop_time_defined = s->stop_time_defined;
    inst->time = s->time;
    inst->start_time = s->start_time;
    inst->stop_time = s->stop_time;
    memcpy(inst->values, data, sizeof(double) * (size_t)MODEL_INFO.n_variables);
    memcpy(inst->x, data + MODEL_INFO.n_variables, sizeof(double) * (size_t)MODEL_INFO.n_states);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN("fmi2FreeFMUstate", PH_FMUSTATE);
    if (!FMUstate) {
        log_error(inst, "fmi2FreeFMUstate: FMUstate pointer is NULL");
        return fmi2Error;
    }
    if (*FMUstate) {
        if (!state_valid(inst, "fmi2FreeFMUstate", (const StateHeader *)*FMUstate))
            return fmi2Error;
        inst->free_memory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    BEGIN("fmi2SerializedFMUstateSize", PH_FMUSTATE);
    if (!state_valid(inst, "fmi2SerializedFMUstateSize", (const StateHeader *)FMUstate))
        return fmi2Error;
    if (!size) {
        log_error(inst, "fmi2SerializedFMUstateSize: size pointer is NULL");
        return fmi2Error;
    }
    *size = state_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    BEGIN("fmi2SerializeFMUstate", PH_FMUSTATE);
    if (!state_valid(inst, "fmi2SerializeFMUstate", (const StateHeader *)FMUstate))
        return fmi2Error;
    if (!serializedState || size < state_size()) {
        log_error(inst, "fmi2SerializeFMUstate: buffer of %lu bytes is too small (%lu needed)",
                  (unsigned long)size, (unsigned long)state_size());
        return fmi2Error;
    }
    memcpy(serializedState, FMUstate, state_size());
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    StateHeader header;
    void *s;
    BEGIN("fmi2DeSerializeFMUstate", PH_FMUSTATE);
    if (!serializedState || !FMUstate) {
        log_error(inst, "fmi2DeSerializeFMUstate: NULL argument");
        return fmi2Error;
    }
    if (size != state_size()) {
        log_error(inst,
                  "fmi2DeSerializeFMUstate: serialized state has %lu bytes, a state of %s has %lu",
                  (unsigned long)size, MODEL_INFO.model_name, (unsigned long)state_size());
        return fmi2Error;
    }
    memcpy(&header, serializedState, sizeof header);
    if (!state_valid(inst, "fmi2DeSerializeFMUstate", &header)) return fmi2Error;
    s = *FMUstate;
    if (s && !state_valid(inst, "fmi2DeSerializeFMUstate", (const StateHeader *)s)) return fmi2Error;
    if (!s) {
        s = inst->allocate(1, state_size());
        if (!s) {
            log_error(inst, "fmi2DeSerializeFMUstate: out of memory");
            return fmi2Error;
        }
    }
    memcpy(s, serializedState, state_size());
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    BEGIN("fmi2GetDirectionalDerivative", PH_ANY);
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    log_error(inst, "fmi2GetDirectionalDerivative: not provided by this FMU");
    return fmi2Error;
}

/* ------------------------------------------------------ co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    BEGIN("fmi2SetRealInputDerivatives", PH_ANY);
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    log_error(inst, "fmi2SetRealInputDerivatives: not provided by this FMU (inputs are held "
                    "constant over a step)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    BEGIN("fmi2GetRealOutputDerivatives", PH_ANY);
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    log_error(inst, "fmi2GetRealOutputDerivatives: not provided by this FMU");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    char msg[MSG_LEN];
    double *xw;
    double t_end, h, tol;
    int i, k, n;
    BEGIN("fmi2DoStep", PH_STEP_COMPLETE);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!isfinite(communicationStepSize) || !(communicationStepSize > 0.0)) {
        log_error(inst, "fmi2DoStep: communicationStepSize = %g must be positive and finite",
                  communicationStepSize);
        return fmi2Error;
    }
    tol = 1e-9 * (fabs(inst->time) > 1.0 ? fabs(inst->time) : 1.0);
    if (!isfinite(currentCommunicationPoint) ||
        fabs(currentCommunicationPoint - inst->time) > tol) {
        log_error(inst,
                  "fmi2DoStep: currentCommunicationPoint = %.17g does not match the FMU time "
                  "%.17g",
                  currentCommunicationPoint, inst->time);
        return fmi2Error;
    }
    t_end = currentCommunicationPoint + communicationStepSize;
    if (inst->stop_time_defined && t_end > inst->stop_time + tol) {
        log_error(inst, "fmi2DoStep: step to t = %.10g goes beyond the stop time %.10g", t_end,
                  inst->stop_time);
        return fmi2Error;
    }
    for (i = 0; i < MODEL_INFO.n_variables; i++) {
        const ModelVariable *var = &MODEL_INFO.variables[i];
        if (var->causality == MODEL_INPUT && !isfinite(inst->values[i])) {
            log_error(inst, "fmi2DoStep: input %s = %g is not finite at t = %.10g", var->name,
                      inst->values[i], inst->time);
            return fmi2Error;
        }
    }
    n = n_substeps(inst);
    if (n == 0) {
        log_error(inst, "fmi2DoStep: n_substeps is outside 1..%d", MODEL_INFO.max_substeps);
        return fmi2Error;
    }
    h = communicationStepSize / n;
    xw = inst->work;
    memcpy(xw, inst->x, sizeof(double) * (size_t)MODEL_INFO.n_states);
    for (k = 0; k < n; k++) {
        if (rk4_step(inst, xw, h, msg, sizeof msg)) {
            log_error(inst,
                      "fmi2DoStep: step from t = %.10g to t = %.10g failed in RK4 sub-step %d "
                      "of %d: %s; the state stays at t = %.10g",
                      currentCommunicationPoint, t_end, k + 1, n, msg, inst->time);
            inst->phase = PH_ERROR;
            return fmi2Error;
        }
    }
    memcpy(inst->x, xw, sizeof(double) * (size_t)MODEL_INFO.n_states);
    model_outputs(inst->x, inst->values);
    inst->time = t_end;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    BEGIN("fmi2CancelStep", PH_ANY);
    log_error(inst, "fmi2CancelStep: no asynchronous step to cancel (fmi2DoStep is synchronous)");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    BEGIN("fmi2GetStatus", PH_STATUS);
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    BEGIN("fmi2GetRealStatus", PH_STATUS);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = inst->time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    BEGIN("fmi2GetIntegerStatus", PH_STATUS);
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    BEGIN("fmi2GetBooleanStatus", PH_STATUS);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    BEGIN("fmi2GetStringStatus", PH_STATUS);
    (void)s;
    (void)value;
    return fmi2Discard;
}

/* -------------------------------------------------- model table export */

/* Not part of FMI: lets build.py write modelDescription.xml from the same
 * variable table the FMU uses. */
FMI2_Export const ModelInfo *fmuModelInfo(void);
const ModelInfo *fmuModelInfo(void) { return &MODEL_INFO; }
