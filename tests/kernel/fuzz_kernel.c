/*
 * fuzz_kernel.c -- the libFuzzer target of the kernel fuzz (fuzz.h): make fuzz-kernel builds it
 * with clang -fsanitize=fuzzer,address,undefined and runs it for FUZZ_SECONDS.
 */
#include "fuzz.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_stats stats = {0};
    fuzz_one(data, size, &stats);
    return 0;
}
