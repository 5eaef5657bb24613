/* Helpers shared by the ecav command-line programs: strict number parsing, an option scanner that lets
 * negative numbers through as arguments, and printing of untrusted strings. Private to clients/. */
#ifndef ECAV_CLI_UTIL_H
#define ECAV_CLI_UTIL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

/* Parse a finite double; the whole string must be the number (no blanks, no trailing text).
 * Returns 0, or -EINVAL with *ret_why set to a static explanation. */
int cli_parse_double(const char *s, double *ret, const char **ret_why);

/* Parse a decimal unsigned integer in [min, max] (digits only: no sign, no blanks, no trailing text). */
int cli_parse_u64(const char *s, uint64_t min, uint64_t max, uint64_t *ret, const char **ret_why);

struct cli_opt {
    const char *name; /* long name without "--" */
    char short_name;  /* 0: none */
    bool has_arg;
    int id;
};

#define CLI_END        0  /* no arguments left */
#define CLI_POSITIONAL -1 /* *ret_arg is a positional argument */
#define CLI_ERROR      -2 /* message in err */

/* Scan argv[sc->idx]: returns an option id (with its argument in *ret_arg), CLI_POSITIONAL, CLI_END or
 * CLI_ERROR (message in err). Accepts "--name value", "--name=value", "-x value"; "--" ends the options; an
 * argument that parses as a number ("-1.5", "-inf") is positional, so negative positions need no "--". */
struct cli_scan {
    int idx;               /* next argv index; start at 1 */
    bool only_positionals; /* "--" was seen */
};
int cli_next(struct cli_scan *sc, int argc, char **argv, const struct cli_opt *opts, const char **ret_arg,
             char *err, size_t errsize);

/* Copy src to dst (size > 0, always NUL-terminated, truncated at a character boundary), replacing control
 * characters, bytes that are not valid UTF-8 (and, with ascii_only, every non-ASCII character) by '?':
 * strings from the network are shown on terminals and put into JSON. */
void cli_sanitize(char *dst, size_t size, const char *src, bool ascii_only);

/* Tell the user that ecav_client_create failed with err on domain (DDS_DOMAIN_DEFAULT: the default one). */
void cli_report_join_error(const char *prog, uint32_t domain, int err);

#endif
