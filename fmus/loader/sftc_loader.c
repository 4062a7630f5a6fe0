/*
 * semiactive-ftc FMU loader: the binaries/linux64/<modelIdentifier>.so of every FMU.
 *
 * pythonfmu's library (shipped beside this one as <modelIdentifier>.pythonfmu.so) needs
 * the Python C API in the process but does not link libpython, so a host that knows
 * nothing about Python fails to load it ("undefined symbol: _Py_NoneStruct"). This library
 * exports the fmi2* functions and, at the first fmi2Instantiate:
 *
 *  1. uses the Python runtime already in the process if there is one: Py_IsInitialized
 *     found in the global scope (a shared-libpython host, a statically linked interpreter
 *     that exports the C API, a host started with LD_PRELOAD), or a libpython loaded
 *     privately (RTLD_LOCAL) by the host, promoted to the global scope; never a second one;
 *  2. otherwise loads the libpython recorded at build time (python-runtime.txt beside this
 *     file) with RTLD_GLOBAL; a portable FMU (bundled=python in python-runtime.txt) carries
 *     its runtime in python/ beside this file: it is copied once into a per-user cache
 *     folder named after its digest (so no FMU depends on another FMU's folder) and loaded
 *     from there;
 *  3. initializes that interpreter if nobody has (home and site-packages recorded at build
 *     time unless PYTHONHOME is set; a bundled runtime isolated from PYTHONHOME,
 *     PYTHONPATH and the user's site-packages; no signal handlers: the host owns them),
 *     checks that numpy imports, and only then loads pythonfmu's library and forwards
 *     every call. A portable FMU refuses a process whose Python is another portable FMU's
 *     different runtime (two runtimes in one process abort it).
 *
 * Anything missing is one message through the FMI logger and on stderr, and
 * fmi2Instantiate returns NULL: a non-fatal failure, never a crash.
 *
 * Status mapping (pythonfmu can return only OK, Discard or Fatal):
 *  - a message the FMU logs with status fmi2Error and category "logFmiCallError" makes the
 *    current call return fmi2Error (fmus/slaves/reporting.py: for calls that must fail:
 *    unknown value reference, wrong state, wrong communication point, bad FMU state);
 *  - fmi2Fatal from pythonfmu (a Python exception escaped a callback) is returned as
 *    fmi2Error with a log line. pythonfmu has then released the instance's Python objects
 *    (cleanPyObject in handle_py_exception) without forgetting them: any further call, and
 *    its fmi2FreeInstance, would use freed memory. So the instance is marked lost: every
 *    later call returns fmi2Error, and fmi2FreeInstance frees only this library's part
 *    (pythonfmu's C++ object is leaked on purpose, rather than crash the host).
 *  - fmi2DeSerializeFMUstate: the FMU's Python code never raises on malformed bytes but
 *    returns a dict {"__malformed__": reason}; this library recognises it, logs the
 *    reason, frees it and returns fmi2Error.
 * pythonfmu only logs when debug logging is on, so it always gets loggingOn = true and
 * this library filters: messages of status warning and above always reach the host,
 * others only with the host's loggingOn (and categories, if it set any).
 */
#define _GNU_SOURCE
#include <Python.h>

#include <dirent.h>
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <ftw.h>
#include <limits.h>
#include <link.h>
#include <math.h>
#include <pthread.h>
#include <pwd.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

/* ---- the FMI 2.0 types this library needs (as the FMI 2.0 standard defines them) ---- */
typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
#define fmi2True 1
#define fmi2False 0
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum {
    fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated
} fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status,
                                   fmi2String, fmi2String, ...);
typedef void* (*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void*);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define FAIL_CATEGORY "logFmiCallError"
#define MSG_MAX 4096

/* ---- the real (pythonfmu) library --------------------------------------------------- */
typedef struct {
    void* handle;
    fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                 const fmi2CallbackFunctions*, fmi2Boolean, fmi2Boolean);
    void (*FreeInstance)(fmi2Component);
    fmi2Status (*SetDebugLogging)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
    fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                                  fmi2Real);
    fmi2Status (*EnterInitializationMode)(fmi2Component);
    fmi2Status (*ExitInitializationMode)(fmi2Component);
    fmi2Status (*Terminate)(fmi2Component);
    fmi2Status (*Reset)(fmi2Component);
    fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
    fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
    fmi2Status (*GetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[]);
    fmi2Status (*GetString)(fmi2Component, const fmi2ValueReference[], size_t, fmi2String[]);
    fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
    fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference[], size_t,
                             const fmi2Integer[]);
    fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference[], size_t,
                             const fmi2Boolean[]);
    fmi2Status (*SetString)(fmi2Component, const fmi2ValueReference[], size_t,
                            const fmi2String[]);
    fmi2Status (*GetFMUstate)(fmi2Component, fmi2FMUstate*);
    fmi2Status (*SetFMUstate)(fmi2Component, fmi2FMUstate);
    fmi2Status (*FreeFMUstate)(fmi2Component, fmi2FMUstate*);
    fmi2Status (*SerializedFMUstateSize)(fmi2Component, fmi2FMUstate, size_t*);
    fmi2Status (*SerializeFMUstate)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
    fmi2Status (*DeSerializeFMUstate)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate*);
    fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    fmi2Status (*GetStatus)(fmi2Component, const fmi2StatusKind, fmi2Status*);
    fmi2Status (*GetRealStatus)(fmi2Component, const fmi2StatusKind, fmi2Real*);
    fmi2Status (*GetIntegerStatus)(fmi2Component, const fmi2StatusKind, fmi2Integer*);
    fmi2Status (*GetBooleanStatus)(fmi2Component, const fmi2StatusKind, fmi2Boolean*);
    fmi2Status (*GetStringStatus)(fmi2Component, const fmi2StatusKind, fmi2String*);
} RealApi;

static RealApi real;
static int loaded = 0; /* 1: ready, -1: failed (message in load_error) */
static char load_error[MSG_MAX];
static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;

/* ---- one instance ------------------------------------------------------------------- */
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;   /* the host's callbacks */
    fmi2CallbackFunctions mine;   /* what pythonfmu gets (it keeps the pointer) */
    char* name;
    int logging_on;               /* the host's loggingOn */
    size_t n_categories;
    char** categories;
    int failed;                   /* the FMU logged a FAIL_CATEGORY error in this call */
    int lost;                     /* pythonfmu returned fmi2Fatal: its objects are gone */
    struct Fast* fast;            /* the fast path of fmi2GetReal / fmi2SetReal, or NULL */
    double last_time;             /* fmi2LastSuccessfulTime (NaN before the first step) */
    int terminated;               /* fmi2Terminated: a step was discarded */
} Instance;

/* A message as a printf format without arguments: '%' doubled. */
static void literal(char* out, size_t size, const char* msg) {
    size_t j = 0;
    for (size_t i = 0; msg && msg[i] && j + 2 < size; ++i) {
        if (msg[i] == '%') out[j++] = '%';
        out[j++] = msg[i];
    }
    out[j] = '\0';
}

static int category_enabled(const Instance* in, const char* category) {
    if (!in->logging_on) return 0;
    if (in->n_categories == 0) return 1;
    for (size_t i = 0; i < in->n_categories; ++i)
        if (category && strcmp(in->categories[i], category) == 0) return 1;
    return 0;
}

static void to_host(const Instance* in, fmi2Status status, const char* category,
                    const char* msg) {
    if (in->host.logger == NULL) return;
    if (status < fmi2Warning && !category_enabled(in, category)) return;
    char buf[MSG_MAX];
    literal(buf, sizeof buf, msg);
    in->host.logger(in->host.componentEnvironment, in->name, status, category, buf);
}

/* The logger pythonfmu calls (componentEnvironment = our Instance). */
static void inner_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                         fmi2String category, fmi2String message, ...) {
    (void)name;
    Instance* in = (Instance*)env;
    if (in == NULL) return;
    if (status >= fmi2Error && category && strcmp(category, FAIL_CATEGORY) == 0)
        in->failed = 1;
    /* pythonfmu logs a Python exception with a NULL category; a host may not take NULL
     * (OMSimulator makes a std::string of it and aborts): the FMI standard's names */
    if (category == NULL)
        category = status >= fmi2Error ? "logStatusError"
                   : status == fmi2Warning ? "logStatusWarning" : "logAll";
    if (message == NULL) message = "";
    /* never fmi2Fatal: finish() returns fmi2Error for what pythonfmu calls fatal */
    to_host(in, status == fmi2Fatal ? fmi2Error : status, category, message);
}

