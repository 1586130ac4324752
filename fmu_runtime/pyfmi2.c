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
 *    other messages when debug logging is on for their category).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_CATEGORIES 16
#define VR_SLOTS 4 /* an importer typically reads Real, Integer and Boolean outputs every step */

#ifndef WDPR_LIBPYTHON
#error "build with -DWDPR_LIBPYTHON=\"/path/to/libpythonX.Y.so.1.0\" (fmu_runtime/build.py does)"
#endif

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
} Instance;

static pthread_mutex_t init_lock = PTHREAD_MUTEX_INITIALIZER;

/* ---- logging ------------------------------------------------------------------------ */

static int category_on(Instance *in, const char *category)
{
    if (!in->logging_on) return 0;
    if (in->n_categories == 0) return 1;
    for (int i = 0; i < in->n_categories; i++)
        if (strcmp(in->categories[i], category) == 0) return 1;
    return 0;
}

/* The logger's message is a printf format for C importers: escape '%'. */
static void emit(Instance *in, const char *name, fmi2Component env, fmi2CallbackLogger logger,
                 fmi2Status status, const char *category, const char *text)
{
    if (!logger) return;
    size_t n = strlen(text), extra = 0;
    for (size_t i = 0; i < n; i++) extra += text[i] == '%';
    char *buf = malloc(n + extra + 1);
    if (!buf) return;
    char *p = buf;
    for (size_t i = 0; i < n; i++) {
        *p++ = text[i];
        if (text[i] == '%') *p++ = '%';
    }
    *p = 0;
    (void)in;
    logger(env, name, status, category, buf);
    free(buf);
}

static void log_msg(Instance *in, fmi2Status status, const char *category, const char *text)
{
    if (status >= fmi2Warning || category_on(in, category))
        emit(in, in->name, in->cb.componentEnvironment, in->cb.logger, status, category, text);
}

/* Forward what the slave queued. Called with the GIL held. */
static void drain(Instance *in)
{
    PyObject *msgs = PyObject_CallMethod(in->slave, "drain_log", NULL);
    if (!msgs) { PyErr_Clear(); return; }
    Py_ssize_t n = PyList_Size(msgs);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = PyList_GET_ITEM(msgs, i);
        int status;
        const char *category, *text;
        if (PyArg_ParseTuple(item, "iss", &status, &category, &text))
            log_msg(in, (fmi2Status)status, category, text);
        else
            PyErr_Clear();
    }
    Py_DECREF(msgs);
}

/* Log the pending Python exception as an error; return fmi2Error. GIL held. */
static fmi2Status fail(Instance *in, const char *function)
{
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    const char *text = NULL;
    PyObject *str = NULL;
    PyObject *runtime = PyImport_ImportModule("fmu_runtime.entry");
    if (runtime) {
        str = PyObject_CallMethod(runtime, "describe_exception", "(sOOO)", function, type ? type : Py_None,
                                  value ? value : Py_None, tb ? tb : Py_None);
        Py_DECREF(runtime);
    }
    if (str && PyUnicode_Check(str)) text = PyUnicode_AsUTF8(str);
    if (!text) { PyErr_Clear(); text = function; }
    if (in->slave) drain(in);
    log_msg(in, fmi2Error, "logStatusError", text);
    Py_XDECREF(str);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    return fmi2Error;
}

/* Call slave.method(*args); args is stolen. Result (new ref) into *out if out != NULL. */
static fmi2Status call(Instance *in, const char *function, const char *method, PyObject *args, PyObject **out)
{
    if (!args) return fail(in, function);
    PyObject *m = PyObject_GetAttrString(in->slave, method);
    PyObject *r = m ? PyObject_CallObject(m, args) : NULL;
    Py_XDECREF(m);
    Py_DECREF(args);
    if (!r) return fail(in, function);
    drain(in);
    if (out) *out = r; else Py_DECREF(r);
    return fmi2OK;
}

#define GIL_CALL(function, method, args, out)                     \
    do {                                                          \
        PyGILState_STATE gil_ = PyGILState_Ensure();              \
        fmi2Status s_ = call(in, function, method, args, out);    \
        PyGILState_Release(gil_);                                 \
        return s_;                                                \
    } while (0)

