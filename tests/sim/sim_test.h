/* Shared helpers of the sim tests: cmocka with one case per ctest entry ("prog CASE"), drive helpers. */
#ifndef ECAV_SIM_TEST_H
#define ECAV_SIM_TEST_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

/* Run the case named argv[1] (all cases without an argument); an unknown name fails. */
static inline int sim_test_run(const char *group, const struct CMUnitTest *tests, size_t n, int argc,
                               char **argv)
{
    if (argc < 2)
        return _cmocka_run_group_tests(group, tests, n, NULL, NULL);
    for (size_t i = 0; i < n; i++) {
        if (strcmp(tests[i].name, argv[1]) == 0)
            return _cmocka_run_group_tests(group, &tests[i], 1, NULL, NULL);
    }
    fprintf(stderr, "%s: no test case \"%s\"\n", group, argv[1]);
    return 1;
}

#define SIM_TEST_MAIN(group, tests)                                                                          \
    int main(int argc, char **argv)                                                                          \
    {                                                                                                        \
        return sim_test_run(group, tests, sizeof(tests) / sizeof(tests[0]), argc, argv);                     \
    }

/* assert |a - b| <= tol, printing both */
#define assert_near(a, b, tol)                                                                               \
    do {                                                                                                     \
        double a_ = (a), b_ = (b), t_ = (tol);                                                               \
        if (!(fabs(a_ - b_) <= t_))                                                                          \
            fail_msg("%s = %.6g, expected %.6g +- %.3g", #a, a_, b_, t_);                                    \
    } while (0)

#endif