static void say(const Instance* in, fmi2Status status, const char* category,
                const char* fmt, ...) {
    char buf[MSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    to_host(in, status, category, buf);
}

/* ---- finding and starting Python ---------------------------------------------------- */
typedef struct {
    char libpython[PATH_MAX];
    char home[PATH_MAX];
    char version[32];
    char executable[PATH_MAX];    /* the Python that built the FMU (for messages) */
    char sitepackages[16][PATH_MAX];
    int n_site;
    int bundled;                  /* a portable FMU: the runtime is in python/ beside us */
    char digest[80];              /* the bundled runtime's digest */
    char preload[8][PATH_MAX];    /* its libraries to load first (relative to its folder) */
    int n_preload;
    char paths[8][PATH_MAX];      /* its sys.path (relative to its folder) */
    int n_paths;
} RuntimeConfig;

/* What a user of an FMU built elsewhere can do on their own machine. */
#define RUNTIME_HELP                                                                       \
    "To run it on this machine, install a Python 3.11 with a shared libpython and numpy "   \
    "(Debian/Ubuntu: apt-get install libpython3.11 python3.11-venv; python3.11 -m venv "    \
    "~/fmu-python; ~/fmu-python/bin/pip install numpy) and start the host with that "       \
    "Python's libpython preloaded, its home and its site-packages, e.g. "                   \
    "LD_PRELOAD=/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0 PYTHONHOME=/usr "            \
    "PYTHONPATH=$HOME/fmu-python/lib/python3.11/site-packages fmusim ... this.fmu; or use " \
    "the portable build of this FMU (`semiactive-ftc build --portable`), which carries its " \
    "own Python and numpy"

static char self_dir[PATH_MAX];
static char self_stem[PATH_MAX];

static int locate_self(void) {
    Dl_info info;
    if (!dladdr((void*)&locate_self, &info) || info.dli_fname == NULL) return -1;
    char path[PATH_MAX];
    if (realpath(info.dli_fname, path) == NULL) snprintf(path, sizeof path, "%s", info.dli_fname);
    char* slash = strrchr(path, '/');
    if (slash == NULL) return -1;
    *slash = '\0';
    snprintf(self_dir, sizeof self_dir, "%s", path);
    snprintf(self_stem, sizeof self_stem, "%s", slash + 1);
    char* dot = strstr(self_stem, ".so");
    if (dot) *dot = '\0';
    return 0;
}

static int read_config(RuntimeConfig* cfg, char* err, size_t errsize) {
    memset(cfg, 0, sizeof *cfg);
    char path[PATH_MAX + 32];
    snprintf(path, sizeof path, "%s/python-runtime.txt", self_dir);
    FILE* f = fopen(path, "r");
    if (f == NULL) {
        snprintf(err, errsize, "cannot read %s (%s): the FMU is incomplete; rebuild it with "
                 "`semiactive-ftc build --force`", path, strerror(errno));
        return -1;
    }
    char line[PATH_MAX + 64];
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = '\0';
        char* eq = strchr(line, '=');
        if (line[0] == '#' || eq == NULL) continue;
        *eq = '\0';
        const char* key = line;
        const char* value = eq + 1;
        if (strcmp(key, "libpython") == 0)
            snprintf(cfg->libpython, sizeof cfg->libpython, "%s", value);
        else if (strcmp(key, "home") == 0)
            snprintf(cfg->home, sizeof cfg->home, "%s", value);
        else if (strcmp(key, "executable") == 0)
            snprintf(cfg->executable, sizeof cfg->executable, "%s", value);
        else if (strcmp(key, "version") == 0)
            snprintf(cfg->version, sizeof cfg->version, "%s", value);
        else if (strcmp(key, "sitepackages") == 0 && cfg->n_site < 16)
            snprintf(cfg->sitepackages[cfg->n_site++], PATH_MAX, "%s", value);
        else if (strcmp(key, "bundled") == 0)
            cfg->bundled = strcmp(value, "python") == 0;
        else if (strcmp(key, "digest") == 0)
            snprintf(cfg->digest, sizeof cfg->digest, "%s", value);
        else if (strcmp(key, "preload") == 0 && cfg->n_preload < 8)
            snprintf(cfg->preload[cfg->n_preload++], PATH_MAX, "%s", value);
        else if (strcmp(key, "path") == 0 && cfg->n_paths < 8)
            snprintf(cfg->paths[cfg->n_paths++], PATH_MAX, "%s", value);
    }
    fclose(f);
    if (cfg->bundled) {
        if (!cfg->version[0] || !cfg->libpython[0] || strlen(cfg->digest) < 16
            || strspn(cfg->digest, "0123456789abcdef") != strlen(cfg->digest)) {
            snprintf(err, errsize, "%s lacks version=, libpython= or a digest= of hex digits: "
                     "rebuild the FMU with `semiactive-ftc build --portable --force`", path);
            return -1;
        }
        return 0;
    }
    if (!cfg->home[0] || !cfg->version[0]) {
        snprintf(err, errsize, "%s lacks home= or version=: rebuild the FMU with "
                 "`semiactive-ftc build --force`", path);
        return -1;
    }
    return 0;
}

/* ---- a portable FMU's runtime, copied once into a per-user cache ----------------------- */
static int mkdirs(const char* path, mode_t mode) {
    char buf[PATH_MAX];
    snprintf(buf, sizeof buf, "%s", path);
    for (char* p = buf + 1; *p; ++p) {
        if (*p != '/') continue;
        *p = '\0';
        if (mkdir(buf, mode) != 0 && errno != EEXIST) return -1;
        *p = '/';
    }
    return mkdir(buf, mode) != 0 && errno != EEXIST ? -1 : 0;
}

/* A copy, not a hard link: a host that later extracts another FMU over the same folder
 * rewrites its files in place, which would change the cached runtime under its users. */
static int copy_file(const char* src, const char* dst, mode_t mode) {
    int in = open(src, O_RDONLY | O_CLOEXEC);
    if (in < 0) return -1;
    int out = open(dst, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, mode & 0777);
    if (out < 0) { close(in); return -1; }
    static char buf[1 << 16];  /* not on the stack: a host thread's may be small */
    ssize_t n;
    int rc = 0;
    while ((n = read(in, buf, sizeof buf)) > 0) {
        for (ssize_t done = 0; done < n;) {
            ssize_t w = write(out, buf + done, (size_t)(n - done));
            if (w < 0) { if (errno == EINTR) continue; rc = -1; break; }
            done += w;
        }
        if (rc) break;
    }
    if (n < 0) rc = -1;
    int saved = errno;
    close(in);
    if (close(out) != 0) rc = -1;
    errno = saved;
    return rc;
}

/* Copy the tree src into dst (which must not exist); on failure the failing path is in
 * where. */
static int copy_tree(const char* src, const char* dst, char* where, size_t wsize) {
    if (mkdir(dst, 0755) != 0) { snprintf(where, wsize, "%s", dst); return -1; }
    DIR* d = opendir(src);
    if (d == NULL) { snprintf(where, wsize, "%s", src); return -1; }
    struct dirent* e;
    int rc = 0;
    while (rc == 0 && (e = readdir(d)) != NULL) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) continue;
        char s[PATH_MAX], t[PATH_MAX];
        if (snprintf(s, sizeof s, "%s/%s", src, e->d_name) >= (int)sizeof s
            || snprintf(t, sizeof t, "%s/%s", dst, e->d_name) >= (int)sizeof t) {
            errno = ENAMETOOLONG;
            snprintf(where, wsize, "%s", src);
            rc = -1;
            break;
        }
        struct stat st;
        if (stat(s, &st) != 0) { snprintf(where, wsize, "%s", s); rc = -1; break; }
        if (S_ISDIR(st.st_mode)) rc = copy_tree(s, t, where, wsize);
        else if (copy_file(s, t, st.st_mode) != 0) { snprintf(where, wsize, "%s", t); rc = -1; }
    }
    int saved = errno;
    closedir(d);
    errno = saved;
    return rc;
}

static int remove_one(const char* path, const struct stat* st, int flag, struct FTW* ftw) {
    (void)st; (void)ftw;
    return flag == FTW_DP ? rmdir(path) : unlink(path);
}

/* The per-user cache folder of the runtimes: $XDG_CACHE_HOME or ~/.cache. */
static int cache_root(char* out, size_t size) {
    const char* xdg = getenv("XDG_CACHE_HOME");
    if (xdg && xdg[0] == '/') {
        snprintf(out, size, "%s/semiactive-ftc", xdg);
        return 0;
    }
    const char* home = getenv("HOME");
    if (!(home && home[0] == '/')) {
        struct passwd* pw = getpwuid(getuid());
        home = pw ? pw->pw_dir : NULL;
    }
    if (!(home && home[0] == '/')) return -1;
    snprintf(out, size, "%s/.cache/semiactive-ftc", home);
    return 0;
}

/* cfg->home := the cache folder holding this FMU's bundled runtime (copied there now if
 * it is not yet), cfg->libpython := its libpython. */
