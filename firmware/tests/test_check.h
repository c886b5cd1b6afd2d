/**
 * @file    test_check.h
 * @brief   Pass/fail counting shared by the plain-C test programs (tests/test_*.c).
 *
 * Each test program includes this header once; check() counts a result and prints the failing
 * ones, check_summary() prints "<name>: P passed, F failed" (the line tests/test_fixmath_c.py
 * looks for) and returns the exit status.
 */
#ifndef TEST_CHECK_H
#define TEST_CHECK_H

#include <stdio.h>

static int g_passed = 0;
static int g_failed = 0;

/* Count one result; a failure prints the line, the expression and the two values. */
static void check(int ok, const char *what, int line, long long got, long long want)
{
    if (ok != 0)
    {
        g_passed++;
    }
    else
    {
        g_failed++;
        printf("FAIL line %d: %s: got %lld, want %lld\n", line, what, got, want);
    }
}

/* Print the totals; 0 when everything passed, else 1 (the exit status of the program). */
static int check_summary(const char *name)
{
    printf("%s: %d passed, %d failed\n", name, g_passed, g_failed);
    return (g_failed == 0) ? 0 : 1;
}

#define CHECK(cond) check((cond) ? 1 : 0, #cond, __LINE__, 0, 1)

#endif /* TEST_CHECK_H */
