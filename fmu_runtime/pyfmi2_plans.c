/* FMI 2.0 co-simulation C layer: the fast path of fmi2Get{Real,Integer,Boolean} and fmi2SetReal.
 *
 * The first call with a list of value references asks the slave for a plan (ArraySlave.raw_plan):
 * its value array, the dense positions of those references in it and, for a set, each value's
 * allowed range. Later calls with the same references copy between the caller's array and the
 * slave's without Python: no GIL, no objects. A plan holds only while nothing else can change
 * what it decided (the phase, the arrays): every life-cycle call (setup, initialization, terminate,
 * reset, FMU state) starts a new epoch, and a plan of an older one is made again. A value a plan
 * cannot take (non-finite, out of range) goes to the slave's checked path, which gives the error
 * message; so does every call the slave declines to plan. */
#include "pyfmi2.h"

static const char *KIND_LABEL[] = {"Real", "Integer", "Boolean"};

static void clear_plan(Plan *p)
{
    if (p->view.obj) PyBuffer_Release(&p->view); /* GIL held */
    free(p->vr);
    free(p->index);
    free(p->low);
    free(p->high);
    memset(p, 0, sizeof *p);
}

void plans_release(Instance *in)
{
    for (int s = 0; s < PLAN_SLOTS; s++) clear_plan(&in->plans[s]);
}

static Plan *find_plan(Instance *in, int direction, Kind kind, const fmi2ValueReference vr[], size_t nvr)
{
    for (int s = 0; s < PLAN_SLOTS; s++) {
        Plan *p = &in->plans[s];
        if (p->epoch == in->epoch && p->direction == direction && p->kind == kind && p->nvr == nvr
            && memcmp(p->vr, vr, nvr * sizeof *vr) == 0)
            return p;
    }
    return NULL;
}

static int copy_array(PyObject *bytes, void **out, size_t count, size_t item)
{
    if (!PyBytes_Check(bytes) || (size_t)PyBytes_GET_SIZE(bytes) != count * item) return 0;
    *out = malloc(count * item + 1);
    if (!*out) return 0;
    memcpy(*out, PyBytes_AS_STRING(bytes), count * item);
    return 1;
}

/* Ask the slave; the plan (usable or not) is kept for this epoch. GIL held. */
static Plan *make_plan(Instance *in, int direction, Kind kind, const fmi2ValueReference vr[], size_t nvr)
{
    int slot = -1;
    for (int s = 0; s < PLAN_SLOTS && slot < 0; s++)
        if (in->plans[s].epoch != in->epoch) slot = s;
    if (slot < 0) {
        slot = in->next_plan;
        in->next_plan = (in->next_plan + 1) % PLAN_SLOTS;
    }
    Plan *p = &in->plans[slot];
    clear_plan(p);
    p->vr = malloc(nvr * sizeof *vr + 1);
    if (!p->vr) return NULL;
    memcpy(p->vr, vr, nvr * sizeof *vr);
    p->epoch = in->epoch;
    p->direction = direction;
    p->kind = kind;
    p->nvr = nvr;
    PyObject *vrs = vr_list(in, direction, vr, nvr);
    PyObject *r = vrs ? PyObject_CallMethod(in->slave, "raw_plan", "(Osi)", vrs, KIND_LABEL[kind], direction) : NULL;
    Py_XDECREF(vrs);
    PyObject *array, *index, *low, *high;
    if (r && r != Py_None && PyArg_ParseTuple(r, "OOOO", &array, &index, &low, &high)
        && PyObject_GetBuffer(array, &p->view, PyBUF_WRITABLE | PyBUF_FORMAT | PyBUF_C_CONTIGUOUS) == 0) {
        const char f = p->view.format ? p->view.format[0] : 0;
        Py_ssize_t item = p->view.itemsize;
        p->format = (f == 'd' && item == 8) ? 'd' : ((f == 'l' || f == 'q') && item == 8) ? 'q'
                  : (f == 'i' && item == 4) ? 'i' : (f == '?' && item == 1) ? '?' : 0;
        Py_ssize_t n = p->view.len / (item ? item : 1);
        p->usable = p->format && (kind != K_REAL || p->format == 'd') && copy_array(index, (void **)&p->index, nvr, sizeof(Py_ssize_t))
                    && (direction == 0 || (copy_array(low, (void **)&p->low, nvr, sizeof(double))
                                           && copy_array(high, (void **)&p->high, nvr, sizeof(double))));
        for (size_t i = 0; p->usable && i < nvr; i++)
            if (p->index[i] < 0 || p->index[i] >= n) p->usable = 0;
    }
    if (PyErr_Occurred()) PyErr_Clear(); /* the checked path reports the problem itself */
    Py_XDECREF(r);
    return p;
}

static Plan *plan_for(Instance *in, int direction, Kind kind, const fmi2ValueReference vr[], size_t nvr)
{
    if (nvr == 0 || !in->slave) return NULL;
    Plan *p = find_plan(in, direction, kind, vr, nvr);
    if (!p) {
        PyGILState_STATE gil = PyGILState_Ensure();
        p = make_plan(in, direction, kind, vr, nvr);
        PyGILState_Release(gil);
    }
    return p && p->usable ? p : NULL;
}

int plan_get(Instance *in, Kind kind, const fmi2ValueReference vr[], size_t nvr, void *value)
{
    Plan *p = plan_for(in, 0, kind, vr, nvr);
    if (!p) return 0;
    const char *data = p->view.buf;
    for (size_t i = 0; i < nvr; i++) {
        Py_ssize_t j = p->index[i];
        if (kind == K_REAL) {
            ((fmi2Real *)value)[i] = ((const double *)data)[j];
        } else {
            long long v = p->format == 'q' ? ((const long long *)data)[j] : p->format == 'i' ? ((const int *)data)[j]
                        : p->format == '?' ? ((const unsigned char *)data)[j] : (long long)((const double *)data)[j];
            if (kind == K_INTEGER) ((fmi2Integer *)value)[i] = (fmi2Integer)v;
            else ((fmi2Boolean *)value)[i] = v ? fmi2True : fmi2False;
        }
    }
    return 1;
}

int plan_set_real(Instance *in, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Plan *p = plan_for(in, 1, K_REAL, vr, nvr);
    if (!p) return 0;
    for (size_t i = 0; i < nvr; i++) /* all checked before any is written: a rejected call changes nothing */
        if (!(value[i] >= p->low[i] && value[i] <= p->high[i]) || value[i] - value[i] != 0.0) return 0;
    double *data = p->view.buf;
    for (size_t i = 0; i < nvr; i++) data[p->index[i]] = value[i];
    return 1;
}
