/* The master's fixed-step loop in C: the steps k0 .. k1-1 of a co-simulation whose every component
 * has a compiled step, with no Python between them. It does what orchestrator/cosim/master.py's
 * Python loop does, in the same order and with the same arithmetic (t = k h), so that both give
 * the same numbers bit for bit:
 *
 * - Jacobi: every component's outputs are first copied into the master's snapshot;
 * - each component in order takes its inputs (runs of consecutive values, then indexed gathers)
 *   and advances; under Jacobi all take their inputs first, then all advance;
 * - an FMU advances through fmu_step (its plan's own copies, fmi2SetReal, fmi2DoStep, the gets);
 *   a signal block through its numba-compiled kernel step (fmu_runtime/native.py's signature);
 * - after step k, when k is a multiple of log_every, the log's row [k, t, 0, outputs ...] is
 *   written into the row buffer.
 *
 * It returns the step to go on from: k1, or earlier when the row buffer is full (the caller hands
 * the rows to the log and calls again) or a component failed (failed_entry >= 0; that step is
 * not counted and its row not written; the caller reports the failure, as the Python loop would
 * have raised it).
 *
 * Compiled with fmu_step.c into one library by orchestrator/cosim/fmu_step.py; its structures are
 * mirrored by orchestrator/cosim/master_loop.py. */
#include <stdint.h>

#include "fmu_step.h"

typedef int64_t KernelStep(int64_t *table, double t, double h);

enum { ENTRY_FMU = 0, ENTRY_KERNEL = 1 };
enum { KERNEL_DONE = 1 }; /* fmu_runtime.native.DONE */

typedef struct {
    double *dst;
    const intptr_t *dst_index;
    const double *src;
    const intptr_t *src_index;
    size_t n;
} Gather;

typedef struct {
    size_t column; /* where in a row the values go */
    const double *src;
    size_t n;
} RowCopy;

typedef struct {
    int kind;
    size_t n_copies;
    const Copy *copies; /* the master's copies of the links that feed it (not an FMU's own) */
    size_t n_gathers;
    const Gather *gathers;
    StepPlan *fmu;      /* ENTRY_FMU */
    KernelStep *kernel; /* ENTRY_KERNEL */
    int64_t *table;
} Entry;

typedef struct {
    size_t n_entries;
    const Entry *entries; /* in the scenario's order */
    int jacobi;
    size_t n_snapshots;
    const Copy *snapshots; /* Jacobi: out_values -> the master's snapshot */
    double h;
    double *rows; /* the log's row buffer (NULL: no log), capacity rows of width doubles */
    size_t width, capacity, used;
    size_t n_row_copies;
    const RowCopy *row_copies;
    int64_t log_every;
    /* out: the failure that stopped the loop */
    int64_t failed_entry; /* -1: none */
    int64_t status;       /* the FMU's fmi2Status, or the kernel step's return value */
    int failed_call;      /* an FMU's CALL_ */
} MasterPlan;

static void take_inputs(const Entry *e)
{
    for (size_t c = 0; c < e->n_copies; c++)
        for (size_t i = 0; i < e->copies[c].n; i++) e->copies[c].dst[i] = e->copies[c].src[i];
    for (size_t g = 0; g < e->n_gathers; g++) {
        const Gather *x = &e->gathers[g];
        for (size_t i = 0; i < x->n; i++) x->dst[x->dst_index[i]] = x->src[x->src_index[i]];
    }
}

static int advance(MasterPlan *p, size_t index, double t)
{
    const Entry *e = &p->entries[index];
    if (e->kind == ENTRY_FMU) {
        e->fmu->t = t;
        e->fmu->h = p->h;
        int s = fmu_step(e->fmu);
        if (s > fmi2Warning) {
            p->failed_entry = (int64_t)index;
            p->status = s;
            p->failed_call = e->fmu->failed;
            return 0;
        }
        return 1;
    }
    int64_t r = e->kernel(e->table, t, p->h);
    if (r != KERNEL_DONE) {
        p->failed_entry = (int64_t)index;
        p->status = r;
        return 0;
    }
    return 1;
}

int64_t master_run(MasterPlan *p, int64_t k0, int64_t k1)
{
    p->failed_entry = -1;
    for (int64_t k = k0; k < k1; k++) {
        double t = (double)k * p->h;
        if (p->jacobi) {
            for (size_t c = 0; c < p->n_snapshots; c++)
                for (size_t i = 0; i < p->snapshots[c].n; i++)
                    p->snapshots[c].dst[i] = p->snapshots[c].src[i];
            for (size_t j = 0; j < p->n_entries; j++) take_inputs(&p->entries[j]);
            for (size_t j = 0; j < p->n_entries; j++)
                if (!advance(p, j, t)) return k;
        } else {
            for (size_t j = 0; j < p->n_entries; j++) {
                take_inputs(&p->entries[j]);
                if (!advance(p, j, t)) return k;
            }
        }
        if (p->rows != NULL && k % p->log_every == 0) {
            double *row = p->rows + p->used * p->width;
            row[0] = (double)k;
            row[1] = t;
            row[2] = 0.0;
            for (size_t c = 0; c < p->n_row_copies; c++)
                for (size_t i = 0; i < p->row_copies[c].n; i++)
                    row[p->row_copies[c].column + i] = p->row_copies[c].src[i];
            if (++p->used == p->capacity) return k + 1;
        }
    }
    return k1;
}