static int bundled_runtime(RuntimeConfig* cfg, char* err, size_t errsize) {
    char root[PATH_MAX], final[PATH_MAX], marker[PATH_MAX + 16], src[PATH_MAX + 16];
    if (cache_root(root, sizeof root) != 0) {
        snprintf(err, errsize, "this portable FMU copies its Python runtime into a per-user "
                 "cache, but neither XDG_CACHE_HOME nor HOME names a folder: set one of them");
        return -1;
    }
    snprintf(final, sizeof final, "%s/python-%s", root, cfg->digest);
    snprintf(marker, sizeof marker, "%s/.complete", final);
    snprintf(src, sizeof src, "%s/python", self_dir);
    if (access(marker, R_OK) != 0) {
        if (access(src, R_OK) != 0) {
            snprintf(err, errsize, "this portable FMU's Python runtime is missing (%s: %s): "
                     "the FMU is incomplete; extract it again or rebuild it with "
                     "`semiactive-ftc build --portable --force`", src, strerror(errno));
            return -1;
        }
        char tmp[PATH_MAX + 64], where[PATH_MAX] = "";
        snprintf(tmp, sizeof tmp, "%s.%ld.partial", final, (long)getpid());
        if (mkdirs(root, 0700) != 0 || copy_tree(src, tmp, where, sizeof where) != 0) {
            int saved = errno;
            nftw(tmp, remove_one, 16, FTW_DEPTH | FTW_PHYS);
            snprintf(err, errsize, "cannot copy this portable FMU's Python runtime into the "
                     "cache %s (%s: %s): set XDG_CACHE_HOME to a writable folder", root,
                     where[0] ? where : root, strerror(saved));
            return -1;
        }
        char tmp_marker[PATH_MAX + 80];
        snprintf(tmp_marker, sizeof tmp_marker, "%s/.complete", tmp);
        FILE* m = fopen(tmp_marker, "w");
        if (m) { fprintf(m, "%s\n", cfg->digest); fclose(m); }
        if (rename(tmp, final) != 0) {  /* another process was first: use its copy */
            int saved = errno;
            nftw(tmp, remove_one, 16, FTW_DEPTH | FTW_PHYS);
            if (access(marker, R_OK) != 0) {
                snprintf(err, errsize, "cannot move this portable FMU's Python runtime into "
                         "%s (%s); remove that folder and try again", final, strerror(saved));
                return -1;
            }
        }
    }
    snprintf(cfg->home, sizeof cfg->home, "%s", final);
    char lib[PATH_MAX * 2];
    snprintf(lib, sizeof lib, "%s/%s", final, cfg->libpython);
    snprintf(cfg->libpython, sizeof cfg->libpython, "%s", lib);
    for (int i = 0; i < cfg->n_preload; ++i) {
        snprintf(lib, sizeof lib, "%s/%s", final, cfg->preload[i]);
        if (dlopen(lib, RTLD_NOW | RTLD_LOCAL) == NULL) {  /* found by soname afterwards */
            snprintf(err, errsize, "cannot load %s of this portable FMU's Python runtime: %s",
                     lib, dlerror());
            return -1;
        }
    }
    return 0;
}

static const char* loaded_libpython = NULL;
static int find_libpython_cb(struct dl_phdr_info* info, size_t size, void* data) {
    (void)size;
    (void)data;
    const char* base = info->dlpi_name ? strrchr(info->dlpi_name, '/') : NULL;
    if (base && strncmp(base + 1, "libpython3", 10) == 0) {
        loaded_libpython = info->dlpi_name;
        return 1;
    }
    return 0;
}

static int same_file(const char* a, const char* b) {
    struct stat sa, sb;
    return a && b && stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev &&
           sa.st_ino == sb.st_ino;
}

/* A Python bytes literal of s (every byte escaped), decoded as the file system does. */
static void py_path_literal(char* out, size_t size, const char* s) {
    size_t j = snprintf(out, size, "b'");
    for (const unsigned char* p = (const unsigned char*)s; *p && j + 8 < size; ++p)
        j += snprintf(out + j, size - j, "\\x%02x", *p);
    snprintf(out + j, size - j, "'.decode('utf-8', 'surrogateescape')");
}

#define SYM(var, name)                                                              \
    do {                                                                            \
        *(void**)(&var) = dlsym(RTLD_DEFAULT, name);                                \
        if (var == NULL) {                                                          \
            snprintf(err, errsize, "the Python runtime in this process lacks %s", name); \
            return -1;                                                              \
        }                                                                           \
    } while (0)

/* Start-up is serialized in the whole process, not only within this FMU's copy of the
 * loader: two FMUs instantiated at once from two threads of a host would otherwise both
 * find no Python and both initialize one, or one would look for numpy before the other
 * has added the site-packages recorded with the runtime it started. Every copy of the loader locks the same file,
 * this process's /proc entry (flock: two open descriptions of one file exclude each
 * other, whichever thread holds them; other processes have other entries). Without
 * /proc (-1) only this copy's lock serializes. */
static int process_lock(void) {
    int fd = open("/proc/self", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) return -1;
    while (flock(fd, LOCK_EX) != 0)
        if (errno != EINTR) { close(fd); return -1; }
    return fd;
}

static void process_unlock(int fd) {
    if (fd < 0) return;
    flock(fd, LOCK_UN);
    close(fd);
}

/* The start-up code run in Python once it is initialized (built by start_runtime). Its
 * buffers are static, not on the stack (a host thread's stack may be 256 KiB or less);
 * start-up runs under load_lock, so one at a time in this copy of the loader. */
static RuntimeConfig cfg;
static int have_config;
static char code[16 * (PATH_MAX * 4 + 64) + 2048];
static char lit_home[PATH_MAX * 4 + 64];
static char lit[PATH_MAX * 4 + 64];
static char help[sizeof RUNTIME_HELP * 4 + 64];

static int start_runtime(size_t* np, char* err, size_t errsize);
static int check_runtime(size_t n, char* err, size_t errsize);

static int start_python(char* err, size_t errsize) {
    size_t n = 0;
    int lock = process_lock();
    int rc = start_runtime(&n, err, errsize);
    if (rc == 0) rc = check_runtime(n, err, errsize);
    process_unlock(lock);
    return rc;
}

/* Find or load a libpython and initialize it if nobody has (with the process lock held);
 * the start of the start-up code in code, its length in *np. */
