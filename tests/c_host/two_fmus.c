/*
 * A minimal C FMI 2.0 co-simulation host for the loader tests: two extracted FMUs in one
 * process, the second loaded only after the first has stepped (and, with --delete-first,
 * after the first FMU's folder was deleted, as a host that cleans up early does).
 *
 *   two_fmus [--delete-first] MODEL_A DIR_A VR_A MODEL_B DIR_B VR_B
 *
 * Each FMU: dlopen DIR/binaries/linux64/MODEL.so, fmi2Instantiate (GUID from
 * DIR/modelDescription.xml), setup, initialization, 10 steps of 1 ms; the first FMU steps
 * 10 more after the second. Every message of the FMI logger is printed as
 * "LOG <instance> <status> <category>: <text>", and the Real of value reference VR after
 * each FMU's steps as "OUT <instance> <value>", the wall time of each fmi2Instantiate as
 * "TIME <instance> <seconds>". Exit status: 0 both ran, 2 the second FMU's fmi2Instantiate
 * returned NULL (the first still stepped after it), 1 anything else.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <ftw.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

typedef void* Component;
typedef unsigned int ValueReference;
typedef struct {
    void (*logger)(void*, const char*, int, const char*, const char*, ...);
    void* (*allocate)(size_t, size_t);
    void (*free)(void*);
    void* step_finished;
    void* environment;
} Callbacks;

typedef struct {
    void* lib;
    Component c;
    const char* name;
    Component (*instantiate)(const char*, int, const char*, const char*, const Callbacks*,
                             int, int);
    int (*setup)(Component, int, double, double, int, double);
    int (*enter)(Component);
    int (*exit_init)(Component);
    int (*step)(Component, double, double, int);
    int (*get_real)(Component, const ValueReference*, size_t, double*);
    int (*terminate)(Component);
    void (*free_instance)(Component);
    double t;
    ValueReference vr;
} Fmu;

static void logger(void* env, const char* instance, int status, const char* category,
                   const char* message, ...) {
    (void)env;
    va_list ap;
    va_start(ap, message);
    printf("LOG %s %d %s: ", instance, status, category ? category : "");
    vprintf(message, ap);
    printf("\n");
    fflush(stdout);
    va_end(ap);
}

static int guid_of(const char* dir, char* out, size_t size) {
    char path[4096];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE* f = fopen(path, "r");
    if (!f) return -1;
    static char xml[1 << 20];
    size_t n = fread(xml, 1, sizeof xml - 1, f);
    fclose(f);
    xml[n] = '\0';
    char* g = strstr(xml, "guid=\"");
    if (!g) return -1;
    g += 6;
    char* end = strchr(g, '"');
    if (!end || (size_t)(end - g) >= size) return -1;
    memcpy(out, g, (size_t)(end - g));
    out[end - g] = '\0';
    return 0;
}

#define SYM(f, field, name) (*(void**)(&(f)->field) = dlsym((f)->lib, name))

/* 0: instantiated and stepped; 2: fmi2Instantiate returned NULL; 1: other failure */
static int start(Fmu* f, const char* model, const char* dir, const char* name) {
    static Callbacks cb = {logger, calloc, free, NULL, NULL};
    char path[4096], guid[256], resources[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    f->name = name;
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) { printf("ERR dlopen %s\n", dlerror()); return 1; }
    if (!SYM(f, instantiate, "fmi2Instantiate") || !SYM(f, setup, "fmi2SetupExperiment")
        || !SYM(f, enter, "fmi2EnterInitializationMode")
        || !SYM(f, exit_init, "fmi2ExitInitializationMode") || !SYM(f, step, "fmi2DoStep")
        || !SYM(f, get_real, "fmi2GetReal") || !SYM(f, terminate, "fmi2Terminate")
        || !SYM(f, free_instance, "fmi2FreeInstance")) {
        printf("ERR %s lacks an FMI function\n", path);
        return 1;
    }
    if (guid_of(dir, guid, sizeof guid) != 0) { printf("ERR no GUID in %s\n", dir); return 1; }
    snprintf(resources, sizeof resources, "file://%s/resources", dir);
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    f->c = f->instantiate(name, 1, guid, resources, &cb, 0, 0);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("TIME %s %.6f\n", name, (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec));
    if (!f->c) { printf("NULL %s\n", name); return 2; }
    if (f->setup(f->c, 0, 0.0, 0.0, 0, 0.0) || f->enter(f->c) || f->exit_init(f->c)) {
        printf("ERR %s initialization\n", name);
        return 1;
    }
    return 0;
}

static int steps(Fmu* f, int n) {
    for (int i = 0; i < n; ++i, f->t += 1e-3)
        if (f->step(f->c, f->t, 1e-3, 1) != 0) { printf("ERR %s step\n", f->name); return 1; }
    double y = 0;
    if (f->get_real(f->c, &f->vr, 1, &y) != 0) { printf("ERR %s get\n", f->name); return 1; }
    printf("OUT %s %.17g\n", f->name, y);
    fflush(stdout);
    return 0;
}

static int remove_one(const char* path, const struct stat* st, int flag, struct FTW* ftw) {
    (void)st; (void)ftw;
    return flag == FTW_DP ? rmdir(path) : unlink(path);
}

int main(int argc, char** argv) {
    int del = argc > 1 && strcmp(argv[1], "--delete-first") == 0;
    if (argc != 7 + del) {
        fprintf(stderr, "usage: %s [--delete-first] MODEL_A DIR_A VR_A MODEL_B DIR_B VR_B\n",
                argv[0]);
        return 1;
    }
    char** a = argv + 1 + del;
    Fmu first = {0}, second = {0};
    first.vr = (ValueReference)strtoul(a[2], NULL, 10);
    second.vr = (ValueReference)strtoul(a[5], NULL, 10);
    int rc = start(&first, a[0], a[1], "first");
    if (rc != 0 || steps(&first, 10) != 0) return 1;
    if (del && nftw(a[1], remove_one, 16, FTW_DEPTH | FTW_PHYS) != 0) {
        printf("ERR cannot delete %s\n", a[1]);
        return 1;
    }
    int second_rc = start(&second, a[3], a[4], "second");
    if (second_rc == 1 || (second_rc == 0 && steps(&second, 10) != 0)) return 1;
    if (steps(&first, 10) != 0) return 1;  /* the first FMU is unharmed */
    first.terminate(first.c);
    first.free_instance(first.c);
    if (second_rc == 0) {
        second.terminate(second.c);
        second.free_instance(second.c);
    }
    return second_rc;
}
