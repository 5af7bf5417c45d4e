/*
 * test_fuzz.c -- the kernel fuzz of fuzz.h as a bounded, deterministic random run: RG_FUZZ_CASES
 * cases (default 400) from a splitmix64 stream with a fixed seed (RG_FUZZ_SEED), stopping early
 * after RG_FUZZ_SECONDS (default 60).  Half the cases draw few extreme values, so that they get
 * past the parameter check into rg_create and the run; the other half draw them freely.  make
 * test runs it under ASan and UBSan (make fuzz-quick); make fuzz-kernel runs it for longer when
 * libFuzzer is not available.  A broken contract aborts with the parameters printed.
 */
#include "harness.h"
#include "fuzz.h"

static uint64_t splitmix(uint64_t *state)
{
    uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double env_or(const char *name, double fallback)
{
    const char *s = getenv(name);
    return s != NULL ? atof(s) : fallback;
}

static void test_fuzz(void)
{
    uint64_t state = (uint64_t)env_or("RG_FUZZ_SEED", 20261215.0);
    double cases = env_or("RG_FUZZ_CASES", 400.0), seconds = env_or("RG_FUZZ_SECONDS", 60.0);
    fuzz_stats st = {0};
    uint8_t data[256];
    double t0 = fuzz_now();
    for (uint64_t k = 0; (double)k < cases && fuzz_now() - t0 < seconds; k++) {
        for (size_t i = 0; i < sizeof data; i += 8) {
            uint64_t r = splitmix(&state);
            memcpy(data + i, &r, 8);
        }
        if (k % 2 == 0)
            data[0] %= 8; /* few extreme values */
        fuzz_one(data, sizeof data, &st);
    }
    printf("  fuzz: %llu cases in %.1f s, %llu valid, %llu created, %llu equilibrated, %llu "
           "budgeted calls, %llu events, slowest call %.3f s, %llu numeric errors\n",
           (unsigned long long)st.cases, fuzz_now() - t0, (unsigned long long)st.valid,
           (unsigned long long)st.created, (unsigned long long)st.equilibrated,
           (unsigned long long)st.calls, (unsigned long long)st.events, st.slowest_s,
           (unsigned long long)st.numeric);
    CHECK(st.cases > 0 && st.created > 0 && st.equilibrated > 0);
}

int main(void)
{
    RUN(test_fuzz);
    DONE();
}