static int start_runtime(size_t* np, char* err, size_t errsize) {
    int (*is_initialized)(void) = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    have_config = 0;
    if (is_initialized == NULL) {
        /* a libpython the host loaded privately: make it visible rather than load another */
        loaded_libpython = NULL;
        dl_iterate_phdr(find_libpython_cb, NULL);
        if (loaded_libpython && dlopen(loaded_libpython, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL))
            is_initialized = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    }
    if (is_initialized == NULL) {
        if (read_config(&cfg, err, errsize) != 0) return -1;
        have_config = 1;
        if (cfg.bundled && bundled_runtime(&cfg, err, errsize) != 0) return -1;
        if (!cfg.libpython[0]) {
            snprintf(err, errsize, "this FMU was built with a Python %s that has no shared "
                     "libpython (python-runtime.txt: libpython= is empty), so it can run only "
                     "in a host that brings its own Python: rebuild the FMUs with a Python "
                     "built with --enable-shared, or run the host with "
                     "`eval \"$(semiactive-ftc host-env)\"`", cfg.version);
            return -1;
        }
        if (access(cfg.libpython, R_OK) != 0) {
            snprintf(err, errsize, "this FMU runs its model in Python %s with numpy, and the "
                     "Python it was built with is not on this machine (%s: %s). "
                     RUNTIME_HELP, cfg.version, cfg.libpython, strerror(errno));
            return -1;
        }
        if (dlopen(cfg.libpython, RTLD_NOW | RTLD_GLOBAL) == NULL) {
            snprintf(err, errsize, "cannot load the Python runtime %s: %s", cfg.libpython,
                     dlerror());
            return -1;
        }
        is_initialized = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
        if (is_initialized == NULL) {
            snprintf(err, errsize, "%s does not export Py_IsInitialized", cfg.libpython);
            return -1;
        }
    }

    const char* (*get_version)(void);
    SYM(get_version, "Py_GetVersion");
    char compiled[16];
    snprintf(compiled, sizeof compiled, "%d.%d.", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    if (strncmp(get_version(), compiled, strlen(compiled)) != 0) {
        /* pythonfmu's library and the FMU's compiled kernels are built for one Python
         * version: another one in the process cannot run them (and, without numpy for
         * it, failed with a misleading "No module named 'numpy'") */
        Dl_info info;
        const char* where = dladdr((void*)get_version, &info) && info.dli_fname
                            ? info.dli_fname : "?";
        snprintf(err, errsize, "this FMU runs its model in Python %d.%d (its pythonfmu "
                 "library and compiled kernels are built for it), and the Python in this "
                 "process is %.*s (%s): a process holds one Python. " RUNTIME_HELP,
                 PY_MAJOR_VERSION, PY_MINOR_VERSION,
                 (int)strcspn(get_version(), " "), get_version(), where);
        return -1;
    }

    snprintf(lit_home, sizeof lit_home, "None");  /* the bundled runtime's folder, if started */
    /* which site-packages to add: those recorded, only for the recorded runtime */
    size_t n = 0;
    n += snprintf(code + n, sizeof code - n,
                  "import sys\n_sftc_dirs = []\n_sftc_python = sys.executable or 'python3'\n");

    if (!is_initialized()) {
        Dl_info info;
        const char* runtime = NULL;
        if (dladdr((void*)is_initialized, &info)) runtime = info.dli_fname;
        if (!have_config && read_config(&cfg, err, errsize) == 0) have_config = 1;
        if (have_config && cfg.bundled && !cfg.home[0]
            && bundled_runtime(&cfg, err, errsize) != 0)
            return -1;
        int recorded = have_config && same_file(runtime, cfg.libpython);
        int bundled = recorded && cfg.bundled;
        {
            void (*config_init)(PyConfig*);
            void (*config_init_isolated)(PyConfig*);
            PyStatus (*set_bytes)(PyConfig*, wchar_t**, const char*);
            PyStatus (*list_append)(PyWideStringList*, const wchar_t*);
            wchar_t* (*decode)(const char*, size_t*);
            void (*raw_free)(void*);
            PyStatus (*init_from)(const PyConfig*);
            int (*exception)(PyStatus);
            void (*config_clear)(PyConfig*);
            PyThreadState* (*save_thread)(void);
            SYM(config_init, "PyConfig_InitPythonConfig");
            SYM(config_init_isolated, "PyConfig_InitIsolatedConfig");
            SYM(set_bytes, "PyConfig_SetBytesString");
            SYM(list_append, "PyWideStringList_Append");
            SYM(decode, "Py_DecodeLocale");
            SYM(raw_free, "PyMem_RawFree");
            SYM(init_from, "Py_InitializeFromConfig");
            SYM(exception, "PyStatus_Exception");
            SYM(config_clear, "PyConfig_Clear");
            SYM(save_thread, "PyEval_SaveThread");
            PyConfig config;
            if (bundled) {
                /* isolated: no PYTHON* variable, no user site-packages, no site import;
                 * exactly the bundled sys.path; nothing written into the cache */
                config_init_isolated(&config);
                config.write_bytecode = 0;
                config.pathconfig_warnings = 0;
                config.site_import = 0;
                config.module_search_paths_set = 1;
                for (int i = 0; i < cfg.n_paths; ++i) {
                    char full[PATH_MAX * 2];
                    snprintf(full, sizeof full, "%s/%s", cfg.home, cfg.paths[i]);
                    wchar_t* w = decode(full, NULL);
                    PyStatus st = w ? list_append(&config.module_search_paths, w)
                                    : (PyStatus){0};
                    if (w) raw_free(w);
                    if (w == NULL || exception(st)) {
                        config_clear(&config);
                        snprintf(err, errsize, "cannot set the bundled Python's path %s", full);
                        return -1;
                    }
                }
            } else {
                config_init(&config);
            }
            config.install_signal_handlers = 0; /* the host owns SIGINT */
            config.parse_argv = 0;
            const char* user_home = bundled ? NULL : getenv("PYTHONHOME");
            const char* home = (user_home && *user_home) ? user_home
                               : recorded ? cfg.home : NULL;
            if (recorded && home == cfg.home && !bundled) {
                /* exactly the recorded site-packages (added below), not the base
                 * installation's nor the user's */
                config.site_import = 0;
                config.user_site_directory = 0;
            }
            if (home && !bundled) {
                char probe[PATH_MAX + 64];
                snprintf(probe, sizeof probe, "%s/lib/python%s/encodings/__init__.py", home,
                         recorded ? cfg.version : "3.11");
                if (access(probe, R_OK) != 0) {
                    config_clear(&config);
                    snprintf(err, errsize, "the standard library of Python %s is missing "
                             "(%s not found; home %s%s). %s",
                             recorded ? cfg.version : "3.11", probe, home,
                             home == user_home ? " from PYTHONHOME" : " recorded at build",
                             home == user_home ? "Set PYTHONHOME to the prefix of the "
                             "Python whose libpython the host loads" : RUNTIME_HELP);
                    return -1;
                }
                PyStatus st = set_bytes(&config, &config.home, home);
                if (exception(st)) {
                    config_clear(&config);
                    snprintf(err, errsize, "cannot set Python home %s: %s", home,
                             st.err_msg ? st.err_msg : "?");
                    return -1;
                }
            }
            if (home && bundled) {
                PyStatus st = set_bytes(&config, &config.home, home);
                if (exception(st)) {
                    config_clear(&config);
                    snprintf(err, errsize, "cannot set Python home %s", home);
                    return -1;
                }
            }
            PyStatus st = init_from(&config);
            config_clear(&config);
            if (exception(st)) {
                snprintf(err, errsize, "cannot initialize Python (%s): %s",
                         runtime ? runtime : "?", st.err_msg ? st.err_msg : "?");
                return -1;
            }
            save_thread(); /* release the GIL: pythonfmu takes it per call */
        }
        if (bundled) {  /* this process's Python is this runtime now (see the check below) */
            n += snprintf(code + n, sizeof code - n, "sys._sftc_runtime = '%s'\n", cfg.digest);
            py_path_literal(lit_home, sizeof lit_home, cfg.home);
        } else if (recorded) {
            if (cfg.executable[0]) {
                py_path_literal(lit, sizeof lit, cfg.executable);
                n += snprintf(code + n, sizeof code - n, "_sftc_python = %s\n", lit);
            }
            for (int i = 0; i < cfg.n_site; ++i) {
                py_path_literal(lit, sizeof lit, cfg.sitepackages[i]);
                n += snprintf(code + n, sizeof code - n, "_sftc_dirs.append(%s)\n", lit);
            }
        }
    }
    *np = n;
    return 0;
}

/* With Python initialized: the start-up code (site-packages, numpy, the portable
 * runtime's check) run with the GIL; 0, -1 (final), 1 (retried at the next
 * instantiation). */
static int check_runtime(size_t n, char* err, size_t errsize) {
    const char* (*get_version)(void);
    int (*is_initialized)(void);
    PyGILState_STATE (*gil_ensure)(void);
    void (*gil_release)(PyGILState_STATE);
    PyObject* (*run_string)(const char*, int, PyObject*, PyObject*, PyCompilerFlags*);
    PyObject* (*dict_new)(void);
    PyObject* (*dict_item)(PyObject*, const char*);
    void (*decref)(PyObject*);
    void (*print_error)(void);
    const char* (*as_utf8)(PyObject*);
    SYM(is_initialized, "Py_IsInitialized");
    SYM(get_version, "Py_GetVersion");
    SYM(gil_ensure, "PyGILState_Ensure");
    SYM(gil_release, "PyGILState_Release");
    SYM(run_string, "PyRun_StringFlags");
    SYM(dict_new, "PyDict_New");
    SYM(dict_item, "PyDict_GetItemString");
    SYM(decref, "Py_DecRef");
    SYM(print_error, "PyErr_Print");
    SYM(as_utf8, "PyUnicode_AsUTF8");
    if (!is_initialized()) return 0; /* pythonfmu initializes it (another Python version) */

    if (!have_config) {  /* a Python in the process already: which runtime is this FMU's? */
        char ignored[MSG_MAX];
        have_config = read_config(&cfg, ignored, sizeof ignored) == 0;
    }
    n += snprintf(code + n, sizeof code - n, "_sftc_bundled = %s\n", lit_home);
    py_path_literal(help, sizeof help, RUNTIME_HELP);
    n += snprintf(code + n, sizeof code - n, "_sftc_loader_refusal = ''\n"
                  "_sftc_help = %s\n", help);
    if (have_config && cfg.bundled)
        n += snprintf(code + n, sizeof code - n,
            "_sftc_other = getattr(sys, '_sftc_runtime', None)\n"
            "if _sftc_other not in (None, '%s'):\n"
            "    _sftc_loader_refusal = (\n"
            "        f'this process already runs the Python runtime bundled with another '\n"
            "        f'portable FMU (runtime {_sftc_other[:12]}), and this FMU carries a '\n"
            "        f'different one (%.12s): a process can hold one Python runtime only (a '\n"
            "        f'second one aborts it) and this FMU was not tested with the other one. '\n"
            "        f'Build all FMUs of one system with one `semiactive-ftc build --portable` '\n"
            "        f'(they then share their runtime), or run this FMU in a process of its '\n"
            "        f'own')\n"
            "del _sftc_other\n", cfg.digest, cfg.digest);
    n += snprintf(code + n, sizeof code - n,
        "import os, site\n"
        "for _d in _sftc_dirs:\n"
        "    if _d not in sys.path:\n"
        "        site.addsitedir(_d)\n"
        "try:\n"
        "    import numpy\n"
        "    _sftc_loader_error = ''\n"
        "except Exception as _e:\n"
        "    _where = (f'the site-packages recorded at build, {_sftc_dirs}' if _sftc_dirs\n"
        "              else f'this Python, {sys.prefix}')\n"
        "    _sftc_loader_error = (\n"
        "        f'numpy cannot be imported in the Python {sys.version.split()[0]} that '\n"
        "        f'runs this FMU ({type(_e).__name__}: {_e}): install it into {_where}: '\n"
        "        f'{_sftc_python} -m pip install numpy')\n"
        "    if _sftc_bundled:\n"
        "        _sftc_loader_error = (\n"
        "            f'the numpy bundled with this portable FMU cannot be imported '\n"
        "            f'({type(_e).__name__}: {_e}) from its runtime in {_sftc_bundled}: '\n"
        "            f'remove that folder (it is copied again from the FMU) and check that '\n"
        "            f'this machine meets the platform floor of the FMU\\'s '\n"
        "            f'documentation/externalDependencies.txt')\n"
        "    elif _sftc_dirs and not any(os.path.isdir(_d) for _d in _sftc_dirs):\n"
        "        _sftc_loader_error = (\n"
        "            f'numpy cannot be imported in the Python {sys.version.split()[0]} that '\n"
        "            f'runs this FMU: the site-packages recorded at build ({_sftc_dirs}) '\n"
        "            f'are not on this machine. {_sftc_help}')\n"
        "del _sftc_dirs, _sftc_python, _sftc_help, _sftc_bundled\n");
    /* in a namespace of its own: two FMUs' loaders may run their start-up code at once
     * from two threads (the GIL passes between them, e.g. while numpy is imported) */
    PyGILState_STATE g = gil_ensure();
    PyObject* ns = dict_new();
    PyObject* r = ns ? run_string(code, Py_file_input, ns, ns, NULL) : NULL;
    if (r) decref(r);
    else print_error();
    PyObject* refusal = ns ? dict_item(ns, "_sftc_loader_refusal") : NULL;  /* borrowed */
    const char* refused = refusal ? as_utf8(refusal) : NULL;
    PyObject* msg = ns ? dict_item(ns, "_sftc_loader_error") : NULL;
    const char* text = msg ? as_utf8(msg) : NULL;
    int rc = 0;
    if (refused && refused[0]) {  /* final: nothing installed later changes it */
        snprintf(err, errsize, "%s", refused);
        rc = -1;
    } else if (r == NULL || text == NULL) {
        snprintf(err, errsize, "the loader's start-up code failed in Python %s",
                 get_version());
        rc = -1;
    } else if (text[0]) {
        snprintf(err, errsize, "%s", text);
        rc = 1; /* retried at the next instantiation: numpy may be installed meanwhile */
    }
    if (ns) decref(ns);
    gil_release(g);
    return rc;
}

static int load_real(char* err, size_t errsize) {
    char path[PATH_MAX * 2];
    snprintf(path, sizeof path, "%s/%s.pythonfmu.so", self_dir, self_stem);
    real.handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (real.handle == NULL) {
        snprintf(err, errsize, "cannot load pythonfmu's library: %s", dlerror());
        return -1;
    }
#define REAL(field)                                                                  \
    do {                                                                             \
        *(void**)(&real.field) = dlsym(real.handle, "fmi2" #field);                  \
        if (real.field == NULL) {                                                    \
            snprintf(err, errsize, "%s lacks fmi2" #field, path);                    \
            return -1;                                                               \
        }                                                                            \
    } while (0)
    REAL(Instantiate); REAL(FreeInstance); REAL(SetDebugLogging); REAL(SetupExperiment);
    REAL(EnterInitializationMode); REAL(ExitInitializationMode); REAL(Terminate);
    REAL(Reset); REAL(GetReal); REAL(GetInteger); REAL(GetBoolean); REAL(GetString);
    REAL(SetReal); REAL(SetInteger); REAL(SetBoolean); REAL(SetString); REAL(GetFMUstate);
    REAL(SetFMUstate); REAL(FreeFMUstate); REAL(SerializedFMUstateSize);
    REAL(SerializeFMUstate); REAL(DeSerializeFMUstate); REAL(DoStep); REAL(GetStatus);
    REAL(GetRealStatus); REAL(GetIntegerStatus); REAL(GetBooleanStatus);
    REAL(GetStringStatus);
#undef REAL
    return 0;
}

/* 0 when the real library is ready; otherwise the reason is in load_error. */
static int ensure_loaded(void) {
    pthread_mutex_lock(&load_lock);
    if (loaded == 0) {
        int rc = locate_self();
        if (rc != 0) {
            snprintf(load_error, sizeof load_error, "cannot find the FMU's binaries folder");
            loaded = -1;
        } else {
            rc = start_python(load_error, sizeof load_error);
            if (rc == 0)
                loaded = load_real(load_error, sizeof load_error) == 0 ? 1 : -1;
            else if (rc < 0)
                loaded = -1;
            /* rc > 0: stays 0, retried next time */
        }
    }
    int ok = loaded == 1;
    pthread_mutex_unlock(&load_lock);
    return ok ? 0 : -1;
}

/* ---- status mapping ---------------------------------------------------------------- */
static fmi2Status finish(Instance* in, fmi2Status st, const char* function) {
    if (st == fmi2Fatal) {
        say(in, fmi2Error, FAIL_CATEGORY,
            "%s: a Python exception escaped the FMU (logged above) and pythonfmu released "
            "this instance's Python objects: returned as fmi2Error; the instance can only "
            "be freed now", function);
        in->lost = 1;
        st = fmi2Error;
    }
    if (in->failed && st < fmi2Error) st = fmi2Error;
    in->failed = 0;
    return st;
}

#define BEGIN(c, fallback)                                                          \
    Instance* in = (Instance*)(c);                                                  \
    if (in == NULL || in->inner == NULL) return fallback;                           \
    if (in->lost) {                                                                 \
        say(in, fmi2Error, FAIL_CATEGORY, "%s: this instance was lost to an earlier " \
            "Python exception; free it and instantiate again", __func__);           \
        return fallback;                                                            \
    }                                                                               \
    in->failed = 0


/* ---- the fast path of fmi2GetReal and fmi2SetReal ----------------------------------- *
 * pythonfmu serves every fmi2GetReal / fmi2SetReal by building Python lists and calling
 * the slave's get_real / set_real by name (PyObject_CallMethod with a format string), then
 * scanning the log queue: ~2 us a call, more than the FMU's own work on a step. At the end
 * of its __init__ the slave offers this library a FastPathOffer (fmus/slaves/fast_path.py),
 * whose attributes, read once by name when the offer is adopted (fast_from), say what
 * get_real, set_real and do_step do on their usual path (fmus/slaves/variables.py). Then
 *  - fmi2GetReal of outputs only (output_vrs): the cached outputs tuple, namespace[cache_key]
 *    (computed by compute_outputs when it is None), read in C;
 *  - fmi2SetReal of inputs only (input_names): namespace[cache_key] = None and each value
 *    stored in namespace under its name, as set_real does, then on_set called if one of
 *    on_set_vrs was among them (the class's declared SetHook);
 *  - fmi2DoStep: do_step called directly, its log messages forwarded as pythonfmu does
 *    (status, category, text), True -> fmi2OK, False -> fmi2Discard; the last successful
 *    time and the terminate flag kept here as pythonfmu keeps them (fmi2.cpp), and
 *    fmi2GetRealStatus / fmi2GetBooleanStatus answered from them for every step taken.
 * Anything else (another value reference, an unexpected type, an exception, a log message)
 * takes pythonfmu's path, which gives the same answer and reports what is wrong.
 * SFTC_NO_FAST_PATH=1 in the environment (read at instantiation) switches it off. */
typedef struct Fast {
    PyObject* dict;       /* the offer's namespace: the slave's __dict__ */
    PyObject* cache_key;  /* the key of the cached outputs tuple in it */
    PyObject* compute;    /* compute_outputs: fills the cache */
    PyObject* do_step;    /* the slave's bound do_step */
    PyObject* hook;       /* on_set: called after a set of one of on_set_vrs, or NULL */
    unsigned char* hooked; /* value reference -> 1 if setting it calls hook */
    PyObject* log_queue;  /* pythonfmu's log queue of the slave (a list) */
    Py_ssize_t n_vr;      /* size of the tables */
    int* out_index;       /* value reference -> index in the outputs tuple, or -1 */
    PyObject** in_name;   /* value reference -> input name (the key in dict), or NULL */
} Fast;

static struct {
    int ready;            /* 1: resolved; -1: unavailable */
    PyGILState_STATE (*gil_ensure)(void);
    void (*gil_release)(PyGILState_STATE);
    PyObject* (*dict_get)(PyObject*, PyObject*);
    int (*dict_set)(PyObject*, PyObject*, PyObject*);
    int (*dict_next)(PyObject*, Py_ssize_t*, PyObject**, PyObject**);
    PyObject* (*float_from)(double);
    PyObject* (*call0)(PyObject*);
    PyObject* (*call2)(PyObject*, ...);
    int (*is_true)(PyObject*);
    int (*is_callable)(PyObject*);
    PyObject* (*get_attr)(PyObject*, const char*);
    const char* (*as_utf8)(PyObject*);
    int (*list_set_slice)(PyObject*, Py_ssize_t, Py_ssize_t, PyObject*);
    void (*err_fetch)(PyObject**, PyObject**, PyObject**);
    PyObject* (*repr)(PyObject*);
    const char* (*version)(void);
    void (*incref)(PyObject*);
    void (*decref)(PyObject*);
    void (*err_clear)(void);
    long (*as_long)(PyObject*);
    int (*is_initialized)(void);
    PyTypeObject *float_type, *tuple_type, *dict_type, *list_type, *long_type, *unicode_type;
    PyObject* none;
} fa;

static int fast_resolve(void) {
    if (fa.ready) return fa.ready;
#define FA(var, name)                                                        \
    if ((*(void**)(&fa.var) = dlsym(RTLD_DEFAULT, name)) == NULL) {           \
        fa.ready = -1;                                                      \
        return -1;                                                          \
    }
    FA(gil_ensure, "PyGILState_Ensure") FA(gil_release, "PyGILState_Release")
    FA(dict_get, "PyDict_GetItem") FA(dict_set, "PyDict_SetItem") FA(dict_next, "PyDict_Next")
    FA(float_from, "PyFloat_FromDouble") FA(call0, "PyObject_CallNoArgs")
    FA(call2, "PyObject_CallFunctionObjArgs") FA(is_true, "PyObject_IsTrue")
    FA(is_callable, "PyCallable_Check")
    FA(get_attr, "PyObject_GetAttrString") FA(as_utf8, "PyUnicode_AsUTF8")
    FA(list_set_slice, "PyList_SetSlice") FA(err_fetch, "PyErr_Fetch")
    FA(repr, "PyObject_Repr") FA(version, "Py_GetVersion")
    FA(incref, "Py_IncRef") FA(decref, "Py_DecRef") FA(err_clear, "PyErr_Clear")
    FA(as_long, "PyLong_AsLong")
    FA(is_initialized, "Py_IsInitialized") FA(float_type, "PyFloat_Type")
    FA(tuple_type, "PyTuple_Type") FA(dict_type, "PyDict_Type") FA(list_type, "PyList_Type")
    FA(long_type, "PyLong_Type") FA(unicode_type, "PyUnicode_Type") FA(none, "_Py_NoneStruct")
#undef FA
    /* the fast path reads tuples, lists and floats with this build's struct layouts: only
     * in the Python version it was compiled against */
    char compiled[16];
    snprintf(compiled, sizeof compiled, "%d.%d.", PY_MAJOR_VERSION, PY_MINOR_VERSION);
    if (strncmp(fa.version(), compiled, strlen(compiled)) != 0) {
        fa.ready = -1;
        return -1;
    }
    fa.ready = 1;
    return 1;
}

/* The offer of the instance being constructed in this thread (during real.Instantiate or
 * real.Reset), a FastPathOffer. Called by the slave through ctypes.PyDLL, with the GIL
 * held. An offer not taken by the next instantiation or reset in this thread is dropped
 * before it. */
static __thread PyObject* offered = NULL;

EXPORT void sftc_offer_instance(PyObject* offer) {
    if (fast_resolve() != 1) return;
    if (offered) fa.decref(offered);
    fa.incref(offer);
    offered = offer;
}

static void fast_free(Fast* f) {  /* with the GIL */
    if (f == NULL) return;
    for (Py_ssize_t i = 0; i < f->n_vr; i++)
        if (f->in_name[i]) fa.decref(f->in_name[i]);
    if (f->dict) fa.decref(f->dict);
    if (f->cache_key) fa.decref(f->cache_key);
    if (f->compute) fa.decref(f->compute);
    if (f->do_step) fa.decref(f->do_step);
    if (f->hook) fa.decref(f->hook);
    free(f->hooked);
    if (f->log_queue) fa.decref(f->log_queue);
    free(f->out_index);
    free(f->in_name);
    free(f);
}

/* The attributes of a FastPathOffer (fmus/slaves/fast_path.py), as new references. */
typedef struct {
    PyObject *namespace, *cache_key, *compute_outputs, *output_vrs, *input_names, *on_set,
        *on_set_vrs, *log_queue, *do_step;
} Offer;

static void offer_clear(Offer* o) {  /* with the GIL */
    PyObject** fields[] = {&o->namespace, &o->cache_key, &o->compute_outputs, &o->output_vrs,
                           &o->input_names, &o->on_set, &o->on_set_vrs, &o->log_queue,
                           &o->do_step};
    for (size_t i = 0; i < sizeof fields / sizeof *fields; i++)
        if (*fields[i]) { fa.decref(*fields[i]); *fields[i] = NULL; }
}

/* Read every attribute by name and check its type: 0, or -1 (nothing held). */
static int offer_read(PyObject* spec, Offer* o) {
    memset(o, 0, sizeof *o);
#define READ(field)                                                          \
    if ((o->field = fa.get_attr(spec, #field)) == NULL) {                    \
        fa.err_clear();                                                      \
        offer_clear(o);                                                      \
        return -1;                                                           \
    }
    READ(namespace) READ(cache_key) READ(compute_outputs) READ(output_vrs) READ(input_names)
    READ(on_set) READ(on_set_vrs) READ(log_queue) READ(do_step)
#undef READ
    if (Py_TYPE(o->namespace) != fa.dict_type || Py_TYPE(o->cache_key) != fa.unicode_type
        || !fa.is_callable(o->compute_outputs) || Py_TYPE(o->output_vrs) != fa.tuple_type
        || Py_TYPE(o->input_names) != fa.dict_type
        || (o->on_set != fa.none && !fa.is_callable(o->on_set))
        || Py_TYPE(o->on_set_vrs) != fa.tuple_type || Py_TYPE(o->log_queue) != fa.list_type
        || !fa.is_callable(o->do_step)) {
        offer_clear(o);
        return -1;
    }
    return 0;
}

/* A value reference from a Python int in [0, 100000], or -1. */
static long vr_of(PyObject* o) {
    long vr = Py_TYPE(o) == fa.long_type ? fa.as_long(o) : -1;
    if (vr < 0 || vr > 100000) { fa.err_clear(); return -1; }
    return vr;
}

/* The tables of an offer, or NULL if anything is unexpected. With the GIL. */
static Fast* fast_tables(Offer* o) {
    long n = 0;
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(o->output_vrs); i++) {
        long vr = vr_of(PyTuple_GET_ITEM(o->output_vrs, i));
        if (vr < 0) return NULL;
        if (vr + 1 > n) n = vr + 1;
    }
    Py_ssize_t pos = 0;
    PyObject *k, *v;
    while (fa.dict_next(o->input_names, &pos, &k, &v)) {
        long vr = vr_of(k);
        if (vr < 0 || Py_TYPE(v) != fa.unicode_type) return NULL;
        if (vr + 1 > n) n = vr + 1;
    }
    Fast* f = calloc(1, sizeof *f);
    if (f == NULL) return NULL;
    f->n_vr = n;
    f->out_index = malloc((size_t)(n ? n : 1) * sizeof(int));
    f->in_name = calloc((size_t)(n ? n : 1), sizeof(PyObject*));
    f->hooked = calloc((size_t)(n ? n : 1), 1);
    if (f->out_index == NULL || f->in_name == NULL || f->hooked == NULL) {
        fast_free(f);
        return NULL;
    }
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(o->on_set_vrs); i++) {
        long vr = vr_of(PyTuple_GET_ITEM(o->on_set_vrs, i));
        if (vr < 0 || vr >= n) { fast_free(f); return NULL; }
        f->hooked[vr] = 1;
    }
    for (long i = 0; i < n; i++) f->out_index[i] = -1;
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(o->output_vrs); i++)
        f->out_index[fa.as_long(PyTuple_GET_ITEM(o->output_vrs, i))] = (int)i;
    pos = 0;
    while (fa.dict_next(o->input_names, &pos, &k, &v)) {
        fa.incref(v);
        f->in_name[fa.as_long(k)] = v;
    }
    return f;
}

static Fast* fast_from(PyObject* spec) {  /* with the GIL; NULL if anything is unexpected */
    Offer o;
    if (offer_read(spec, &o) != 0) return NULL;
    Fast* f = fast_tables(&o);
    if (f != NULL) {  /* the references kept, taken from the offer's */
        f->dict = o.namespace; o.namespace = NULL;
        f->cache_key = o.cache_key; o.cache_key = NULL;
        f->compute = o.compute_outputs; o.compute_outputs = NULL;
        f->log_queue = o.log_queue; o.log_queue = NULL;
        f->do_step = o.do_step; o.do_step = NULL;
        if (o.on_set != fa.none) { f->hook = o.on_set; o.on_set = NULL; }
    }
    offer_clear(&o);
    return f;
}

/* After real.Instantiate or real.Reset: drop the old offer's tables, take the new one. */
static void fast_adopt(Instance* in) {
    if (fa.ready != 1 || (in->fast == NULL && offered == NULL))
        return;
    PyGILState_STATE g = fa.gil_ensure();
    fast_free(in->fast);
    in->fast = NULL;
    const char* off = getenv("SFTC_NO_FAST_PATH");  /* debugging: pythonfmu's path only */
    if (offered) {
        if (!(off && off[0] && strcmp(off, "0") != 0)) in->fast = fast_from(offered);
        fa.decref(offered);
        offered = NULL;
    }
    fa.gil_release(g);
}

/* Before real.Instantiate / real.Reset: an offer nobody took is not this instance's. */
static void fast_discard_offer(void) {
    if (offered == NULL || fa.ready != 1) return;
    PyGILState_STATE g = fa.gil_ensure();
    fa.decref(offered);
    offered = NULL;
    fa.gil_release(g);
}

static void fast_drop(Instance* in) {
    if (in->fast == NULL) return;
    if (fa.is_initialized()) {  /* after Py_Finalize the references are gone anyway */
        PyGILState_STATE g = fa.gil_ensure();
        fast_free(in->fast);
        fa.gil_release(g);
    }
    in->fast = NULL;
}

/* 1 if served, 0: take pythonfmu's path */
static int fast_get(Instance* in, const fmi2ValueReference* vr, size_t nvr, fmi2Real* value) {
    Fast* f = in->fast;
    if (f == NULL || nvr == 0) return 0;
    for (size_t i = 0; i < nvr; i++)
        if ((Py_ssize_t)vr[i] >= f->n_vr || f->out_index[vr[i]] < 0) return 0;
    PyGILState_STATE g = fa.gil_ensure();
    PyObject* values = fa.dict_get(f->dict, f->cache_key);  /* borrowed */
    PyObject* owned = NULL;
    int ok = 1;
    if (values == NULL || Py_TYPE(values) != fa.tuple_type) {
        owned = fa.call0(f->compute);
        if (owned == NULL) fa.err_clear();
        values = owned;
        ok = values != NULL && Py_TYPE(values) == fa.tuple_type
             && PyList_GET_SIZE(f->log_queue) == 0;
    }
    for (size_t i = 0; ok && i < nvr; i++) {
        Py_ssize_t k = f->out_index[vr[i]];
        PyObject* o = k < PyTuple_GET_SIZE(values) ? PyTuple_GET_ITEM(values, k) : NULL;
        if (o == NULL || Py_TYPE(o) != fa.float_type) ok = 0;
        else value[i] = ((PyFloatObject*)o)->ob_fval;
    }
    if (owned) fa.decref(owned);
    fa.gil_release(g);
    return ok;
}

static int fast_set(Instance* in, const fmi2ValueReference* vr, size_t nvr,
                    const fmi2Real* value) {
    Fast* f = in->fast;
    if (f == NULL || nvr == 0) return 0;
    for (size_t i = 0; i < nvr; i++)
        if ((Py_ssize_t)vr[i] >= f->n_vr || f->in_name[vr[i]] == NULL) return 0;
    PyGILState_STATE g = fa.gil_ensure();
    int ok = fa.dict_set(f->dict, f->cache_key, fa.none) == 0, hooked = 0;
    for (size_t i = 0; ok && i < nvr; i++) {
        PyObject* v = fa.float_from(value[i]);
        ok = v != NULL && fa.dict_set(f->dict, f->in_name[vr[i]], v) == 0;
        if (v) fa.decref(v);
        hooked |= f->hooked[vr[i]];
    }
    if (ok && hooked && f->hook) {  /* the class's declared SetHook */
        PyObject* r = fa.call0(f->hook);
        if (r) fa.decref(r);
        ok = r != NULL && PyList_GET_SIZE(f->log_queue) == 0;
    }
    if (!ok) fa.err_clear();
    fa.gil_release(g);
    return ok;
}

/* pythonfmu's clearLogBuffer: each queued message to the logger, then the queue emptied.
 * With the GIL. */
static void fast_flush_log(Instance* in) {
    PyObject* q = in->fast->log_queue;
    Py_ssize_t n = PyList_GET_SIZE(q);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject* m = PyList_GET_ITEM(q, i);
        PyObject* text = fa.get_attr(m, "msg");
        PyObject* cat = fa.get_attr(m, "category");
        PyObject* status = fa.get_attr(m, "status");
        long st = status ? fa.as_long(status) : -1;
        if (st < (long)fmi2OK || st > (long)fmi2Pending) st = (long)fmi2Error;
        const char* t = text ? fa.as_utf8(text) : NULL;
        const char* c = cat && cat != fa.none ? fa.as_utf8(cat) : "";
        fa.err_clear();  /* whatever failed above: no exception left set for the host */
        inner_logger(in, in->name, (fmi2Status)st, c ? c : "", t ? t : "(unreadable message)");
        if (text) fa.decref(text);
        if (cat) fa.decref(cat);
        if (status) fa.decref(status);
    }
    if (n > 0 && fa.list_set_slice(q, 0, n, NULL) != 0) fa.err_clear();
}

/* 1 if served (status in *out), 0: take pythonfmu's path */
static int fast_step(Instance* in, double t, double h, fmi2Status* out) {
    Fast* f = in->fast;
    if (f == NULL) return 0;
    PyGILState_STATE g = fa.gil_ensure();
    PyObject *pt = fa.float_from(t), *ph = fa.float_from(h), *r = NULL;
    if (pt && ph) r = fa.call2(f->do_step, pt, ph, NULL);
    if (pt) fa.decref(pt);
    if (ph) fa.decref(ph);
    int ok = 0;
    if (r == NULL) {
        char what[512] = "?";
        PyObject *et = NULL, *ev = NULL, *tb = NULL;
        fa.err_fetch(&et, &ev, &tb);
        PyObject* rep = ev ? fa.repr(ev) : et ? fa.repr(et) : NULL;
        const char* text = rep ? fa.as_utf8(rep) : NULL;
        if (text) snprintf(what, sizeof what, "%s", text);
        if (rep) fa.decref(rep);
        if (et) fa.decref(et);
        if (ev) fa.decref(ev);
        if (tb) fa.decref(tb);
        fa.err_clear();
        fast_flush_log(in);
        /* pythonfmu would return fmi2Fatal and release the instance's objects; here they
         * are intact (this library holds them), so the instance stays usable */
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2DoStep: a Python exception escaped the FMU's "
            "do_step at t = %g s: %s (a bug: please report it)", t, what);
        *out = fmi2Error;
    } else {
        ok = fa.is_true(r);
        if (ok < 0) { fa.err_clear(); ok = 0; }
        fa.decref(r);
        fast_flush_log(in);
        *out = ok ? fmi2OK : fmi2Discard;
    }
    fa.gil_release(g);
    return 1;
}

