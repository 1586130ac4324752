/* The plan of one FMU's co-simulation step (fmu_step.c), shared with the master's compiled loop
 * (master_loop.c). Its layout is mirrored by the ctypes structures of orchestrator/cosim/fmu_step.py. */
#ifndef WDPR_FMU_STEP_H
#define WDPR_FMU_STEP_H

#include <stddef.h>

#include "fmi2FunctionTypes.h"

enum { CALL_SET_REAL, CALL_DO_STEP, CALL_GET_REAL, CALL_GET_INTEGER, CALL_GET_BOOLEAN };

typedef struct {
    size_t n;
    const fmi2ValueReference *vr;
    void *buffer;          /* n values of the output's type */
    const size_t *position; /* where each goes in out_values */
} Outputs;

typedef struct {
    double *dst;       /* a run of the FMU's input values */
    const double *src; /* the run of a source's outputs that feeds it */
    size_t n;
} Copy;

typedef struct {
    fmi2SetRealTYPE *set_real;
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2Component component;
    size_t n_inputs;
    const fmi2ValueReference *input_vr;
    const fmi2Real *inputs;
    size_t n_copies;
    const Copy *copies; /* done first, in this order */
    Outputs real, integer, boolean;
    double *out_values;
    double t, h;  /* the step to make, set before each call */
    int failed;   /* out: the CALL_ of the first status above fmi2Warning */
} StepPlan;

int fmu_step(StepPlan *p);

#endif
