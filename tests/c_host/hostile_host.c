/*
 * A small C FMI 2.0 co-simulation host for the loader's hostile tests: what a C host may
 * legally do that a Python host never does.
 *
 *   hostile_host threads MODEL_A DIR_A MODEL_B DIR_B   two threads instantiate two FMUs at
 *                                                      the same moment (no Python yet)
 *   hostile_host stack KIB MODEL DIR                   the first instantiation from a thread
 *                                                      whose stack is KIB KiB
 *   hostile_host uri MODEL DIR URI                     fmi2Instantiate with this resource
 *                                                      location ("NULL": a NULL pointer)
 *   hostile_host guid MODEL DIR GUID                   fmi2Instantiate with this GUID
 *
 * DIR is an extracted FMU. Each instance that instantiates is set up, initialized, steps
 * 10 times by 1 ms and prints "OK <instance> ...". Every logger message is
 * printed as "LOG <instance> <status> <category>: <text>"; a NULL instance name, category
 * or message aborts the host, as a host that turns them into std::string does
 * (OMSimulator). Exit status: 0 every instance ran, 2 an fmi2Instantiate returned NULL,
 * 1 anything else; a crash is a signal.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* Component;
typedef struct {
    void (*logger)(void*, const char*, int, const char*, const char*, ...);
    void* (*allocate)(size_t, size_t);
    void (*free)(void*);
    void* step_finished;
    void* environment;
} Callbacks;

typedef struct {
    const char* model;
    const char* dir;
    const char* name;
    const char* uri;   /* NULL: file://DIR/resources */
    int null_uri;      /* pass a NULL resource location */
    const char* guid;  /* NULL: the one of DIR/modelDescription.xml */
    pthread_barrier_t* barrier;
    int rc;
} Job;

static void logger(void* env, const char* instance, int status, const char* category,
                   const char* message, ...) {
    (void)env;
    if (instance == NULL || category == NULL || message == NULL) {
        printf("ABORT a NULL %s in a logger call\n",
               instance == NULL ? "instance name" : category == NULL ? "category" : "message");
        fflush(stdout);
        abort();
    }
    va_list ap;
    va_start(ap, message);
    char text[8192];
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    printf("LOG %s %d %s: %s\n", instance, status, category, text);
    fflush(stdout);
}

static int guid_of(const char* dir, char* out, size_t size) {
    char path[4096];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE* f = fopen(path, "r");
    if (!f) return -1;
    char* xml = malloc(1 << 20);
    size_t n = xml ? fread(xml, 1, (1 << 20) - 1, f) : 0;
    fclose(f);
    if (!xml) return -1;
    xml[n] = '\0';
    char* g = strstr(xml, "guid=\"");
    char* end = g ? strchr(g + 6, '"') : NULL;
    int rc = -1;
    if (end && (size_t)(end - g - 6) < size) {
        memcpy(out, g + 6, (size_t)(end - g - 6));
        out[end - g - 6] = '\0';
        rc = 0;
    }
    free(xml);
    return rc;
}

#define SYM(var, name) (*(void**)(&(var)) = dlsym(lib, name))