#define INSTANCE(c) Instance *in = (Instance *)(c); if (!in) return fmi2Error

/* ---- interpreter --------------------------------------------------------------------- */

static char *read_first_line(const char *dir, const char *file)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, file);
    FILE *f = fopen(path, "r");
    if (!f) return NULL;
    char *line = calloc(1, 4096);
    if (line && fgets(line, 4096, f)) line[strcspn(line, "\r\n")] = 0;
    fclose(f);
    return line;
}

static int ensure_python(const char *resources, char *why, size_t why_size)
{
    int ok = 1;
    pthread_mutex_lock(&init_lock);
    if (!Py_IsInitialized()) {
        /* A host that dlopens us RTLD_LOCAL keeps libpython's symbols private to us, but Python's
         * own extension modules (math, _ctypes, numpy...) expect them global: promote it. */
        if (!dlopen(WDPR_LIBPYTHON, RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD)) {
            snprintf(why, why_size, "cannot make %s global: %s", WDPR_LIBPYTHON, dlerror());
            pthread_mutex_unlock(&init_lock);
            return 0;
        }
        PyConfig config;
        PyConfig_InitPythonConfig(&config);
        config.install_signal_handlers = 0;
        config.parse_argv = 0;
        char *home = read_first_line(resources, "python_home.txt");
        PyStatus st = home && *home ? PyConfig_SetBytesString(&config, &config.home, home) : PyStatus_Ok();
        if (!PyStatus_Exception(st)) st = Py_InitializeFromConfig(&config);
        PyConfig_Clear(&config);
        if (PyStatus_Exception(st)) {
            snprintf(why, why_size, "cannot start Python (home %s): %s", home ? home : "?",
                     st.err_msg ? st.err_msg : "unknown error");
            ok = 0;
        } else {
            PyEval_SaveThread(); /* release the GIL: every call takes it with PyGILState_Ensure */
        }
        free(home);
    }
    pthread_mutex_unlock(&init_lock);
    return ok;
}

/* "file:///a/b%20c/resources" -> "/a/b c/resources" */
static char *uri_to_path(const char *uri)
{
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) p += 7;
    if (strncmp(p, "localhost/", 10) == 0) p += 9;
    char *out = calloc(1, strlen(p) + 1), *o = out;
    for (; out && *p; p++) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            *o++ = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            *o++ = *p;
        }
    }
    size_t n = out ? strlen(out) : 0;
    while (n > 1 && out[n - 1] == '/') out[--n] = 0;
    return out;
}

