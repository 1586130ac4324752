/*
 * A minimal FMI 2.0 co-simulation importer in C, for the conformance tests: no Python, no
 * LD_PRELOAD. It dlopens binaries/linux64/<id>.so of an extracted FMU and replays a script:
 *
 *   fmu_host <fmu folder> <model id> <guid> <script file>
 *
 * script: line 1 "n_in vr..."; line 2 "n_out vr..."; then one line per step "t h value...".
 * Prints the outputs after each step as "%.17g" values, one line per step.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define LOAD(name)                                                           \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                      \
    if (!name) { fprintf(stderr, "missing symbol %s\n", #name); return 2; }

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    char text[4096];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    fprintf(stderr, "[%s %d %s] %s\n", instance, (int)status, category, text);
}

static int check(fmi2Status s, const char *what)
{
    if (s > fmi2Warning) {
        fprintf(stderr, "%s failed with status %d\n", what, (int)s);
        return 1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 5) {
        fprintf(stderr, "usage: %s <fmu folder> <model id> <guid> <script>\n", argv[0]);
        return 2;
    }
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2DoStep)
    LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)

    FILE *script = fopen(argv[4], "r");
    if (!script) { perror("script"); return 2; }
    size_t n_in, n_out;
    if (fscanf(script, "%zu", &n_in) != 1) return 2;
    fmi2ValueReference *in_vr = calloc(n_in + 1, sizeof *in_vr);
    fmi2Real *in = calloc(n_in + 1, sizeof *in);
    for (size_t i = 0; i < n_in; i++) if (fscanf(script, "%u", &in_vr[i]) != 1) return 2;
    if (fscanf(script, "%zu", &n_out) != 1) return 2;
    fmi2ValueReference *out_vr = calloc(n_out + 1, sizeof *out_vr);
    fmi2Real *out = calloc(n_out + 1, sizeof *out);
    for (size_t i = 0; i < n_out; i++) if (fscanf(script, "%u", &out_vr[i]) != 1) return 2;

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    fmi2Component c = fmi2Instantiate("c_host", fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2False);
    if (!c) { fprintf(stderr, "fmi2Instantiate returned NULL\n"); return 4; }
    if (check(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment")) return 5;
    if (check(fmi2EnterInitializationMode(c), "fmi2EnterInitializationMode")) return 5;
    if (check(fmi2ExitInitializationMode(c), "fmi2ExitInitializationMode")) return 5;
    double t, h;
    while (fscanf(script, "%lf %lf", &t, &h) == 2) {
        for (size_t i = 0; i < n_in; i++) if (fscanf(script, "%lf", &in[i]) != 1) return 2;
        if (check(fmi2SetReal(c, in_vr, n_in, in), "fmi2SetReal")) return 6;
        if (check(fmi2DoStep(c, t, h, fmi2True), "fmi2DoStep")) return 6;
        if (check(fmi2GetReal(c, out_vr, n_out, out), "fmi2GetReal")) return 6;
        for (size_t i = 0; i < n_out; i++) printf(i ? " %.17g" : "%.17g", out[i]);
        printf("\n");
    }
    fclose(script);
    if (check(fmi2Terminate(c), "fmi2Terminate")) return 7;
    fmi2FreeInstance(c);
    free(in_vr); free(in); free(out_vr); free(out);
    return 0;
}
