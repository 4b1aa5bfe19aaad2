/* A small FMI 2.0 Co-Simulation host, built for Linux (cc) and for Windows (MinGW-w64, run
 * under Wine) from this one file: loads the FMU's library from an unzipped FMU, runs
 * instantiate -> setup -> init -> 10 steps (an input changed after 5) with a state taken,
 * serialised and read back after 5, replays steps 6 to 10 from it, frees, unloads, and keeps
 * running for a while.
 *
 *     fmu_host LIBRARY RESOURCE_URI GUID N_REALS INPUT_VR INPUT_VALUE
 *
 * stdout: the outputs, identical on every platform (doubles printed with %.17g, which reads
 * back to the same bits). stderr: the thread counts, which differ by platform. Exits non-zero
 * on any failed call, on a replay that differs, on a logger called on a thread that did not
 * make the call, and on worker threads left after the last fmi2FreeInstance. */
#define __USE_MINGW_ANSI_STDIO 1 /* C99 printf on Windows: the same digits as glibc */
#ifndef _WIN32
#define _POSIX_C_SOURCE 200809L /* nanosleep */
#endif
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"

#ifdef _WIN32
#include <windows.h>
#include <tlhelp32.h>
typedef HMODULE lib_t;
static lib_t lib_open(const char *path) { return LoadLibraryA(path); }
static void *lib_sym(lib_t l, const char *name) { return (void *)GetProcAddress(l, name); }
static int lib_close(lib_t l) { return FreeLibrary(l) ? 0 : -1; }
static unsigned long this_thread(void) { return GetCurrentThreadId(); }
static void sleep_ms(int ms) { Sleep(ms); }
/* Every thread of this process (Windows has no portable way to tell whose they are). */
static int count_threads(void) {
    HANDLE snap = CreateToolhelp32Snapshot(TH32CS_SNAPTHREAD, 0);
    if (snap == INVALID_HANDLE_VALUE) return -1;
    THREADENTRY32 t;
    t.dwSize = sizeof t;
    int n = 0;
    DWORD me = GetCurrentProcessId();
    for (BOOL ok = Thread32First(snap, &t); ok; ok = Thread32Next(snap, &t))
        if (t.th32OwnerProcessID == me) n++;
    CloseHandle(snap);
    return n;
}
#define COUNTS_ALL_THREADS 1
#else
#include <dirent.h>
#include <dlfcn.h>
#include <pthread.h>
#include <time.h>
typedef void *lib_t;
static lib_t lib_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *lib_sym(lib_t l, const char *name) { return dlsym(l, name); }
static int lib_close(lib_t l) { return dlclose(l); }
static unsigned long this_thread(void) { return (unsigned long)pthread_self(); }
static void sleep_ms(int ms) {
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}
/* The library's threads, by the names it gives them ("sph-thermal-0", ...). */
static int count_threads(void) {
    DIR *d = opendir("/proc/self/task");
    if (!d) return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (e->d_name[0] == '.') continue;
        char path[300], name[64] = "";
        snprintf(path, sizeof path, "/proc/self/task/%s/comm", e->d_name);
        FILE *f = fopen(path, "r");
        if (!f) continue;
        if (fgets(name, sizeof name, f) && strncmp(name, "sph-thermal-", 12) == 0) n++;
        fclose(f);
    }
    closedir(d);
    return n;
}
/* Whether a file whose path contains `part` is still mapped into this process. */
static int mapped(const char *part) {
    FILE *f = fopen("/proc/self/maps", "r");
    if (!f) return -1;
    char line[4096];
    int found = 0;
    while (fgets(line, sizeof line, f))
        if (strstr(line, part)) found = 1;
    fclose(f);
    return found;
}
#define COUNTS_ALL_THREADS 0
#endif

/* The FMI 2.0 types this host needs, written out (no headers needed). */
typedef void *fmi2Component;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static unsigned long host_thread;
static int log_calls, log_elsewhere;

static void logger(void *env, const char *name, fmi2Status status, const char *category,
                   const char *fmt, ...) {
    (void)env;
    log_calls++;
    if (this_thread() != host_thread) log_elsewhere++;
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "[%s %s %d] ", name, category, (int)status);
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