/* ---- FMI functions ------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)visible;
    if (!functions) return NULL;
    const char *name = instanceName ? instanceName : "";
    char why[1024] = "";
    if (fmuType != fmi2CoSimulation) {
        emit(NULL, name, functions->componentEnvironment, functions->logger, fmi2Error, "logStatusError",
             "fmi2Instantiate: this FMU supports co-simulation only");
        return NULL;
    }
    if (!fmuResourceLocation || !fmuGUID) {
        emit(NULL, name, functions->componentEnvironment, functions->logger, fmi2Error, "logStatusError",
             "fmi2Instantiate: fmuResourceLocation and fmuGUID are required");
        return NULL;
    }
    char *resources = uri_to_path(fmuResourceLocation);
    if (!resources || !ensure_python(resources, why, sizeof why)) {
        emit(NULL, name, functions->componentEnvironment, functions->logger, fmi2Fatal, "logStatusFatal", why);
        free(resources);
        return NULL;
    }
    Instance *in = calloc(1, sizeof *in);
    in->cb = *functions;
    in->name = strdup(name);
    in->logging_on = loggingOn;
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *entry = NULL, *slave = NULL;
    PyObject *sys_path = PySys_GetObject("path"); /* borrowed */
    PyObject *res = PyUnicode_FromString(resources);
    if (sys_path && res && PySequence_Contains(sys_path, res) == 0) PyList_Insert(sys_path, 0, res);
    Py_XDECREF(res);
    entry = PyImport_ImportModule("fmu_runtime.entry");
    if (entry) slave = PyObject_CallMethod(entry, "create", "(sss)", resources, name, fmuGUID);
    if (!slave) {
        fail(in, "fmi2Instantiate");
        Py_XDECREF(entry);
        PyGILState_Release(gil);
        free(in->name);
        free(in);
        free(resources);
        return NULL;
    }
    Py_DECREF(entry);
    in->slave = slave;
    drain(in);
    PyGILState_Release(gil);
    free(resources);
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = (Instance *)c;
    if (!in) return;
    PyGILState_STATE gil = PyGILState_Ensure();
    Py_XDECREF(in->slave);
    Py_XDECREF(in->strings);
    for (int s = 0; s < 2 * VR_SLOTS; s++) Py_XDECREF(in->last_vr_list[s]);
    PyGILState_Release(gil);
    for (int i = 0; i < in->n_categories; i++) free(in->categories[i]);
    for (int s = 0; s < 2 * VR_SLOTS; s++) free(in->last_vr[s]);
    free(in->name);
    free(in);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    INSTANCE(c);
    for (int i = 0; i < in->n_categories; i++) free(in->categories[i]);
    in->n_categories = 0;
    in->logging_on = loggingOn;
    for (size_t i = 0; i < nCategories && i < MAX_CATEGORIES; i++)
        in->categories[in->n_categories++] = strdup(categories[i]);
    if (nCategories > MAX_CATEGORIES) {
        log_msg(in, fmi2Error, "logStatusError", "fmi2SetDebugLogging: more categories than this FMU defines");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    INSTANCE(c);
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *stop = stopTimeDefined ? PyFloat_FromDouble(stopTime) : (Py_INCREF(Py_None), Py_None);
    PyObject *tol = toleranceDefined ? PyFloat_FromDouble(tolerance) : (Py_INCREF(Py_None), Py_None);
    fmi2Status s = call(in, "fmi2SetupExperiment", "setup_experiment", Py_BuildValue("(dNN)", startTime, stop, tol), NULL);
    PyGILState_Release(gil);
    return s;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    INSTANCE(c);
    GIL_CALL("fmi2EnterInitializationMode", "enter_initialization_mode", PyTuple_New(0), NULL);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    INSTANCE(c);
    GIL_CALL("fmi2ExitInitializationMode", "exit_initialization_mode", PyTuple_New(0), NULL);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    INSTANCE(c);
    GIL_CALL("fmi2Terminate", "terminate", PyTuple_New(0), NULL);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    INSTANCE(c);
    GIL_CALL("fmi2Reset", "reset", PyTuple_New(0), NULL);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    INSTANCE(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    GIL_CALL("fmi2DoStep", "do_step", Py_BuildValue("(dd)", currentCommunicationPoint, communicationStepSize), NULL);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    INSTANCE(c);
    log_msg(in, fmi2Error, "logStatusError", "fmi2CancelStep: doStep never runs asynchronously here");
    return fmi2Error;
}

/* ---- get / set ----------------------------------------------------------------------- */

/* A Python list of the value references; reuses a recent one when the importer passes the same
 * references again (the common case of preallocated arrays), so the slave can cache what it
 * derives from them. direction 0: get, 1: set. New reference. */
static PyObject *vr_list(Instance *in, int direction, const fmi2ValueReference vr[], size_t nvr)
{
    int base = direction * VR_SLOTS;
    for (int s = base; s < base + VR_SLOTS; s++) {
        if (in->last_vr_list[s] && in->last_nvr[s] == nvr && memcmp(in->last_vr[s], vr, nvr * sizeof *vr) == 0) {
            Py_INCREF(in->last_vr_list[s]);
            return in->last_vr_list[s];
        }
    }
    PyObject *list = PyList_New((Py_ssize_t)nvr);
    if (!list) return NULL;
    for (size_t i = 0; i < nvr; i++) PyList_SET_ITEM(list, (Py_ssize_t)i, PyLong_FromUnsignedLong(vr[i]));
    int slot = base + in->next_slot[direction];
    in->next_slot[direction] = (in->next_slot[direction] + 1) % VR_SLOTS;
    Py_CLEAR(in->last_vr_list[slot]);
    free(in->last_vr[slot]);
    in->last_vr[slot] = malloc(nvr * sizeof *vr + 1);
    if (in->last_vr[slot]) {
        memcpy(in->last_vr[slot], vr, nvr * sizeof *vr);
        in->last_nvr[slot] = nvr;
        in->last_vr_list[slot] = list;
        Py_INCREF(list);
    }
    return list;
}

#define CHECK_ARRAYS(function)                                                              \
    if (nvr > 0 && (!vr || !value)) {                                                     \
        log_msg(in, fmi2Error, "logStatusError", function ": NULL array");                 \
        return fmi2Error;                                                                   \
    }

typedef enum { K_REAL, K_INTEGER, K_BOOLEAN } Kind;

static fmi2Status get_numbers(Instance *in, const char *function, const char *method,
                              const fmi2ValueReference vr[], size_t nvr, void *value, Kind kind)
{
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *result = NULL;
    PyObject *vrs = vr_list(in, 0, vr, nvr);
    fmi2Status s = call(in, function, method, vrs ? PyTuple_Pack(1, vrs) : NULL, &result);
    Py_XDECREF(vrs);
    if (s == fmi2OK) {
        PyObject *seq = PySequence_Fast(result, "values must be a sequence");
        if (!seq || (size_t)PySequence_Fast_GET_SIZE(seq) != nvr) {
            if (!seq) PyErr_Clear();
            log_msg(in, fmi2Error, "logStatusError", "slave returned the wrong number of values");
            s = fmi2Error;
        } else {
            PyObject **items = PySequence_Fast_ITEMS(seq);
            for (size_t i = 0; i < nvr; i++) {
                if (kind == K_REAL) ((fmi2Real *)value)[i] = PyFloat_AsDouble(items[i]);
                else if (kind == K_INTEGER) ((fmi2Integer *)value)[i] = (fmi2Integer)PyLong_AsLong(items[i]);
                else ((fmi2Boolean *)value)[i] = PyObject_IsTrue(items[i]) ? fmi2True : fmi2False;
            }
            if (PyErr_Occurred()) s = fail(in, function);
        }
        Py_XDECREF(seq);
        Py_DECREF(result);
    }
    PyGILState_Release(gil);
    return s;
}

static fmi2Status set_numbers(Instance *in, const char *function, const char *method,
                              const fmi2ValueReference vr[], size_t nvr, const void *value, Kind kind)
{
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *values = PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; values && i < nvr; i++) {
        PyObject *v = kind == K_REAL ? PyFloat_FromDouble(((const fmi2Real *)value)[i])
                    : kind == K_INTEGER ? PyLong_FromLong(((const fmi2Integer *)value)[i])
                    : PyBool_FromLong(((const fmi2Boolean *)value)[i]);
        PyList_SET_ITEM(values, (Py_ssize_t)i, v);
    }
    PyObject *vrs = vr_list(in, 1, vr, nvr);
    PyObject *args = (vrs && values) ? PyTuple_Pack(2, vrs, values) : NULL;
    Py_XDECREF(vrs);
    Py_XDECREF(values);
    fmi2Status s = call(in, function, method, args, NULL);
    PyGILState_Release(gil);
    return s;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2GetReal");
    return get_numbers(in, "fmi2GetReal", "get_real", vr, nvr, value, K_REAL);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2GetInteger");
    return get_numbers(in, "fmi2GetInteger", "get_integer", vr, nvr, value, K_INTEGER);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2GetBoolean");
    return get_numbers(in, "fmi2GetBoolean", "get_boolean", vr, nvr, value, K_BOOLEAN);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2SetReal");
    return set_numbers(in, "fmi2SetReal", "set_real", vr, nvr, value, K_REAL);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2SetInteger");
    return set_numbers(in, "fmi2SetInteger", "set_integer", vr, nvr, value, K_INTEGER);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2SetBoolean");
    return set_numbers(in, "fmi2SetBoolean", "set_boolean", vr, nvr, value, K_BOOLEAN);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2GetString");
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *result = NULL;
    PyObject *vrs = vr_list(in, 0, vr, nvr);
    fmi2Status s = call(in, "fmi2GetString", "get_string", vrs ? PyTuple_Pack(1, vrs) : NULL, &result);
    Py_XDECREF(vrs);
    if (s == fmi2OK) {
        Py_XDECREF(in->strings);
        in->strings = PySequence_List(result); /* keeps the UTF-8 buffers alive */
        Py_DECREF(result);
        for (size_t i = 0; in->strings && i < nvr; i++)
            value[i] = PyUnicode_AsUTF8(PyList_GET_ITEM(in->strings, (Py_ssize_t)i));
        if (!in->strings || PyErr_Occurred()) s = fail(in, "fmi2GetString");
    }
    PyGILState_Release(gil);
    return s;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2SetString");
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *values = PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; values && i < nvr; i++)
        PyList_SET_ITEM(values, (Py_ssize_t)i, PyUnicode_FromString(value[i] ? value[i] : ""));
    PyObject *vrs = vr_list(in, 1, vr, nvr);
    PyObject *args = (vrs && values) ? PyTuple_Pack(2, vrs, values) : NULL;
    Py_XDECREF(vrs);
    Py_XDECREF(values);
    fmi2Status s = call(in, "fmi2SetString", "set_string", args, NULL);
    PyGILState_Release(gil);
    return s;
}

