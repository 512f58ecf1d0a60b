/* tcheck.h - the minimal C test harness of terrascene.
 *
 *   TEST(name) { CHECK(x); CHECK_NEAR(a, b, tol); CHECK_EQ_INT(a, b); }
 *   int main(void) { RUN(name); ...; return tcheck_summary("module"); }
 *
 * A failed CHECK marks the test failed and goes on.  The summary prints
 * "<module>: N passed, N failed" and returns the exit status. */
#ifndef TCHECK_H
#define TCHECK_H
#include <math.h>
#include <stdio.h>
#include <string.h>

static int tcheck_failed_ = 0, tcheck_pass_ = 0, tcheck_fail_ = 0;
static const char *tcheck_name_ = "";

#define TEST(name) static void name(void)
#define RUN(name)                                                                  \
    do {                                                                           \
        tcheck_failed_ = 0;                                                        \
        tcheck_name_ = #name;                                                      \
        name();                                                                    \
        if (tcheck_failed_) {                                                      \
            tcheck_fail_++;                                                        \
            fprintf(stderr, "FAIL %s\n", #name);                                   \
        } else {                                                                   \
            tcheck_pass_++;                                                        \
        }                                                                          \
    } while (0)
#define CHECK(c)                                                                   \
    do {                                                                           \
        if (!(c)) {                                                                \
            fprintf(stderr, "%s:%d: %s: CHECK(%s) failed\n", __FILE__, __LINE__,   \
                    tcheck_name_, #c);                                             \
            tcheck_failed_ = 1;                                                    \
        }                                                                          \
    } while (0)
#define CHECK_MSG(c, ...)                                                          \
    do {                                                                           \
        if (!(c)) {                                                                \
            fprintf(stderr, "%s:%d: %s: CHECK(%s) failed: ", __FILE__, __LINE__,   \
                    tcheck_name_, #c);                                             \
            fprintf(stderr, __VA_ARGS__);                                          \
            fputc('\n', stderr);                                                   \
            tcheck_failed_ = 1;                                                    \
        }                                                                          \
    } while (0)
#define CHECK_NEAR(a, b, tol)                                                      \
    do {                                                                           \
        double a_ = (double)(a), b_ = (double)(b), t_ = (double)(tol);             \
        if (!(fabs(a_ - b_) <= t_)) {                                              \
            fprintf(stderr, "%s:%d: %s: |%s - %s| = |%.17g - %.17g| > %g\n",       \
                    __FILE__, __LINE__, tcheck_name_, #a, #b, a_, b_, t_);          \
            tcheck_failed_ = 1;                                                    \
        }                                                                          \
    } while (0)
#define CHECK_EQ_INT(a, b)                                                         \
    do {                                                                           \
        long long a_ = (long long)(a), b_ = (long long)(b);                        \
        if (a_ != b_) {                                                            \
            fprintf(stderr, "%s:%d: %s: %s == %lld, expected %s == %lld\n",        \
                    __FILE__, __LINE__, tcheck_name_, #a, a_, #b, b_);             \
            tcheck_failed_ = 1;                                                    \
        }                                                                          \
    } while (0)

static int tcheck_summary(const char *module)
{
    printf("%s: %d passed, %d failed\n", module, tcheck_pass_, tcheck_fail_);
    return tcheck_fail_ ? 1 : 0;
}
#endif
