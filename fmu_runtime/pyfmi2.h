/*
 * FMI 2.0 co-simulation C layer for Python slaves (fmu_runtime.slave_base.ArraySlave).
 *
 * Why not pythonfmu 0.7.0's own binary: it maps every Python exception to fmi2Fatal (so a bad
 * input can never be a recoverable fmi2Error), leaves the Python C-API symbols undefined (a C
 * importer's dlopen fails without LD_PRELOAD), and finalises the interpreter when the library
 * is unloaded, which aborts at process exit once numba code is loaded.
 *
 * This layer:
 *  - is linked against the libpython of the interpreter that built the FMU (DT_NEEDED + RUNPATH)
 *    and makes it RTLD_GLOBAL before starting Python, so extension modules resolve against it;
 *  - starts that interpreter when the host has none (PYTHONHOME from resources/python_home.txt)
 *    and never finalises it: the interpreter lives until the process ends, so no teardown code
 *    runs at exit;
 *  - calls the slave through fmu_runtime.entry.create() and plain method calls;
 *  - turns any Python exception into fmi2Error with its message sent to the logger callback;
 *  - forwards the slave's queued log messages after every call (warnings and errors always,
 *    other messages when debug logging is on for their category);
 *  - serves repeated fmi2Get{Real,Integer,Boolean} and fmi2SetReal calls with the same value
 *    references from a plan the slave gave, without Python (pyfmi2_plans.c); anything a plan
 *    cannot take goes to the slave's checks;
 *  - serves fmi2DoStep with the slave's compiled step when it gives one (pyfmi2_step.c).
 */
#ifndef WDPR_PYFMI2_H
#define WDPR_PYFMI2_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <dlfcn.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_CATEGORIES 16
#define VR_SLOTS 4 /* an importer typically reads Real, Integer and Boolean outputs every step */

#ifndef WDPR_LIBPYTHON
#error "build with -DWDPR_LIBPYTHON=\"/path/to/libpythonX.Y.so.1.0\" (fmu_runtime/build.py does)"
#endif

typedef enum { K_REAL, K_INTEGER, K_BOOLEAN } Kind;

#define PLAN_SLOTS 8 /* value-reference lists with a plan (pyfmi2_plans.c) */

typedef struct {
    unsigned epoch; /* the instance's epoch it was made in; 0: empty */
    int direction;  /* 0: get, 1: set */
    Kind kind;
    size_t nvr;
    fmi2ValueReference *vr;
    int usable;       /* 0: the slave declined; the checked path serves these calls */
    Py_ssize_t *index; /* dense positions in the slave's value array */
    double *low, *high; /* sets: each value's allowed range */
    char format;        /* the array's items: 'd', 'q' (int64), 'i' (int32), '?' (bool) */
    Py_buffer view;     /* the slave's value array, held while the plan lives */
} Plan;

typedef int64_t (*NativeStep)(int64_t *table, double t, double h);

typedef struct {
    unsigned epoch; /* the instance's epoch it was asked in; 0: not yet */
    int usable;     /* 0: the slave gave none; its do_step serves every doStep */
    NativeStep fn;
    int64_t *table;
    double tolerance; /* |t - clock| allowed, relative to max(1, |clock|) */
    double max_step;  /* the largest communication step size the slave takes (s) */
    int at_point;     /* 1: a step starts at currentCommunicationPoint, not at the clock */
    Py_buffer clock;  /* the slave's time, float64[1] */
    PyObject *owner;  /* the plan tuple, holding the table and its arrays */
} StepPlan;

typedef struct {
    PyObject *slave;
    fmi2CallbackFunctions cb;
    char *name;
    int logging_on;
    int n_categories;
    char *categories[MAX_CATEGORIES];
    PyObject *strings; /* keeps fmi2GetString results alive until the next call */
    /* recent value-reference lists, VR_SLOTS for gets then VR_SLOTS for sets (round robin) */
    fmi2ValueReference *last_vr[2 * VR_SLOTS];
    size_t last_nvr[2 * VR_SLOTS];
    PyObject *last_vr_list[2 * VR_SLOTS];
    int next_slot[2];
    Plan plans[PLAN_SLOTS];
    unsigned epoch; /* starts at 1; every life-cycle call adds one, so older plans are made again */
    int next_plan;
    StepPlan step; /* pyfmi2_step.c */
} Instance;

/* shared by pyfmi2.c (life cycle, logging, interpreter) and pyfmi2_values.c (values, state) */
void log_msg(Instance *in, fmi2Status status, const char *category, const char *text);
fmi2Status fail(Instance *in, const char *function);
fmi2Status call(Instance *in, const char *function, const char *method, PyObject *args, PyObject **out);
PyObject *vr_list(Instance *in, int direction, const fmi2ValueReference vr[], size_t nvr);
/* pyfmi2_plans.c: 1 when served without Python, 0 when the checked path must run */
int plan_get(Instance *in, Kind kind, const fmi2ValueReference vr[], size_t nvr, void *value);
int plan_set_real(Instance *in, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]);
void plans_release(Instance *in); /* GIL held */
/* pyfmi2_step.c: 1 when doStep was served by the slave's compiled step (status set), 0 when the
 * slave's do_step must run */
int native_do_step(Instance *in, double t, double h, fmi2Status *status);
void step_plan_release(Instance *in); /* GIL held */

#define GIL_CALL(function, method, args, out)                     \
    do {                                                          \
        PyGILState_STATE gil_ = PyGILState_Ensure();              \
        fmi2Status s_ = call(in, function, method, args, out);    \
        PyGILState_Release(gil_);                                 \
        return s_;                                                \
    } while (0)

#define INSTANCE(c) Instance *in = (Instance *)(c); if (!in) return fmi2Error


#define CHECK_ARRAYS(function)                                                              \
    if (nvr > 0 && (!vr || !value)) {                                                     \
        log_msg(in, fmi2Error, "logStatusError", function ": NULL array");                 \
        return fmi2Error;                                                                   \
    }

#endif