/* ---- FMU state: a Python bytes object ------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    INSTANCE(c);
    if (!state) return fmi2Error;
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *bytes = NULL;
    fmi2Status s = call(in, "fmi2GetFMUstate", "get_fmu_state", PyTuple_New(0), &bytes);
    if (s == fmi2OK) {
        Py_XDECREF((PyObject *)*state);
        *state = (fmi2FMUstate)bytes;
    }
    PyGILState_Release(gil);
    return s;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    INSTANCE(c);
    if (!state) { log_msg(in, fmi2Error, "logStatusError", "fmi2SetFMUstate: NULL state"); return fmi2Error; }
    PyGILState_STATE gil = PyGILState_Ensure();
    fmi2Status s = call(in, "fmi2SetFMUstate", "set_fmu_state", PyTuple_Pack(1, (PyObject *)state), NULL);
    PyGILState_Release(gil);
    return s;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    INSTANCE(c);
    if (!state || !*state) return fmi2OK;
    PyGILState_STATE gil = PyGILState_Ensure();
    Py_DECREF((PyObject *)*state);
    PyGILState_Release(gil);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    INSTANCE(c);
    if (!state || !size) return fmi2Error;
    PyGILState_STATE gil = PyGILState_Ensure();
    *size = (size_t)PyBytes_Size((PyObject *)state);
    PyGILState_Release(gil);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    INSTANCE(c);
    if (!state || !bytes) return fmi2Error;
    PyGILState_STATE gil = PyGILState_Ensure();
    size_t n = (size_t)PyBytes_Size((PyObject *)state);
    fmi2Status s = fmi2OK;
    if (n != size) {
        log_msg(in, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: size differs from fmi2SerializedFMUstateSize");
        s = fmi2Error;
    } else {
        memcpy(bytes, PyBytes_AsString((PyObject *)state), n);
    }
    PyGILState_Release(gil);
    return s;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *state)
{
    INSTANCE(c);
    if (!serializedState || !state) return fmi2Error;
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *bytes = PyBytes_FromStringAndSize(serializedState, (Py_ssize_t)size);
    PyGILState_Release(gil);
    if (!bytes) return fmi2Error;
    *state = (fmi2FMUstate)bytes;
    return fmi2OK;
}

/* ---- not supported by these FMUs ----------------------------------------------------- */

static fmi2Status unsupported(fmi2Component c, const char *what)
{
    INSTANCE(c);
    char text[256];
    snprintf(text, sizeof text, "%s is not supported by this FMU", what);
    log_msg(in, fmi2Error, "logStatusError", text);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[])
{
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder is 0)");
}

/* Status queries: doStep is synchronous, so there is never a pending status to report. */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{ (void)c; (void)s; (void)value; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{ (void)c; (void)s; (void)value; return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{ (void)c; (void)s; (void)value; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{ (void)c; (void)s; (void)value; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{ (void)c; (void)s; (void)value; return fmi2Discard; }
