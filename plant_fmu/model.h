/*
 * model.h -- the interface between the generic Co-Simulation glue
 * (glue_core.c, with the API of FMI 2.0 in fmi2_glue.c or of FMI 3.0 in
 * fmi3_glue.c) and one model file (e.g. quadrotor.c).
 *
 * A model file defines
 *   - its variable table (MODEL_INFO): every variable's name, type,
 *     causality, unit, description and start value.  The value reference of a
 *     variable is its index in the table.  The build script reads this same
 *     table (through the exported fmuModelInfo()) to write
 *     modelDescription.xml, so there is one source of truth;
 *   - the continuous state: its size, how it starts from the parameters, its
 *     time derivative with the inputs held, and how it maps to the outputs;
 *   - the checks: parameter validation and the admissible-state check.
 *
 * The glue keeps every variable's value in one array of doubles indexed by
 * value reference (Integer variables hold whole numbers), integrates the
 * state with classic RK4 over each communication step and implements the
 * FMI 2.0 or 3.0 API around it.
 */
#ifndef PLANT_FMU_MODEL_H
#define PLANT_FMU_MODEL_H

#include <stddef.h>

/* Variable types (mirrored in build.py). */
#define MODEL_REAL 0
#define MODEL_INTEGER 1

/* Causalities (mirrored in build.py).  Parameters are fixed: they can be set
 * before and during initialisation only.  Inputs are continuous and can be
 * set at every communication point.  Outputs are computed by the model. */
#define MODEL_PARAMETER 0
#define MODEL_INPUT 1
#define MODEL_OUTPUT 2

typedef struct {
    const char *name;
    int type;              /* MODEL_REAL or MODEL_INTEGER */
    int causality;         /* MODEL_PARAMETER, MODEL_INPUT or MODEL_OUTPUT */
    const char *unit;      /* "" for none; must be known to build.py */
    const char *description;
    double start;          /* start value (ignored for outputs) */
} ModelVariable;

typedef struct {
    const char *model_name;
    const char *description;
    int n_variables;
    const ModelVariable *variables;
    int n_states;          /* size of the continuous state */
    int vr_substeps;       /* Integer parameter: RK4 sub-steps per communication step, or -1 */
    int max_substeps;      /* its largest admissible value (declared as max in the XML and
                            * checked when it is set; bounds the work of one DoStep) */
} ModelInfo;

/* The table of the model (defined by the model file). */
extern const ModelInfo MODEL_INFO;

/* Model-specific parameter checks, called when initialisation ends (after
 * the glue has checked that every parameter is finite).  Return 0 when the
 * parameters are valid; otherwise write a one-line message to msg. */
int model_validate(const double *values, char *msg, size_t msg_len);

/* Model-specific check of one Real value as it is set (fmi2SetReal,
 * fmi3SetFloat64), before the glue takes it.  Return 0 when the value is
 * admissible for variable vr; otherwise write a one-line message (the value is
 * then refused and not taken).  A model without such checks returns 0. */
int model_check_real(unsigned int vr, double value, char *msg, size_t msg_len);

/* Initial state x (n_states) from the parameters in values. */
void model_initial_state(const double *values, double *x);

/* Time derivative dx of the state x with the inputs (and parameters) held at
 * their values in `values`. */
void model_derivatives(const double *values, const double *x, double *dx);

/* Admissible-state check, applied to every state the integrator evaluates.
 * Return 0 when x is admissible; otherwise write a one-line message. */
int model_check_state(const double *values, const double *x, char *msg, size_t msg_len);

/* Write the outputs that follow from the state x into values. */
void model_outputs(const double *x, double *values);

#endif /* PLANT_FMU_MODEL_H */