/* ---- exported FMI functions -------------------------------------------------------- */
EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

static char* dup_str(const char* s) {
    s = s ? s : "";
    char* d = malloc(strlen(s) + 1);
    if (d) strcpy(d, s);
    return d;
}

static void free_instance(Instance* in) {
    for (size_t i = 0; i < in->n_categories; ++i) free(in->categories[i]);
    free(in->categories);
    free(in->name);
    free(in);
}

/* 1 if folder holds pythonfmu's slavemodule.txt (an FMU's resources folder). */
static int is_resources(const char* folder) {
    char probe[PATH_MAX + 32];
    snprintf(probe, sizeof probe, "%s/slavemodule.txt", folder);
    return access(probe, R_OK) == 0;
}

/* The folder of fmuResourceLocation into out: a file URI (file:///path,
 * file://localhost/path or file:/path) percent-decoded, or taken as written if only that
 * names the folder (a host that does not encode '%', '#' or spaces); NULL or "": this
 * FMU's own resources folder, beside binaries/. pythonfmu takes the text after "file://"
 * as a path as it is and, when no entry module is found there, calls a NULL class: so
 * the folder is checked here. 0, or -1 with the reason in why. */
static int resources_folder(const char* uri, char* out, size_t size, char* why, size_t wsize) {
    if (uri == NULL || uri[0] == '\0') {
        snprintf(out, size, "%s/../../resources", self_dir);
        if (is_resources(out)) return 0;
        snprintf(why, wsize, "fmuResourceLocation is %s and this FMU's own resources folder "
                 "%s lacks slavemodule.txt: pass file:///path/to/the/extracted/fmu/resources",
                 uri ? "empty" : "NULL", out);
        return -1;
    }
    const char* p = NULL;
    if (strncmp(uri, "file://localhost/", 17) == 0) p = uri + 16;
    else if (strncmp(uri, "file:///", 8) == 0) p = uri + 7;
    else if (strncmp(uri, "file:/", 6) == 0 && uri[6] != '/') p = uri + 5;
    if (p == NULL) {
        snprintf(why, wsize, "fmuResourceLocation '%s' is not a local file URI "
                 "(file:///absolute/path/resources)", uri);
        return -1;
    }
    size_t j = 0;
    for (const char* q = p; *q && j + 1 < size; ++q) {
        unsigned hi, lo;
        if (q[0] == '%' && q[1] && q[2] && sscanf(q + 1, "%1x%1x", &hi, &lo) == 2
            && (hi || lo)) {
            out[j++] = (char)(hi * 16 + lo);
            q += 2;
        } else {
            out[j++] = *q;
        }
    }
    out[j] = '\0';
    if (is_resources(out)) return 0;
    if (strlen(p) < size && is_resources(p)) {
        snprintf(out, size, "%s", p);
        return 0;
    }
    snprintf(why, wsize, "fmuResourceLocation '%s': the folder %s is not this FMU's "
             "resources folder (no readable slavemodule.txt in it)", uri, out);
    return -1;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                     fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                     const fmi2CallbackFunctions* functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance* in = calloc(1, sizeof *in);
    if (in == NULL) return NULL;
    in->name = dup_str(instanceName);
    in->last_time = NAN;
    if (functions) in->host = *functions;
    in->logging_on = loggingOn;
    in->mine.logger = inner_logger;
    in->mine.allocateMemory = in->host.allocateMemory ? in->host.allocateMemory : calloc;
    in->mine.freeMemory = in->host.freeMemory ? in->host.freeMemory : free;
    in->mine.stepFinished = NULL;
    in->mine.componentEnvironment = in;
    if (fmuType != fmi2CoSimulation) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2Instantiate: this FMU supports "
            "co-simulation only (fmuType = %d)", (int)fmuType);
        free_instance(in);
        return NULL;
    }
    if (ensure_loaded() != 0) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2Instantiate: %s", load_error);
        fprintf(stderr, "%s: fmi2Instantiate failed: %s\n", in->name, load_error);
        fflush(stderr);
        free_instance(in);
        return NULL;
    }
    char folder[PATH_MAX], why[MSG_MAX], uri[PATH_MAX + 16];
    if (resources_folder(fmuResourceLocation, folder, sizeof folder, why, sizeof why) != 0) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2Instantiate: %s", why);
        free_instance(in);
        return NULL;
    }
    snprintf(uri, sizeof uri, "file://%s", folder);  /* what pythonfmu reads as a path */
    fast_discard_offer();
    in->inner = real.Instantiate(instanceName, fmuType, fmuGUID, uri, &in->mine, visible,
                                 fmi2True);
    fast_adopt(in);  /* the offer of the slave just constructed (or none) */
    if (in->inner == NULL) {
        fast_drop(in);
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2Instantiate failed in pythonfmu (see the "
            "messages above)");
        free_instance(in);
        return NULL;
    }
    in->failed = 0;
    return in;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance* in = (Instance*)c;
    if (in == NULL) return;
    fast_drop(in);
    if (in->inner && !in->lost) real.FreeInstance(in->inner);
    free_instance(in);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                                      size_t nCategories, const fmi2String categories[]) {
    BEGIN(c, fmi2Error);
    for (size_t i = 0; i < in->n_categories; ++i) free(in->categories[i]);
    free(in->categories);
    in->categories = NULL;
    in->n_categories = 0;
    if (nCategories > 0 && categories) {
        in->categories = calloc(nCategories, sizeof(char*));
        if (in->categories == NULL) return fmi2Error;
        for (size_t i = 0; i < nCategories; ++i) in->categories[i] = dup_str(categories[i]);
        in->n_categories = nCategories;
    }
    in->logging_on = loggingOn;
    return fmi2OK; /* pythonfmu keeps logging everything to us; we filter */
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                      fmi2Real tolerance, fmi2Real startTime,
                                      fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    BEGIN(c, fmi2Error);
    return finish(in, real.SetupExperiment(in->inner, toleranceDefined, tolerance, startTime,
                                           stopTimeDefined, stopTime), "fmi2SetupExperiment");
}

