/* FMI 2.0 co-simulation C layer: fmi2DoStep served by the slave's compiled step, without Python.
 *
 * In the stepping phase a slave may give a step plan (ArraySlave.step_plan, fmu_runtime.native):
 * the address of a C function int64 step(int64 *table, double t, double h) compiled by numba,
 * the argument table it reads, its clock (a float64 array of one element: the FMU's time), the
 * time tolerance of doStep, its largest step, and where a step starts: at the clock, or (a
 * sampled block, fmu_runtime.sampled) at currentCommunicationPoint itself, as the slave's own
 * do_step starts it. A doStep whose arguments the slave would accept (a step size in
 * (0, max_step], communication point within the tolerance of the clock) then runs that function
 * with no GIL and no Python objects. It returns 1 when the step is complete (the clock advances
 * here), or anything else when Python must finish the step (a warning to log, an error to word,
 * or 0: the compiled code raised); the slave's finish_native_step does that. Every other doStep,
 * and every doStep of a slave without a plan, goes to the slave's do_step, which gives the
 * errors. Like the value plans, a step plan holds for one epoch: every life-cycle call asks
 * again. */
#include "pyfmi2.h"

#include <math.h>

void step_plan_release(Instance *in) /* GIL held */
{
    StepPlan *p = &in->step;
    if (p->clock.obj) PyBuffer_Release(&p->clock);
    Py_XDECREF(p->owner);
    memset(p, 0, sizeof *p);
}

/* Ask the slave for this epoch's plan. GIL held. */
static void make_step_plan(Instance *in)
{
    StepPlan *p = &in->step;
    step_plan_release(in);
    p->epoch = in->epoch;
    PyObject *r = PyObject_CallMethod(in->slave, "step_plan", NULL);
    unsigned long long address = 0, table = 0;
    PyObject *owner = NULL, *clock = NULL;
    double tolerance = 0.0, max_step = 0.0;
    int at_point = 0;
    if (r && r != Py_None
        && PyArg_ParseTuple(r, "KOKOddp", &address, &owner, &table, &clock, &tolerance, &max_step, &at_point)
        && address && table && tolerance >= 0.0 && max_step > 0.0
        && PyObject_GetBuffer(clock, &p->clock, PyBUF_WRITABLE | PyBUF_FORMAT | PyBUF_C_CONTIGUOUS) == 0) {
        if (p->clock.format && strcmp(p->clock.format, "d") == 0 && p->clock.len == sizeof(double)) {
            p->fn = (NativeStep)(uintptr_t)address;
            p->table = (int64_t *)(uintptr_t)table;
            p->tolerance = tolerance;
            p->max_step = max_step;
            p->at_point = at_point;
            p->owner = r; /* keeps the table object, and through it every array the table points into */
            Py_INCREF(p->owner);
            p->usable = 1;
        } else {
            PyBuffer_Release(&p->clock);
        }
    }
    if (PyErr_Occurred()) PyErr_Clear(); /* the Python path reports any problem itself */
    Py_XDECREF(r);
}

int native_do_step(Instance *in, double t, double h, fmi2Status *status)
{
    StepPlan *p = &in->step;
    if (!in->slave) return 0;
    if (p->epoch != in->epoch) {
        PyGILState_STATE gil = PyGILState_Ensure();
        make_step_plan(in);
        PyGILState_Release(gil);
    }
    if (!p->usable) return 0;
    double *clock = p->clock.buf, now = clock[0];
    if (!(isfinite(h) && h > 0.0 && h <= p->max_step && isfinite(t)
          && fabs(t - now) <= p->tolerance * fmax(1.0, fabs(now))))
        return 0;
    double start = p->at_point ? t : now;
    int64_t code = p->fn(p->table, start, h);
    if (code == 1) {
        clock[0] = start + h;
        *status = fmi2OK;
        return 1;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    *status = call(in, "fmi2DoStep", "finish_native_step", Py_BuildValue("(ddL)", start, h, (long long)code), NULL);
    PyGILState_Release(gil);
    return 1;
}
