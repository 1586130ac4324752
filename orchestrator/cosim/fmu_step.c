/* One co-simulation step of an FMI 2.0 FMU in one call from the master: the copies of the links
 * that feed its inputs, fmi2SetReal of the inputs, fmi2DoStep, then fmi2GetReal / fmi2GetInteger / fmi2GetBoolean of the outputs, each
 * value put at its place in the component's output array (doubles). These are the FMU's own
 * FMI functions, called in the order and with the arguments the master would pass one by one
 * (orchestrator/cosim/fmu_component.py); issuing them from C saves the master about 0.25 us of Python
 * and ctypes per call, four or five calls a step.
 *
 * Compiled on first use by orchestrator/cosim/fmu_step.py; without a C compiler the master makes the
 * same calls through ctypes. */
#include "fmu_step.h"

#define CHECK(status, call)                          \
    do {                                             \
        fmi2Status s_ = (status);                    \
        if (s_ > fmi2Warning) {                      \
            p->failed = (call);                      \
            return s_;                               \
        }                                            \
        if (s_ > worst) worst = s_;                  \
    } while (0)

int fmu_step(StepPlan *p)
{
    fmi2Status worst = fmi2OK;
    for (size_t c = 0; c < p->n_copies; c++)
        for (size_t i = 0; i < p->copies[c].n; i++) p->copies[c].dst[i] = p->copies[c].src[i];
    if (p->n_inputs) CHECK(p->set_real(p->component, p->input_vr, p->n_inputs, p->inputs), CALL_SET_REAL);
    CHECK(p->do_step(p->component, p->t, p->h, fmi2True), CALL_DO_STEP);
    if (p->real.n) {
        CHECK(p->get_real(p->component, p->real.vr, p->real.n, (fmi2Real *)p->real.buffer), CALL_GET_REAL);
        for (size_t i = 0; i < p->real.n; i++) p->out_values[p->real.position[i]] = ((fmi2Real *)p->real.buffer)[i];
    }
    if (p->integer.n) {
        CHECK(p->get_integer(p->component, p->integer.vr, p->integer.n, (fmi2Integer *)p->integer.buffer), CALL_GET_INTEGER);
        for (size_t i = 0; i < p->integer.n; i++)
            p->out_values[p->integer.position[i]] = (double)((fmi2Integer *)p->integer.buffer)[i];
    }
    if (p->boolean.n) {
        CHECK(p->get_boolean(p->component, p->boolean.vr, p->boolean.n, (fmi2Boolean *)p->boolean.buffer), CALL_GET_BOOLEAN);
        for (size_t i = 0; i < p->boolean.n; i++)
            p->out_values[p->boolean.position[i]] = (double)((fmi2Boolean *)p->boolean.buffer)[i];
    }
    return worst;
}
