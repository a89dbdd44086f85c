/* A fuzz of an rftc FMU's fmi2 functions (tests/fmu_fuzz.py builds it with the FMU's
 * sources under AddressSanitizer and UBSan): CALLS calls in a random order, with random
 * value references (valid and not), values (NaN, +-inf, 1e300, tiny, ordinary), start
 * times and step sizes, fmi2Reset, state save/restore, (de)serialization of saved and of
 * random bytes, several instances. Every pointer argument the caller owes (arrays as
 * long as nvr, a buffer of the stated size) is honest: the fuzz attacks the FMU's checks,
 * not the caller's side of the contract. Exit status 0 and the line
 * "fuzz: CALLS calls, ..." when no call crashed, hung or tripped a sanitizer; a call that
 * does not return within the alarm (RFTC_FUZZ_ALARM seconds, default 30) kills the run.
 *
 * usage: fmu_fuzz GUID CALLS SEED NVR_MAX
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

static uint64_t rng_state;
static volatile long at_call = -1;
static volatile unsigned at_op = 0;
static volatile double at_h = 0.0, at_t = 0.0;

static void on_alarm(int sig)
{
    char line[200];
    int n = snprintf(line, sizeof line, "fuzz: call %ld (op %u, t %.17g, h %.17g) did not return within the alarm\n", at_call, at_op, at_t, at_h);
    (void)sig;
    if (n > 0) (void)!write(2, line, (size_t)n);
    _exit(3);
}

static uint64_t next_u64(void)
{ /* splitmix64 */
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static unsigned pick(unsigned n) { return (unsigned)(next_u64() % n); }

static double any_real(void)
{
    static const double special[] = {0.0, -0.0, 1.0, -1.0, 1e-4, 1e-300, 1e300, -1e300, 1e20, -1e20, 1e15, 5e-324, 1.7976931348623157e308};
    switch (pick(6)) {
    case 0: return NAN;
    case 1: return pick(2) ? INFINITY : -INFINITY;
    case 2: return special[pick(sizeof special / sizeof special[0])];
    case 3: { uint64_t bits = next_u64(); double d; memcpy(&d, &bits, sizeof d); return d; }
    default: return ((double)(next_u64() >> 11) / 9007199254740992.0 - 0.5) * 2.0 * pow(10.0, (double)pick(8) - 4.0);
    }
}

static double any_step(double ts)
{
    switch (pick(8)) {
    case 0: return any_real();
    case 1: return 0.0;
    case 2: return ts * (double)(1 + pick(5));
    case 3: return ts * 0.5;
    case 4: return ts * 1e6 * (pick(64) ? 1.0000001 : 1.0); /* just above the bound; rarely the bound itself (1e6 samples) */
    default: return ts;
    }
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category, fmi2String message, ...)
{
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    if (message == NULL) abort(); /* the FMU must always say why */
}

static void *allocate(size_t n, size_t size) { return calloc(n, size); }

#define INSTANCES 3
#define STATES 4