#define FORWARD0(fn)                                                        \
    EXPORT fmi2Status fmi2##fn(fmi2Component c) {                           \
        BEGIN(c, fmi2Error);                                                \
        return finish(in, real.fn(in->inner), "fmi2" #fn);                  \
    }
FORWARD0(EnterInitializationMode)
FORWARD0(ExitInitializationMode)
FORWARD0(Terminate)

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN(c, fmi2Error);
    fast_discard_offer();
    fmi2Status st = finish(in, real.Reset(in->inner), "fmi2Reset");
    fast_adopt(in);  /* pythonfmu constructed a new slave: its offer, or none */
    if (st < fmi2Error) {  /* as just instantiated (FMI 2.0; pythonfmu keeps them) */
        in->last_time = NAN;
        in->terminated = 0;
    }
    return st;
}

#define FORWARD_VR(fn, type)                                                            \
    EXPORT fmi2Status fmi2##fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, \
                               type value[]) {                                          \
        BEGIN(c, fmi2Error);                                                            \
        if (nvr > 0 && (vr == NULL || value == NULL)) {                                 \
            say(in, fmi2Error, FAIL_CATEGORY, "fmi2" #fn ": %zu values but a NULL array", \
                nvr);                                                                   \
            return fmi2Error;                                                           \
        }                                                                               \
        return finish(in, real.fn(in->inner, vr, nvr, value), "fmi2" #fn);             \
    }
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                              fmi2Real value[]) {
    BEGIN(c, fmi2Error);
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2GetReal: %zu values but a NULL array", nvr);
        return fmi2Error;
    }
    if (fast_get(in, vr, nvr, value)) return fmi2OK;
    return finish(in, real.GetReal(in->inner, vr, nvr, value), "fmi2GetReal");
}
FORWARD_VR(GetInteger, fmi2Integer)
FORWARD_VR(GetBoolean, fmi2Boolean)
FORWARD_VR(GetString, fmi2String)
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                              const fmi2Real value[]) {
    BEGIN(c, fmi2Error);
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2SetReal: %zu values but a NULL array", nvr);
        return fmi2Error;
    }
    if (fast_set(in, vr, nvr, value)) return fmi2OK;
    return finish(in, real.SetReal(in->inner, vr, nvr, value), "fmi2SetReal");
}
FORWARD_VR(SetInteger, const fmi2Integer)
FORWARD_VR(SetBoolean, const fmi2Boolean)
FORWARD_VR(SetString, const fmi2String)

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) {
    BEGIN(c, fmi2Error);
    return finish(in, real.GetFMUstate(in->inner, state), "fmi2GetFMUstate");
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    BEGIN(c, fmi2Error);
    if (state == NULL) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2SetFMUstate: the state is NULL");
        return fmi2Error;
    }
    return finish(in, real.SetFMUstate(in->inner, state), "fmi2SetFMUstate");
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {
    BEGIN(c, fmi2Error);
    if (state == NULL || *state == NULL) return fmi2OK;
    fmi2Status st = finish(in, real.FreeFMUstate(in->inner, state), "fmi2FreeFMUstate");
    *state = NULL;
    return st;
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state,
                                             size_t* size) {
    BEGIN(c, fmi2Error);
    if (state == NULL || size == NULL) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2SerializedFMUstateSize: NULL argument");
        return fmi2Error;
    }
    return finish(in, real.SerializedFMUstateSize(in->inner, state, size),
                  "fmi2SerializedFMUstateSize");
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state,
                                        fmi2Byte bytes[], size_t size) {
    BEGIN(c, fmi2Error);
    size_t needed = 0;
    if (state == NULL || bytes == NULL) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2SerializeFMUstate: NULL argument");
        return fmi2Error;
    }
    fmi2Status st = real.SerializedFMUstateSize(in->inner, state, &needed);
    if (st != fmi2OK) return finish(in, st, "fmi2SerializeFMUstate");
    if (size < needed) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2SerializeFMUstate: buffer of %zu bytes, "
            "the state needs %zu", size, needed);
        return fmi2Error;
    }
    return finish(in, real.SerializeFMUstate(in->inner, state, bytes, size),
                  "fmi2SerializeFMUstate");
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[],
                                          size_t size, fmi2FMUstate* state) {
    BEGIN(c, fmi2Error);
    if (bytes == NULL || state == NULL) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2DeSerializeFMUstate: NULL argument");
        return fmi2Error;
    }
    fmi2Status st = finish(in, real.DeSerializeFMUstate(in->inner, bytes, size, state),
                           "fmi2DeSerializeFMUstate");
    if (st >= fmi2Error) {
        *state = NULL;
        return st;
    }
    /* {"__malformed__": reason} from the FMU's _fmu_state_from_bytes */
    PyGILState_STATE (*gil_ensure)(void) = dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    void (*gil_release)(PyGILState_STATE) = dlsym(RTLD_DEFAULT, "PyGILState_Release");
    PyObject* (*dict_get)(PyObject*, const char*) = dlsym(RTLD_DEFAULT, "PyDict_GetItemString");
    const char* (*as_utf8)(PyObject*) = dlsym(RTLD_DEFAULT, "PyUnicode_AsUTF8");
    if (!gil_ensure || !gil_release || !dict_get || !as_utf8 || *state == NULL) return st;
    char reason[MSG_MAX] = "";
    PyGILState_STATE g = gil_ensure();
    PyObject* marker = dict_get((PyObject*)*state, "__malformed__");
    if (marker) {
        const char* text = as_utf8(marker);
        snprintf(reason, sizeof reason, "%s", text ? text : "malformed FMU state");
    }
    gil_release(g);
    if (reason[0]) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2DeSerializeFMUstate: %s", reason);
        real.FreeFMUstate(in->inner, state);
        *state = NULL;
        return fmi2Error;
    }
    return st;
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                               const fmi2ValueReference vUnknown[],
                                               size_t nUnknown,
                                               const fmi2ValueReference vKnown[],
                                               size_t nKnown, const fmi2Real dvKnown[],
                                               fmi2Real dvUnknown[]) {
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    BEGIN(c, fmi2Error);
    say(in, fmi2Error, FAIL_CATEGORY, "fmi2GetDirectionalDerivative is not supported "
        "(providesDirectionalDerivative is false)");
    return fmi2Error;
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t nvr, const fmi2Integer order[],
                                              const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    BEGIN(c, fmi2Error);
    say(in, fmi2Error, FAIL_CATEGORY, "fmi2SetRealInputDerivatives is not supported "
        "(canInterpolateInputs is false)");
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t nvr, const fmi2Integer order[],
                                               fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    BEGIN(c, fmi2Error);
    say(in, fmi2Error, FAIL_CATEGORY, "fmi2GetRealOutputDerivatives is not supported "
        "(maxOutputDerivativeOrder is 0)");
    return fmi2Error;
}
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                             fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    BEGIN(c, fmi2Error);
    fmi2Status st;
    if (!fast_step(in, currentCommunicationPoint, communicationStepSize, &st))
        st = real.DoStep(in->inner, currentCommunicationPoint, communicationStepSize,
                         noSetFMUStatePriorToCurrentPoint);
    if (st == fmi2OK) {  /* pythonfmu's bookkeeping (fmi2.cpp), for every step taken */
        in->last_time = currentCommunicationPoint + communicationStepSize;
    } else if (st == fmi2Discard) {
        in->last_time = currentCommunicationPoint;
        in->terminated = 1;
    }
    return finish(in, st, "fmi2DoStep");
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    BEGIN(c, fmi2Error);
    say(in, fmi2Error, FAIL_CATEGORY, "fmi2CancelStep: fmi2DoStep never returns fmi2Pending");
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
    BEGIN(c, fmi2Error);
    return finish(in, real.GetStatus(in->inner, s, value), "fmi2GetStatus");
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    BEGIN(c, fmi2Error);
    if (value == NULL) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2GetRealStatus: value is NULL");
        return fmi2Error;
    }
    if (s == fmi2LastSuccessfulTime) {  /* kept here (see fmi2DoStep) */
        *value = in->last_time;
        return fmi2OK;
    }
    return finish(in, real.GetRealStatus(in->inner, s, value), "fmi2GetRealStatus");
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                       fmi2Integer* value) {
    BEGIN(c, fmi2Error);
    return real.GetIntegerStatus(in->inner, s, value);
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                       fmi2Boolean* value) {
    BEGIN(c, fmi2Error);
    if (value == NULL) {
        say(in, fmi2Error, FAIL_CATEGORY, "fmi2GetBooleanStatus: value is NULL");
        return fmi2Error;
    }
    if (s == fmi2Terminated) {  /* kept here (see fmi2DoStep) */
        *value = in->terminated ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return real.GetBooleanStatus(in->inner, s, value);
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                      fmi2String* value) {
    BEGIN(c, fmi2Error);
    return real.GetStringStatus(in->inner, s, value);
}