static int run(Job* j) {
    static Callbacks cb = {logger, calloc, free, NULL, NULL};
    Component (*instantiate)(const char*, int, const char*, const char*, const Callbacks*,
                             int, int);
    int (*setup)(Component, int, double, double, int, double);
    int (*enter)(Component), (*exit_init)(Component), (*terminate)(Component);
    int (*step)(Component, double, double, int);
    void (*free_instance)(Component);
    char path[4096], guid[256], resources[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", j->dir, j->model);
    void* lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { printf("ERR dlopen %s\n", dlerror()); return 1; }
    if (!SYM(instantiate, "fmi2Instantiate") || !SYM(setup, "fmi2SetupExperiment")
        || !SYM(enter, "fmi2EnterInitializationMode")
        || !SYM(exit_init, "fmi2ExitInitializationMode") || !SYM(step, "fmi2DoStep")
        || !SYM(terminate, "fmi2Terminate")
        || !SYM(free_instance, "fmi2FreeInstance")) {
        printf("ERR %s lacks an FMI function\n", path);
        return 1;
    }
    if (j->guid) snprintf(guid, sizeof guid, "%s", j->guid);
    else if (guid_of(j->dir, guid, sizeof guid) != 0) {
        printf("ERR no GUID in %s\n", j->dir);
        return 1;
    }
    snprintf(resources, sizeof resources, "file://%s/resources", j->dir);
    const char* uri = j->null_uri ? NULL : j->uri ? j->uri : resources;
    if (j->barrier) pthread_barrier_wait(j->barrier);
    Component c = instantiate(j->name, 1, guid, uri, &cb, 0, 0);
    if (!c) { printf("NULL %s\n", j->name); fflush(stdout); return 2; }
    if (setup(c, 0, 0.0, 0.0, 0, 0.0) || enter(c) || exit_init(c)) {
        printf("ERR %s initialization\n", j->name);
        return 1;
    }
    double t = 0.0;
    for (int i = 0; i < 10; ++i, t += 1e-3)
        if (step(c, t, 1e-3, 1) != 0) { printf("ERR %s step\n", j->name); return 1; }
    printf("OK %s stepped to %g s\n", j->name, t);
    fflush(stdout);
    terminate(c);
    free_instance(c);
    return 0;
}

static void* thread_main(void* arg) {
    Job* j = arg;
    j->rc = run(j);
    return NULL;
}

/* Run the jobs, each in a thread of stack_kib KiB (0: the default); the worst status. */
static int in_threads(Job* jobs, int n, size_t stack_kib) {
    pthread_t th[2];
    pthread_attr_t attr;
    pthread_attr_init(&attr);
    if (stack_kib && pthread_attr_setstacksize(&attr, stack_kib * 1024) != 0) {
        printf("ERR stack size %zu KiB refused\n", stack_kib);
        return 1;
    }
    for (int i = 0; i < n; ++i)
        if (pthread_create(&th[i], &attr, thread_main, &jobs[i]) != 0) {
            printf("ERR pthread_create\n");
            return 1;
        }
    int rc = 0;
    for (int i = 0; i < n; ++i) {
        pthread_join(th[i], NULL);
        if (jobs[i].rc == 1 || (jobs[i].rc == 2 && rc == 0)) rc = jobs[i].rc;
    }
    return rc;
}

int main(int argc, char** argv) {
    setvbuf(stdout, NULL, _IOLBF, 0);
    const char* mode = argc > 1 ? argv[1] : "";
    if (strcmp(mode, "threads") == 0 && argc == 6) {
        pthread_barrier_t barrier;
        pthread_barrier_init(&barrier, NULL, 2);
        Job jobs[2] = {{argv[2], argv[3], "first", NULL, 0, NULL, &barrier, 0},
                       {argv[4], argv[5], "second", NULL, 0, NULL, &barrier, 0}};
        return in_threads(jobs, 2, 0);
    }
    if (strcmp(mode, "stack") == 0 && argc == 5) {
        Job job = {argv[3], argv[4], "small-stack", NULL, 0, NULL, NULL, 0};
        return in_threads(&job, 1, strtoul(argv[2], NULL, 10));
    }
    if (strcmp(mode, "uri") == 0 && argc == 5) {
        Job job = {argv[2], argv[3], "uri", argv[4], strcmp(argv[4], "NULL") == 0, NULL,
                   NULL, 0};
        return run(&job);
    }
    if (strcmp(mode, "guid") == 0 && argc == 5) {
        Job job = {argv[2], argv[3], "guid", NULL, 0, argv[4], NULL, 0};
        return run(&job);
    }
    fprintf(stderr, "usage: %s threads MODEL_A DIR_A MODEL_B DIR_B | stack KIB MODEL DIR | "
            "uri MODEL DIR URI | guid MODEL DIR GUID\n", argv[0]);
    return 1;
}