int main(int argc, char **argv)
{
    fmi2CallbackFunctions cb = {logger, allocate, free, NULL, NULL};
    fmi2Component inst[INSTANCES] = {NULL, NULL, NULL};
    fmi2FMUstate saved[INSTANCES][STATES];
    double now[INSTANCES] = {0, 0, 0};
    const char *guid;
    long calls, i, counts[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    unsigned nvr_max, alarm_s = 30;
    double ts = 1e-4;
    if (argc != 6) {
        fprintf(stderr, "usage: fmu_fuzz GUID CALLS SEED NVR_MAX TS\n");
        return 2;
    }
    guid = argv[1];
    calls = atol(argv[2]);
    rng_state = (uint64_t)strtoull(argv[3], NULL, 10);
    nvr_max = (unsigned)atoi(argv[4]);
    ts = atof(argv[5]);
    if (getenv("RFTC_FUZZ_ALARM")) alarm_s = (unsigned)atoi(getenv("RFTC_FUZZ_ALARM"));
    memset(saved, 0, sizeof saved);
    signal(SIGALRM, on_alarm);
    for (i = 0; i < calls; ++i) {
        unsigned w = pick(INSTANCES);
        fmi2Component c = inst[w];
        unsigned op = pick(20);
        fmi2Status st = fmi2OK;
        alarm(alarm_s); /* one call that does not return kills the run (SIGALRM) */
        if (c == NULL && op != 0) op = 0;
        at_call = i;
        at_op = op;
        switch (op) {
        case 0:
            if (c != NULL) {
                int j;
                for (j = 0; j < STATES; ++j) fmi2FreeFMUstate(c, &saved[w][j]);
                fmi2FreeInstance(c);
            }
            inst[w] = fmi2Instantiate("fuzz", pick(4) ? fmi2CoSimulation : fmi2ModelExchange, pick(8) ? guid : "{bad}", NULL, &cb, 0, (fmi2Boolean)pick(2));
            now[w] = 0;
            break;
        case 1: {
            double t0 = pick(2) ? any_real() : 0.0;
            st = fmi2SetupExperiment(c, (fmi2Boolean)pick(2), any_real(), t0, (fmi2Boolean)pick(2), any_real());
            if (st == fmi2OK) now[w] = t0;
            break;
        }
        case 2: st = fmi2EnterInitializationMode(c); break;
        case 3: st = fmi2ExitInitializationMode(c); break;
        case 4: case 5: case 6: {
            double h = any_step(ts), t = pick(10) ? now[w] : any_real();
            at_h = h;
            at_t = t;
            st = fmi2DoStep(c, t, h, (fmi2Boolean)pick(2));
            if (st == fmi2OK) now[w] = t + h;
            break;
        }
        case 7: case 8: {
            fmi2ValueReference vr[64];
            fmi2Real v[64];
            size_t n = pick(nvr_max + 1), k;
            for (k = 0; k < n; ++k) {
                vr[k] = pick(4) ? pick(40) : (fmi2ValueReference)next_u64();
                v[k] = any_real();
            }
            st = op == 7 ? fmi2SetReal(c, vr, n, v) : fmi2GetReal(c, vr, n, v);
            break;
        }
        case 9: {
            fmi2ValueReference vr[64];
            fmi2Integer v[64];
            size_t n = pick(nvr_max + 1), k;
            for (k = 0; k < n; ++k) vr[k] = pick(4) ? pick(40) : (fmi2ValueReference)next_u64();
            st = fmi2GetInteger(c, vr, n, v);
            if (pick(2)) st = fmi2SetInteger(c, vr, n, v);
            break;
        }
        case 10: st = fmi2Terminate(c); break;
        case 11: st = fmi2Reset(c); if (st == fmi2OK) now[w] = 0; break;
        case 12: st = fmi2GetFMUstate(c, &saved[w][pick(STATES)]); break;
        case 13: {
            unsigned j = pick(STATES);
            if (saved[w][j] != NULL) st = fmi2SetFMUstate(c, saved[w][j]);
            break;
        }
        case 14: {
            unsigned j = pick(STATES);
            size_t size = 0;
            if (saved[w][j] == NULL) break;
            st = fmi2SerializedFMUstateSize(c, saved[w][j], &size);
            if (st == fmi2OK && size > 0 && size < 1u << 20) {
                fmi2Byte *buf = (fmi2Byte *)malloc(size);
                size_t k;
                fmi2FMUstate back = NULL;
                st = fmi2SerializeFMUstate(c, saved[w][j], buf, size);
                if (pick(2)) for (k = 0; k < 1 + pick(8); ++k) buf[pick((unsigned)size)] = (fmi2Byte)next_u64(); /* damage */
                if (pick(4) == 0) for (k = 0; k < size; ++k) buf[k] = (fmi2Byte)next_u64(); /* random bytes */
                st = fmi2DeSerializeFMUstate(c, buf, pick(8) ? size : size - 1, &back);
                if (st == fmi2OK) st = fmi2SetFMUstate(c, back);
                fmi2FreeFMUstate(c, &back);
                free(buf);
            }
            break;
        }
        case 15: st = fmi2FreeFMUstate(c, &saved[w][pick(STATES)]); break;
        case 16: st = fmi2SetDebugLogging(c, (fmi2Boolean)pick(2), 0, NULL); break;
        case 17: {
            fmi2Status s;
            fmi2Real r;
            st = fmi2GetStatus(c, fmi2DoStepStatus, &s);
            st = fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &r);
            st = fmi2CancelStep(c);
            break;
        }
        case 18: {
            fmi2ValueReference vr[1] = {pick(40)};
            fmi2Boolean b[1];
            fmi2String s[1];
            st = fmi2GetBoolean(c, vr, 1, b);
            st = fmi2GetString(c, vr, 1, s);
            st = fmi2SetBoolean(c, vr, 1, b);
            break;
        }
        default: {
            /* a whole proper run of a few steps, so that the fuzz also reaches deep states */
            fmi2ValueReference vr[1] = {0};
            fmi2Real v[1];
            int k;
            st = fmi2Reset(c);
            if (st != fmi2OK) break;
            now[w] = 0;
            if (fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) != fmi2OK) break;
            if (fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) break;
            for (k = 0; k < 20; ++k) {
                v[0] = any_real();
                fmi2SetReal(c, vr, 1, v);
                if (fmi2DoStep(c, now[w], ts, 1) == fmi2OK) now[w] += ts;
            }
            break;
        }
        }
        counts[st < 8 && st >= 0 ? st : 7] += 1;
    }
    alarm(0);
    for (i = 0; i < INSTANCES; ++i) {
        int j;
        if (inst[i] == NULL) continue;
        for (j = 0; j < STATES; ++j) fmi2FreeFMUstate(inst[i], &saved[i][j]);
        fmi2FreeInstance(inst[i]);
    }
    printf("fuzz: %ld calls, %ld fmi2OK, %ld fmi2Error, %ld other\n", calls, counts[fmi2OK], counts[fmi2Error], calls - counts[fmi2OK] - counts[fmi2Error]);
    return 0;
}
