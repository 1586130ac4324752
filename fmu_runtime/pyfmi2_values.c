/* FMI 2.0 co-simulation C layer: get/set of values and the FMU state (a Python bytes object). */
#include "pyfmi2.h"

/* ---- get / set ----------------------------------------------------------------------- */

/* A Python list of the value references; reuses a recent one when the importer passes the same
 * references again (the common case of preallocated arrays), so the slave can cache what it
 * derives from them. direction 0: get, 1: set. New reference. */
PyObject *vr_list(Instance *in, int direction, const fmi2ValueReference vr[], size_t nvr)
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

/* The slave's get_raw(vrs, kind): raw bytes on the fast path, else a sequence. */
static fmi2Status get_numbers(Instance *in, const char *function, const char *kind_label,
                              const fmi2ValueReference vr[], size_t nvr, void *value, Kind kind)
{
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject *result = NULL;
    PyObject *vrs = vr_list(in, 0, vr, nvr);
    PyObject *kind_name = PyUnicode_FromString(kind_label);
    fmi2Status s = call(in, function, "get_raw", vrs && kind_name ? PyTuple_Pack(2, vrs, kind_name) : NULL, &result);
    Py_XDECREF(vrs);
    Py_XDECREF(kind_name);
    size_t item = kind == K_REAL ? sizeof(fmi2Real) : kind == K_INTEGER ? sizeof(fmi2Integer) : sizeof(fmi2Boolean);
    if (s == fmi2OK && PyBytes_Check(result)) { /* the fast path: the raw C array */
        if ((size_t)PyBytes_GET_SIZE(result) == nvr * item) {
            memcpy(value, PyBytes_AS_STRING(result), nvr * item);
        } else {
            log_msg(in, fmi2Error, "logStatusError", "slave returned the wrong number of values");
            s = fmi2Error;
        }
        Py_DECREF(result);
    } else if (s == fmi2OK) {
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
    PyObject *values = kind == K_REAL ? PyBytes_FromStringAndSize((const char *)value, (Py_ssize_t)(nvr * sizeof(fmi2Real)))
                                      : PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; values && kind != K_REAL && i < nvr; i++) {
        PyObject *v = kind == K_INTEGER ? PyLong_FromLong(((const fmi2Integer *)value)[i])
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
    if (plan_get(in, K_REAL, vr, nvr, value)) return fmi2OK;
    return get_numbers(in, "fmi2GetReal", "Real", vr, nvr, value, K_REAL);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2GetInteger");
    if (plan_get(in, K_INTEGER, vr, nvr, value)) return fmi2OK;
    return get_numbers(in, "fmi2GetInteger", "Integer", vr, nvr, value, K_INTEGER);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2GetBoolean");
    if (plan_get(in, K_BOOLEAN, vr, nvr, value)) return fmi2OK;
    return get_numbers(in, "fmi2GetBoolean", "Boolean", vr, nvr, value, K_BOOLEAN);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    INSTANCE(c); CHECK_ARRAYS("fmi2SetReal");
    if (plan_set_real(in, vr, nvr, value)) return fmi2OK;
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
    for (size_t i = 0; values && i < nvr; i++) {
        const char *text = value[i] ? value[i] : "";
        PyObject *u = PyUnicode_DecodeUTF8(text, (Py_ssize_t)strlen(text), "strict");
        if (!u) { /* nothing is set: the slave is not called */
            PyErr_Clear();
            Py_DECREF(values);
            PyGILState_Release(gil);
            char msg[160];
            snprintf(msg, sizeof msg, "fmi2SetString: value %zu (value reference %u) is not UTF-8 text", i,
                     (unsigned)vr[i]);
            log_msg(in, fmi2Error, "logStatusError", msg);
            return fmi2Error;
        }
        PyList_SET_ITEM(values, (Py_ssize_t)i, u);
    }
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
    in->epoch++;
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

