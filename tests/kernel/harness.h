/*
 * harness.h -- a minimal test harness for the kernel's C tests.  Each test binary defines test
 * functions, registers them in main with RUN(name), and ends with DONE(), which prints the closing
 * line "N passed, N failed" and returns non-zero when anything failed.
 */
#ifndef RG_HARNESS_H
#define RG_HARNESS_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int harness_failures_in_test;
static int harness_passed, harness_failed;

#define CHECK(cond)                                                                              \
    do {                                                                                         \
        if (!(cond)) {                                                                           \
            fprintf(stderr, "  %s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);           \
            harness_failures_in_test++;                                                          \
        }                                                                                        \
    } while (0)

/* |a - b| <= tol, with both values printed on failure */
#define CHECK_CLOSE(a, b, tol)                                                                   \
    do {                                                                                         \
        double ca_ = (a), cb_ = (b), ct_ = (tol);                                                \
        if (!(fabs(ca_ - cb_) <= ct_)) {                                                         \
            fprintf(stderr, "  %s:%d: |%s - %s| = |%.17g - %.17g| = %.3g > %.3g\n", __FILE__,    \
                    __LINE__, #a, #b, ca_, cb_, fabs(ca_ - cb_), ct_);                           \
            harness_failures_in_test++;                                                          \
        }                                                                                        \
    } while (0)

#define RUN(fn)                                                                                  \
    do {                                                                                         \
        harness_failures_in_test = 0;                                                            \
        fn();                                                                                    \
        if (harness_failures_in_test == 0) {                                                     \
            harness_passed++;                                                                    \
            printf("ok    %s\n", #fn);                                                           \
        } else {                                                                                 \
            harness_failed++;                                                                    \
            printf("FAIL  %s\n", #fn);                                                           \
        }                                                                                        \
        fflush(stdout);                                                                          \
    } while (0)

#define DONE()                                                                                   \
    do {                                                                                         \
        printf("%s: %d passed, %d failed\n", __FILE__, harness_passed, harness_failed);         \
        return harness_failed == 0 && harness_passed > 0 ? 0 : 1;                               \
    } while (0)

/* 1 when the environment asks for the quick variant (sanitizer builds) */
static inline int harness_quick(void) { return getenv("RG_TEST_QUICK") != NULL; }
/* 1 when the slow validations are asked for (make validate) */
static inline int harness_validate(void) { return getenv("RG_VALIDATE") != NULL; }

/* 1 if c can be part of a field name */
static inline int is_word_char(char c)
{
    return c == '_' || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
}

/* 1 if field occurs in msg as a whole word (so that "mu" does not match "must") */
static inline int names_field(const char *msg, const char *field)
{
    size_t len = strlen(field);
    for (const char *s = strstr(msg, field); s != NULL; s = strstr(s + 1, field))
        if ((s == msg || !is_word_char(s[-1])) && !is_word_char(s[len]))
            return 1;
    return 0;
}

#endif /* RG_HARNESS_H */