/* FNV-1a of a byte string: the serialised state's fingerprint. */
static uint64_t fnv1a(const fmi2Byte *p, size_t n) {
    uint64_t h = 0xcbf29ce484222325ULL;
    for (size_t i = 0; i < n; i++) h = (h ^ (unsigned char)p[i]) * 0x100000001b3ULL;
    return h;
}

#define MAX_REALS 256
#define BIND(var, name)                                     \
    var = (void *)lib_sym(lib, name);                       \
    CHECK(var != NULL, "%s is not exported", name)

int main(int argc, char **argv) {
    CHECK(argc == 7, "usage: fmu_host LIBRARY RESOURCE_URI GUID N_REALS INPUT_VR INPUT_VALUE");
    const char *library = argv[1], *uri = argv[2], *guid = argv[3];
    int n = atoi(argv[4]);
    fmi2ValueReference input = (fmi2ValueReference)atoi(argv[5]);
    double input_value = strtod(argv[6], NULL);
    CHECK(n > 0 && n <= MAX_REALS, "N_REALS %d", n);
    host_thread = this_thread();

    int threads_before = count_threads();
    lib_t lib = lib_open(library);
    CHECK(lib != NULL, "cannot load %s", library);

    const char *(*getVersion)(void);
    const char *(*getTypesPlatform)(void);
    fmi2Component (*instantiate)(const char *, int, const char *, const char *,
                                 const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
    void (*freeInstance)(fmi2Component);
    fmi2Status (*setDebugLogging)(fmi2Component, fmi2Boolean, size_t, const char *const *);
    fmi2Status (*setupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                                  fmi2Real);
    fmi2Status (*enterInit)(fmi2Component);
    fmi2Status (*exitInit)(fmi2Component);
    fmi2Status (*terminate)(fmi2Component);
    fmi2Status (*getReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
    fmi2Status (*setReal)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
    fmi2Status (*doStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    fmi2Status (*getState)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*setState)(fmi2Component, fmi2FMUstate);
    fmi2Status (*freeState)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*stateSize)(fmi2Component, fmi2FMUstate, size_t *);
    fmi2Status (*serialize)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
    fmi2Status (*deserialize)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *);
    BIND(getVersion, "fmi2GetVersion");
    BIND(getTypesPlatform, "fmi2GetTypesPlatform");
    BIND(instantiate, "fmi2Instantiate");
    BIND(freeInstance, "fmi2FreeInstance");
    BIND(setDebugLogging, "fmi2SetDebugLogging");
    BIND(setupExperiment, "fmi2SetupExperiment");
    BIND(enterInit, "fmi2EnterInitializationMode");
    BIND(exitInit, "fmi2ExitInitializationMode");
    BIND(terminate, "fmi2Terminate");
    BIND(getReal, "fmi2GetReal");
    BIND(setReal, "fmi2SetReal");
    BIND(doStep, "fmi2DoStep");
    BIND(getState, "fmi2GetFMUstate");
    BIND(setState, "fmi2SetFMUstate");
    BIND(freeState, "fmi2FreeFMUstate");
    BIND(stateSize, "fmi2SerializedFMUstateSize");
    BIND(serialize, "fmi2SerializeFMUstate");
    BIND(deserialize, "fmi2DeSerializeFMUstate");
    printf("version %s, types platform %s\n", getVersion(), getTypesPlatform());

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("host", 1 /* fmi2CoSimulation */, guid, uri, &cb, 0, 0);
    CHECK(c != NULL, "fmi2Instantiate failed (%s, %s)", uri, guid);
    const char *categories[] = {"logCalls"};
    CHECK(setDebugLogging(c, 1, 1, categories) == fmi2OK, "fmi2SetDebugLogging");
    CHECK(setupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == fmi2OK, "fmi2SetupExperiment");
    CHECK(enterInit(c) == fmi2OK, "fmi2EnterInitializationMode");
    CHECK(exitInit(c) == fmi2OK, "fmi2ExitInitializationMode");
    int threads_running = count_threads();

    fmi2ValueReference vr[MAX_REALS];
    for (int i = 0; i < n; i++) vr[i] = (fmi2ValueReference)i;
    fmi2Real first[MAX_REALS], again[MAX_REALS];
    const double h = 0.01;
    fmi2FMUstate state = NULL;
    fmi2Byte *bytes = NULL;
    size_t size = 0;
    for (int k = 0; k < 10; k++) {
        if (k == 5) {
            CHECK(getState(c, &state) == fmi2OK, "fmi2GetFMUstate");
            CHECK(stateSize(c, state, &size) == fmi2OK && size > 0, "fmi2SerializedFMUstateSize");
            bytes = malloc(size);
            CHECK(bytes != NULL, "malloc");
            CHECK(serialize(c, state, bytes, size) == fmi2OK, "fmi2SerializeFMUstate");
            CHECK(freeState(c, &state) == fmi2OK, "fmi2FreeFMUstate");
            printf("state after 5 steps: %lu bytes, fnv1a %016llx\n", (unsigned long)size,
                   (unsigned long long)fnv1a(bytes, size));
            CHECK(setReal(c, &input, 1, &input_value) == fmi2OK, "fmi2SetReal");
        }
        CHECK(doStep(c, k * h, h, 1) == fmi2OK, "fmi2DoStep %d", k);
        CHECK(getReal(c, vr, (size_t)n, first) == fmi2OK, "fmi2GetReal");
        printf("step %d:", k + 1);
        for (int i = 0; i < n; i++) printf(" %.17g", first[i]);
        printf("\n");
    }

    /* Back to step 5 from the serialised bytes, then the same five steps again. */
    fmi2FMUstate restored = NULL;
    CHECK(deserialize(c, bytes, size, &restored) == fmi2OK, "fmi2DeSerializeFMUstate");
    CHECK(setState(c, restored) == fmi2OK, "fmi2SetFMUstate");
    CHECK(freeState(c, &restored) == fmi2OK, "fmi2FreeFMUstate");
    CHECK(setReal(c, &input, 1, &input_value) == fmi2OK, "fmi2SetReal");
    for (int k = 5; k < 10; k++) CHECK(doStep(c, k * h, h, 1) == fmi2OK, "replay step %d", k);
    CHECK(getReal(c, vr, (size_t)n, again) == fmi2OK, "fmi2GetReal");
    CHECK(memcmp(first, again, sizeof(fmi2Real) * (size_t)n) == 0, "the replay differs");
    printf("replay from the serialised state: identical\n");
    free(bytes);

    CHECK(terminate(c) == fmi2OK, "fmi2Terminate");
    freeInstance(c);
    printf("logger: %d messages, %d from another thread\n", log_calls, log_elsewhere);
    CHECK(log_calls > 0 && log_elsewhere == 0, "the logger ran on another thread");
    int threads_freed = count_threads();
    CHECK(lib_close(lib) == 0, "cannot unload %s", library);
    int threads_unloaded = count_threads();
#if COUNTS_ALL_THREADS
    fprintf(stderr, "threads (all of the process): before load %d, running %d, after free %d, after unload %d\n",
            threads_before, threads_running, threads_freed, threads_unloaded);
#else
    int still_mapped = mapped(library);
    fprintf(stderr, "library threads: before load %d, running %d, after free %d, after unload %d; library mapped after unload: %s\n",
            threads_before, threads_running, threads_freed, threads_unloaded,
            still_mapped ? "yes" : "no");
#endif
    CHECK(threads_running > threads_before, "no worker threads while running (%d, %d)",
          threads_before, threads_running);
#ifndef REPORT_ONLY /* -DREPORT_ONLY: only report the threads (to try a library without the fix) */
    CHECK(threads_freed == threads_before, "threads left after the last fmi2FreeInstance: %d, before %d",
          threads_freed, threads_before);
#endif
    /* Keep running: a thread left in the unloaded image would crash the process now. */
    sleep_ms(1000);
#ifndef REPORT_ONLY
    CHECK(count_threads() == threads_before, "threads after the pause: %d", count_threads());
#endif
    printf("unloaded, still running\n");
    return 0;
}
