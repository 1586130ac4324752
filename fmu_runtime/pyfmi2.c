/* FMI 2.0 co-simulation C layer for Python slaves: life cycle, logging and the interpreter.
 * See pyfmi2.h for why this layer exists; values and FMU state are in pyfmi2_values.c. */
#include "pyfmi2.h"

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

void log_msg(Instance *in, fmi2Status status, const char *category, const char *text)
{
    if (status >= fmi2Warning || category_on(in, category))
        emit(in, in->name, in->cb.componentEnvironment, in->cb.logger, status, category, text);
}

/* Forward what the slave queued. Called with the GIL held. */
static void drain(Instance *in)
{
    PyObject *queue = PyObject_GetAttrString(in->slave, "log_queue");
    Py_ssize_t queued = queue ? PyObject_Length(queue) : 1;
    Py_XDECREF(queue);
    if (queued < 0) PyErr_Clear();
    if (queued == 0) return; /* the usual case: nothing to forward, no call */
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
fmi2Status fail(Instance *in, const char *function)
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
fmi2Status call(Instance *in, const char *function, const char *method, PyObject *args, PyObject **out)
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
    in->epoch = 1;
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
    plans_release(in);
    step_plan_release(in);
    Py_XDECREF(in->slave);
    Py_XDECREF(in->strings);
    for (int s = 0; s < 2 * VR_SLOTS; s++) Py_XDECREF(in->last_vr_list[s]);
    PyGILState_Release(gil);
    for (int i = 0; i < in->n_categories; i++) free(in->categories[i]);
    for (int s = 0; s < 2 * VR_SLOTS; s++) free(in->last_vr[s]);
    free(in->name);
    free(in);
}

/* The log categories of the model description (pythonfmu writes these five). */
static const char *const KNOWN_CATEGORIES[] = {"logStatusWarning", "logStatusDiscard", "logStatusError",
                                               "logStatusFatal", "logAll"};
#define N_KNOWN_CATEGORIES (sizeof KNOWN_CATEGORIES / sizeof KNOWN_CATEGORIES[0])

static int known_category(const char *name)
{
    for (size_t k = 0; k < N_KNOWN_CATEGORIES; k++)
        if (strcmp(name, KNOWN_CATEGORIES[k]) == 0) return 1;
    return 0;
}

/* Every category is checked before any setting changes: a refused call changes nothing. */
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    INSTANCE(c);
    char text[512];
    if (nCategories > 0 && !categories) {
        log_msg(in, fmi2Error, "logStatusError", "fmi2SetDebugLogging: NULL categories array");
        return fmi2Error;
    }
    if (nCategories > MAX_CATEGORIES) {
        snprintf(text, sizeof text, "fmi2SetDebugLogging: nCategories = %zu, more than the %d this FMU keeps",
                 nCategories, MAX_CATEGORIES);
        log_msg(in, fmi2Error, "logStatusError", text);
        return fmi2Error;
    }
    for (size_t i = 0; i < nCategories; i++) {
        if (!categories[i] || !known_category(categories[i])) {
            snprintf(text, sizeof text,
                     "fmi2SetDebugLogging: category %zu '%.64s' is not one of this FMU's: logStatusWarning, "
                     "logStatusDiscard, logStatusError, logStatusFatal, logAll",
                     i, categories[i] ? categories[i] : "(NULL)");
            log_msg(in, fmi2Error, "logStatusError", text);
            return fmi2Error;
        }
    }
    for (int i = 0; i < in->n_categories; i++) free(in->categories[i]);
    in->n_categories = 0;
    in->logging_on = loggingOn;
    for (size_t i = 0; i < nCategories; i++) in->categories[in->n_categories++] = strdup(categories[i]);
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    INSTANCE(c);
    in->epoch++;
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
    in->epoch++; /* the phase changes: plans are made again */
    GIL_CALL("fmi2EnterInitializationMode", "enter_initialization_mode", PyTuple_New(0), NULL);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    INSTANCE(c);
    in->epoch++; /* the phase changes: plans are made again */
    GIL_CALL("fmi2ExitInitializationMode", "exit_initialization_mode", PyTuple_New(0), NULL);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    INSTANCE(c);
    in->epoch++; /* the phase changes: plans are made again */
    GIL_CALL("fmi2Terminate", "terminate", PyTuple_New(0), NULL);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    INSTANCE(c);
    in->epoch++; /* the phase changes: plans are made again */
    GIL_CALL("fmi2Reset", "reset", PyTuple_New(0), NULL);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    INSTANCE(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    fmi2Status s;
    if (native_do_step(in, currentCommunicationPoint, communicationStepSize, &s)) return s;
    GIL_CALL("fmi2DoStep", "do_step", Py_BuildValue("(dd)", currentCommunicationPoint, communicationStepSize), NULL);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    INSTANCE(c);
    log_msg(in, fmi2Error, "logStatusError", "fmi2CancelStep: doStep never runs asynchronously here");
    return fmi2Error;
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
