/* ecavexp: run one thesis experiment (Chapter 6) on an ecavd valve from an experiment file, record its
 * telemetry, and save the result as JSON and plots. */
#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <ini.h>
#include <jansson.h>

#include "cli_util.h"
#include "ecav/client.h"

#define PROG              "ecavexp"
#define DEFAULT_VALVE     "v1"
#define DEFAULT_OUT       "."
#define DEFAULT_TIMEOUT_S 10.0
#define MAX_TIMEOUT_S     86400.0
#define MAX_DOMAIN_ID     232
#define POLL_MS           100
#define TAIL_NS           1000000000LL /* after the result: wait this long for the last telemetry */
#define MAX_ARROW_EVENTS  64           /* events marked on the timeline plot */
#define EXIT_COMPLETED    0
#define EXIT_FAILED       1 /* rejected, aborted, faulted */
#define EXIT_USAGE        2 /* usage or experiment-file error */
#define EXIT_NO_SERVICE   3
#define EXIT_LOCAL        4

/* Limits the service applies too (service/include/ecav/experiment.h); checked here so that a file error
 * points at its line. What depends on the valve (stroke, drive limits) is the service's to check. */
#define LIM_SETTLE_MIN 1.0
#define LIM_SETTLE_MAX 60000.0
#define LIM_PERIOD_MIN 2.0
#define LIM_PERIOD_MAX 60000.0
#define LIM_DWELL_MIN  10.0
#define LIM_DWELL_MAX  60000.0
#define LIM_FLOW_MAX   100.0
#define LIM_FREQ_MAX   500.0
#define LIM_CYCLES_MAX 1000
#define LIM_PERIODS    1000
#define LIM_DURATION_S 900.0
#define N_FLOWS        64
#define N_FREQS        32
#define N_SWEEP        32

#define CSV_HEADER ECAV_CLIENT_CSV_HEADER

static volatile sig_atomic_t stop_signal;

static void on_signal(int sig)
{
    stop_signal = sig;
}

/* ----- experiment file ----- */

enum ktype { K_DOUBLE, K_UINT, K_LIST, K_KIND, K_CMD, K_PARAM, K_INNER, K_RUN_ID, K_VALVE_TYPE };

/* Kinds a key applies to (bit per ecav_ExperimentKind). */
#define M(k)   (1u << (k))
#define M_ALL  0x1fu
#define M_STEP M(ecav_EXP_STEP)
#define M_TRN  M(ecav_EXP_TRAIN)
#define M_PQ   M(ecav_EXP_PQ_SWEEP)
#define M_FRQ  M(ecav_EXP_FREQ_RESPONSE)
#define M_SWP  M(ecav_EXP_DRIVE_SWEEP)

enum key_id {
    KY_KIND,
    KY_RUN_ID,
    KY_VALVE_TYPE,
    KY_SETTLE_BEFORE,
    KY_SETTLE_AFTER,
    KY_STEP_COMMAND,
    KY_STEP_POSITION,
    KY_INITIAL_POSITION,
    KY_CYCLES,
    KY_PERIOD,
    KY_HOLD_POSITION,
    KY_FLOWS,
    KY_DWELL,
    KY_AMPLITUDE,
    KY_OFFSET,
    KY_FREQS,
    KY_PERIODS_PER_FREQ,
    KY_SWEEP_PARAM,
    KY_SWEEP_VALUES,
    KY_SWEEP_INNER,
    KY_PEAK_V,
    KY_HOLD_V,
    KY_PEAK_MS,
    KY_REVERSE_PEAK_MS,
    KY_DISK_RPM,
    KY_SUPPLY_FLOW,
    KY_SUPPLY_PRESSURE,
    KY_LOAD_OPENING,
    KY_COUNT
};

struct key {
    const char *section, *name;
    enum ktype type;
    double lo, hi;
    bool lo_open;
    unsigned kinds;    /* kinds it applies to (a drive sweep also takes its inner kind's keys) */
    unsigned required; /* kinds that need it */
    const char *unit;
};

static const struct key keys[KY_COUNT] = {
    [KY_KIND] = {"experiment", "kind", K_KIND, 0, 0, false, M_ALL, M_ALL, ""},
    [KY_RUN_ID] = {"experiment", "run_id", K_RUN_ID, 0, 0, false, M_ALL, 0, ""},
    [KY_VALVE_TYPE] = {"experiment", "valve_type", K_VALVE_TYPE, 0, 0, false, M_ALL, 0, ""},
    [KY_SETTLE_BEFORE] = {"experiment", "settle_before_ms", K_DOUBLE, LIM_SETTLE_MIN, LIM_SETTLE_MAX, false,
                          M_ALL, 0, "ms"},
    [KY_SETTLE_AFTER] = {"experiment", "settle_after_ms", K_DOUBLE, LIM_SETTLE_MIN, LIM_SETTLE_MAX, false,
                         M_ALL, 0, "ms"},
    [KY_STEP_COMMAND] = {"experiment", "step_command", K_CMD, 0, 0, false, M_STEP, M_STEP, ""},
    [KY_STEP_POSITION] = {"experiment", "step_position_mm", K_DOUBLE, -20, 20, false, M_STEP, 0, "mm"},
    [KY_INITIAL_POSITION] = {"experiment", "initial_position_mm", K_DOUBLE, -20, 20, false, M_STEP, 0, "mm"},
    [KY_CYCLES] = {"experiment", "cycles", K_UINT, 1, LIM_CYCLES_MAX, false, M_TRN, M_TRN, ""},
    [KY_PERIOD] = {"experiment", "period_ms", K_DOUBLE, LIM_PERIOD_MIN, LIM_PERIOD_MAX, false, M_TRN, M_TRN,
                   "ms"},
    [KY_HOLD_POSITION] = {"experiment", "hold_position_mm", K_DOUBLE, -20, 20, false, M_PQ, M_PQ, "mm"},
    [KY_FLOWS] = {"experiment", "flows_lpm", K_LIST, 0, LIM_FLOW_MAX, false, M_PQ, M_PQ, "L/min"},
    [KY_DWELL] = {"experiment", "dwell_ms", K_DOUBLE, LIM_DWELL_MIN, LIM_DWELL_MAX, false, M_PQ, 0, "ms"},
    [KY_AMPLITUDE] = {"experiment", "amplitude_mm", K_DOUBLE, 0, 20, true, M_FRQ, M_FRQ, "mm"},
    [KY_OFFSET] = {"experiment", "offset_mm", K_DOUBLE, -20, 20, false, M_FRQ, M_FRQ, "mm"},
    [KY_FREQS] = {"experiment", "frequencies_hz", K_LIST, 0, LIM_FREQ_MAX, true, M_FRQ, M_FRQ, "Hz"},
    [KY_PERIODS_PER_FREQ] = {"experiment", "periods_per_frequency", K_UINT, 2, LIM_PERIODS, false, M_FRQ, 0,
                             ""},
    [KY_SWEEP_PARAM] = {"experiment", "sweep_param", K_PARAM, 0, 0, false, M_SWP, M_SWP, ""},
    [KY_SWEEP_VALUES] = {"experiment", "sweep_values", K_LIST, 0, 1200, false, M_SWP, M_SWP, ""},
    [KY_SWEEP_INNER] = {"experiment", "sweep_inner", K_INNER, 0, 0, false, M_SWP, M_SWP, ""},
    [KY_PEAK_V] = {"drive", "peak_v", K_DOUBLE, 1, 55, false, M_ALL, 0, "V"},
    [KY_HOLD_V] = {"drive", "hold_v", K_DOUBLE, 0, 55, false, M_ALL, 0, "V"},
    [KY_PEAK_MS] = {"drive", "peak_ms", K_DOUBLE, 0, 50, false, M_ALL, 0, "ms"},
    [KY_REVERSE_PEAK_MS] = {"drive", "reverse_peak_ms", K_DOUBLE, 0, 50, false, M_ALL, 0, "ms"},
    [KY_DISK_RPM] = {"drive", "disk_rpm", K_DOUBLE, 0, 1200, false, M_ALL, 0, "rpm"},
    [KY_SUPPLY_FLOW] = {"bench", "supply_flow_lpm", K_DOUBLE, 0, LIM_FLOW_MAX, false, M_ALL, 0, "L/min"},
    [KY_SUPPLY_PRESSURE] = {"bench", "supply_pressure_bar", K_DOUBLE, 1, 350, false, M_ALL, 0, "bar"},
    [KY_LOAD_OPENING] = {"bench", "load_opening", K_DOUBLE, 0, 1, false, M_ALL, 0, "(0 closed, 1 open)"},
};

static const char *const kind_names[] = {"step", "train", "pq", "freq", "drive_sweep"};
static const char *const param_names[] = {"peak_ms", "reverse_peak_ms", "peak_v", "disk_rpm", "hold_v"};

struct expfile {
    const char *path;
    int line[KY_COUNT]; /* line where set; 0: not set */
    double num[KY_COUNT];
    int enumv[KY_COUNT];
    double list[KY_COUNT][N_FLOWS];
    uint32_t nlist[KY_COUNT];
    char run_id[65];
    char valve_type[16];
    /* parser state */
    int cur_line;
    FILE *f;
    char err[512];
};

__attribute__((format(printf, 4, 5))) static int file_err(struct expfile *e, int line, const char *key,
                                                          const char *fmt, ...)
{
    char msg[320];
    va_list ap;

    va_start(ap, fmt);
    vsnprintf(msg, sizeof(msg), fmt, ap);
    va_end(ap);
    if (e->err[0] == '\0') {
        if (line > 0)
            snprintf(e->err, sizeof(e->err), "%s:%d: %s: %s", e->path, line, key, msg);
        else
            snprintf(e->err, sizeof(e->err), "%s: %s: %s", e->path, key, msg);
    }
    return 0;
}

static int name_index(const char *v, const char *const *names, int n)
{
    for (int i = 0; i < n; i++)
        if (strcmp(v, names[i]) == 0)
            return i;
    return -1;
}

static char *trim(char *s)
{
    while (*s == ' ' || *s == '\t')
        s++;
    size_t n = strlen(s);
    while (n > 0 && (s[n - 1] == ' ' || s[n - 1] == '\t'))
        s[--n] = '\0';
    return s;
}

static int parse_value(struct expfile *e, enum key_id id, const char *value, int line)
{
    const struct key *k = &keys[id];
    char full[96], buf[2048];
    const char *why;
    double d;
    uint64_t u;
    int idx;

    snprintf(full, sizeof(full), "[%s] %s", k->section, k->name);
    switch (k->type) {
    case K_DOUBLE:
        if (cli_parse_double(value, &d, &why) < 0)
            return file_err(e, line, full, "'%.64s': %s", value, why);
        if ((k->lo_open ? !(d > k->lo) : !(d >= k->lo)) || !(d <= k->hi))
            return file_err(e, line, full, "%g outside %s%g, %g] %s", d, k->lo_open ? "(" : "[", k->lo, k->hi,
                            k->unit);
        e->num[id] = d;
        break;
    case K_UINT:
        if (cli_parse_u64(value, (uint64_t)k->lo, (uint64_t)k->hi, &u, &why) < 0)
            return file_err(e, line, full, "'%.64s': %s (expected a whole number %g..%g)", value, why, k->lo,
                            k->hi);
        e->num[id] = (double)u;
        break;
    case K_LIST: {
        uint32_t max = id == KY_FLOWS ? N_FLOWS : id == KY_FREQS ? N_FREQS : N_SWEEP;
        char *save = NULL, *tok;

        snprintf(buf, sizeof(buf), "%s", value);
        e->nlist[id] = 0;
        for (tok = strtok_r(buf, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
            char *t = trim(tok);

            if (e->nlist[id] >= max)
                return file_err(e, line, full, "more than %u values", max);
            if (cli_parse_double(t, &d, &why) < 0)
                return file_err(e, line, full, "value %u '%.64s': %s", e->nlist[id] + 1, t, why);
            if ((k->lo_open ? !(d > k->lo) : !(d >= k->lo)) || !(d <= k->hi))
                return file_err(e, line, full, "value %u: %g outside %s%g, %g] %s", e->nlist[id] + 1, d,
                                k->lo_open ? "(" : "[", k->lo, k->hi, k->unit);
            e->list[id][e->nlist[id]++] = d;
        }
        if (e->nlist[id] == 0)
            return file_err(e, line, full, "empty list (comma-separated numbers expected)");
        break;
    }
    case K_KIND:
        if ((idx = name_index(value, kind_names, 5)) < 0)
            return file_err(e, line, full, "'%.64s' is not a kind (step, train, pq, freq, drive_sweep)",
                            value);
        e->enumv[id] = idx;
        break;
    case K_INNER:
        if ((idx = name_index(value, kind_names, 2)) < 0)
            return file_err(e, line, full, "'%.64s' is not step or train", value);
        e->enumv[id] = idx;
        break;
    case K_CMD:
        if (strcmp(value, "open") == 0)
            e->enumv[id] = ecav_CMD_OPEN;
        else if (strcmp(value, "close") == 0)
            e->enumv[id] = ecav_CMD_CLOSE;
        else if (strcmp(value, "position") == 0)
            e->enumv[id] = ecav_CMD_SET_POSITION;
        else
            return file_err(e, line, full, "'%.64s' is not open, close or position", value);
        break;
    case K_PARAM:
        if ((idx = name_index(value, param_names, 5)) < 0)
            return file_err(e, line, full,
                            "'%.64s' is not peak_ms, reverse_peak_ms, peak_v, disk_rpm or hold_v", value);
        e->enumv[id] = idx;
        break;
    case K_RUN_ID: {
        size_t n = strlen(value);

        if (n == 0 || n > 64 || value[0] == '.' ||
            strspn(value, "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                          "0123456789._-") != n)
            return file_err(e, line, full, "must be 1 to 64 of A-Z a-z 0-9 . _ - (not starting with '.')");
        snprintf(e->run_id, sizeof(e->run_id), "%s", value);
        break;
    }
    case K_VALVE_TYPE:
        if (strcmp(value, "poppet") != 0 && strcmp(value, "spool") != 0)
            return file_err(e, line, full, "'%.64s' is not poppet or spool", value);
        snprintf(e->valve_type, sizeof(e->valve_type), "%s", value);
        break;
    }
    return 0;
}

/* inih reader that counts lines (Debian's inih passes no line numbers to the handler). */
static char *read_line(char *str, int num, void *stream)
{
    struct expfile *e = stream;
    char *r = fgets(str, num, e->f);

    if (r)
        e->cur_line++;
    return r;
}

static int on_key(void *user, const char *section, const char *name, const char *value)
{
    struct expfile *e = user;
    char full[160];

    if (e->err[0])
        return 0;
    snprintf(full, sizeof(full), "[%s] %s", section, name);
    if (section[0] == '\0')
        return file_err(e, e->cur_line, name, "key outside any section ([experiment], [drive], [bench])");
    if (strcmp(section, "experiment") != 0 && strcmp(section, "drive") != 0 && strcmp(section, "bench") != 0)
        return file_err(e, e->cur_line, full, "unknown section (allowed: experiment, drive, bench)");
    for (int i = 0; i < KY_COUNT; i++) {
        if (strcmp(keys[i].section, section) != 0 || strcmp(keys[i].name, name) != 0)
            continue;
        if (e->line[i])
            return file_err(e, e->cur_line, full, "set twice (first on line %d)", e->line[i]);
        e->line[i] = e->cur_line;
        parse_value(e, (enum key_id)i, value, e->cur_line);
        return e->err[0] == '\0';
    }
    char allowed[600] = "";
    for (int i = 0; i < KY_COUNT; i++) {
        if (strcmp(keys[i].section, section) == 0) {
            strncat(allowed, allowed[0] ? ", " : "", sizeof(allowed) - strlen(allowed) - 1);
            strncat(allowed, keys[i].name, sizeof(allowed) - strlen(allowed) - 1);
        }
    }
    return file_err(e, e->cur_line, full, "unknown key (allowed: %s)", allowed);
}

/* Planned duration in seconds (the service's exp_config_duration_ns). */
static double planned_s(const ecav_ExperimentConfig *c)
{
    double sb = c->settle_before_ms, sa = c->settle_after_ms, block = 0.0;
    int kind = c->kind == ecav_EXP_DRIVE_SWEEP ? (int)c->sweep_inner : (int)c->kind;

    switch (kind) {
    case ecav_EXP_STEP:
        block = sb + sa;
        break;
    case ecav_EXP_TRAIN:
        block = sb + (c->cycles - 0.5) * c->period_ms + sa;
        break;
    case ecav_EXP_PQ_SWEEP:
        block = sb + c->flows_lpm._length * c->dwell_ms + sa;
        break;
    case ecav_EXP_FREQ_RESPONSE:
        block = sb + sa;
        for (uint32_t i = 0; i < c->frequencies_hz._length; i++)
            block += 1000.0 * c->periods_per_frequency / c->frequencies_hz._buffer[i];
        break;
    }
    return 1e-3 * block * (c->kind == ecav_EXP_DRIVE_SWEEP ? c->sweep_values._length : 1);
}

static double num_or(const struct expfile *e, enum key_id id, double dflt)
{
    return e->line[id] ? e->num[id] : dflt;
}

/* Read and check the file into cfg (lists point into e). Returns 0 or -1 with e->err set. */
static int load_file(struct expfile *e, const char *path, ecav_ExperimentConfig *c)
{
    memset(e, 0, sizeof(*e));
    e->path = path;
    e->f = fopen(path, "r");
    if (!e->f) {
        snprintf(e->err, sizeof(e->err), "%s: cannot open: %s", path, strerror(errno));
        return -1;
    }
    int r = ini_parse_stream(read_line, e, on_key, e);
    fclose(e->f);
    e->f = NULL;
    if (e->err[0])
        return -1;
    if (r != 0) {
        snprintf(e->err, sizeof(e->err), "%s:%d: syntax error (expected [section] or key = value)", path,
                 r > 0 ? r : e->cur_line);
        return -1;
    }
    if (!e->line[KY_KIND]) {
        snprintf(e->err, sizeof(e->err),
                 "%s: [experiment] kind: missing (step, train, pq, freq, drive_sweep)", path);
        return -1;
    }
    int kind = e->enumv[KY_KIND];
    unsigned mask = M(kind);
    if (kind == ecav_EXP_DRIVE_SWEEP && e->line[KY_SWEEP_INNER])
        mask |= M(e->enumv[KY_SWEEP_INNER]);
    for (int i = 0; i < KY_COUNT; i++) {
        char full[96];

        snprintf(full, sizeof(full), "[%s] %s", keys[i].section, keys[i].name);
        if (e->line[i] && !(keys[i].kinds & mask)) {
            file_err(e, e->line[i], full, "not used by kind = %s%s%s", kind_names[kind],
                     kind == ecav_EXP_DRIVE_SWEEP ? " with sweep_inner = " : "",
                     kind == ecav_EXP_DRIVE_SWEEP && e->line[KY_SWEEP_INNER]
                         ? kind_names[e->enumv[KY_SWEEP_INNER]]
                         : "");
            return -1;
        }
        if (!e->line[i] && (keys[i].required & mask)) {
            file_err(e, 0, full, "missing (needed by kind = %s)",
                     kind_names[(keys[i].required & M(kind)) ? kind : e->enumv[KY_SWEEP_INNER]]);
            return -1;
        }
    }

    /* Defaults: thesis Section 6.5.1 (55 V / 12 V, 12 ms peak, 6 ms reverse peak, 300 rpm, 33 L/min at
     * 34.5 bar), as exp_config_default in the service. */
    memset(c, 0, sizeof(*c));
    snprintf(c->run_id, sizeof(c->run_id), "%s", e->run_id);
    c->kind = (ecav_ExperimentKind)kind;
    c->drive.peak_v = num_or(e, KY_PEAK_V, 55.0);
    c->drive.hold_v = num_or(e, KY_HOLD_V, 12.0);
    c->drive.peak_ms = num_or(e, KY_PEAK_MS, 12.0);
    c->drive.reverse_peak_ms = num_or(e, KY_REVERSE_PEAK_MS, 6.0);
    c->drive.disk_rpm = num_or(e, KY_DISK_RPM, 300.0);
    c->supply_flow_lpm = num_or(e, KY_SUPPLY_FLOW, 33.0);
    c->supply_pressure_bar = num_or(e, KY_SUPPLY_PRESSURE, 34.5);
    c->settle_before_ms = num_or(e, KY_SETTLE_BEFORE, 200.0);
    c->settle_after_ms = num_or(e, KY_SETTLE_AFTER, 200.0);
    c->step_command = e->line[KY_STEP_COMMAND] ? (ecav_CommandKind)e->enumv[KY_STEP_COMMAND] : ecav_CMD_OPEN;
    c->step_position_mm = num_or(e, KY_STEP_POSITION, 0.0);
    c->initial_position_mm = num_or(e, KY_INITIAL_POSITION, 0.0);
    c->cycles = (uint32_t)num_or(e, KY_CYCLES, 1.0);
    c->period_ms = num_or(e, KY_PERIOD, 0.0);
    c->hold_position_mm = num_or(e, KY_HOLD_POSITION, 0.0);
    c->dwell_ms = num_or(e, KY_DWELL, 1000.0);
    c->amplitude_mm = num_or(e, KY_AMPLITUDE, 0.0);
    c->offset_mm = num_or(e, KY_OFFSET, 0.0);
    c->periods_per_frequency = (uint32_t)num_or(e, KY_PERIODS_PER_FREQ, 10.0);
    c->sweep_param = e->line[KY_SWEEP_PARAM] ? (ecav_DriveParam)e->enumv[KY_SWEEP_PARAM] : ecav_DRIVE_PEAK_MS;
    c->sweep_inner = e->line[KY_SWEEP_INNER] ? (ecav_ExperimentKind)e->enumv[KY_SWEEP_INNER] : ecav_EXP_STEP;
    c->flows_lpm._buffer = e->list[KY_FLOWS];
    c->flows_lpm._length = c->flows_lpm._maximum = e->nlist[KY_FLOWS];
    c->frequencies_hz._buffer = e->list[KY_FREQS];
    c->frequencies_hz._length = c->frequencies_hz._maximum = e->nlist[KY_FREQS];
    c->sweep_values._buffer = e->list[KY_SWEEP_VALUES];
    c->sweep_values._length = c->sweep_values._maximum = e->nlist[KY_SWEEP_VALUES];
    c->load_opening_set = e->line[KY_LOAD_OPENING] != 0;
    c->load_opening = num_or(e, KY_LOAD_OPENING, 1.0);

    /* Cross-field checks that need no valve. */
    if (c->drive.hold_v > c->drive.peak_v)
        return file_err(e, e->line[KY_HOLD_V], "[drive] hold_v", "%g above peak_v = %g V", c->drive.hold_v,
                        c->drive.peak_v),
               -1;
    if ((mask & M_TRN) && c->period_ms < 2.0 * c->drive.peak_ms && c->kind != ecav_EXP_DRIVE_SWEEP)
        return file_err(e, e->line[KY_PERIOD], "[experiment] period_ms", "%g below 2*peak_ms = %g ms",
                        c->period_ms, 2.0 * c->drive.peak_ms),
               -1;
    if (planned_s(c) > LIM_DURATION_S)
        return file_err(e, 0, "duration", "%.1f s planned, above %g s", planned_s(c), LIM_DURATION_S), -1;
    return 0;
}

/* ----- recording ----- */

struct rec {
    FILE *csv;
    int csv_errno;
    char csv_path[4200];
    struct ecav_client_seq_tracker seq;
    uint64_t samples;
    bool have_t0;
    uint64_t t0_ns, first_exp_seq; /* first sample in state EXPERIMENT: the run's first tick */
    uint64_t last_seq;
    bool have_last;
    ecav_TelemetrySample last;
    uint32_t switches; /* OPEN / CLOSE mode entries seen during the run */
    bool stop_after;   /* result known: stop recording after last_stop_seq */
    uint64_t last_stop_seq;
    bool tail_done;
    bool off; /* --no-record: no telemetry subscription */
};

static int on_batch(const ecav_Telemetry *b, void *arg)
{
    struct rec *r = arg;

    for (uint32_t i = 0; i < b->samples._length; i++) {
        const ecav_TelemetrySample *s = &b->samples._buffer[i];

        if (r->stop_after && s->seq > r->last_stop_seq) {
            r->tail_done = true;
            continue;
        }
        (void)ecav_client_seq_update(&r->seq, s->seq);
        if (r->csv && r->csv_errno == 0) {
            char row[ECAV_CLIENT_CSV_ROW_MAX];
            int w = ecav_client_csv_row(row, sizeof(row), s);
            if (w < 0 || fwrite(row, 1, (size_t)w, r->csv) != (size_t)w)
                r->csv_errno = w < 0 ? -w : (errno ? errno : EIO);
        }
        if (s->state == ecav_VALVE_EXPERIMENT) {
            if (!r->have_t0) {
                r->have_t0 = true;
                r->t0_ns = s->t_ns;
                r->first_exp_seq = s->seq;
            }
            if ((s->mode == ecav_MODE_OPEN || s->mode == ecav_MODE_CLOSE) &&
                (!r->have_last || r->last.mode != s->mode))
                r->switches++;
        }
        if (r->stop_after && s->seq >= r->last_stop_seq)
            r->tail_done = true;
        r->last = *s;
        r->have_last = true;
        r->samples++;
    }
    return 0;
}

/* ----- JSON ----- */

static json_t *jreal(double d)
{
    return isfinite(d) ? json_real(d) : json_null();
}

static json_t *jstr(const char *s)
{
    char clean[256];

    cli_sanitize(clean, sizeof(clean), s, false);
    return json_string(clean);
}

static json_t *juint(uint64_t v)
{
    return json_integer(v > (uint64_t)INT64_MAX ? (json_int_t)INT64_MAX : (json_int_t)v);
}

static json_t *jlist(const dds_sequence_double *s)
{
    json_t *a = json_array();

    for (uint32_t i = 0; a && i < s->_length; i++)
        json_array_append_new(a, jreal(s->_buffer[i]));
    return a;
}

static json_t *jstats(const ecav_MetricStats *m)
{
    return json_pack("{s:o, s:o, s:o, s:I}", "mean", jreal(m->mean), "min", jreal(m->min), "max",
                     jreal(m->max), "count", (json_int_t)m->count);
}

static json_t *jdir(const ecav_DirectionStats *d)
{
    return json_pack("{s:o, s:o, s:o}", "delay_ms", jstats(&d->delay_ms), "transition_ms",
                     jstats(&d->transition_ms), "response_ms", jstats(&d->response_ms));
}

static json_t *config_json(const ecav_ExperimentConfig *c)
{
    json_t *o = json_object();

    if (!o)
        return NULL;
    json_object_set_new(o, "valve_id", jstr(c->valve_id));
    json_object_set_new(o, "client_id", jstr(c->client_id));
    json_object_set_new(o, "seq", juint(c->seq));
    json_object_set_new(o, "run_id", jstr(c->run_id));
    json_object_set_new(o, "kind", json_string(ecav_client_experiment_kind_name(c->kind)));
    json_object_set_new(o, "drive",
                        json_pack("{s:o, s:o, s:o, s:o, s:o}", "peak_v", jreal(c->drive.peak_v), "hold_v",
                                  jreal(c->drive.hold_v), "peak_ms", jreal(c->drive.peak_ms),
                                  "reverse_peak_ms", jreal(c->drive.reverse_peak_ms), "disk_rpm",
                                  jreal(c->drive.disk_rpm)));
    json_object_set_new(o, "supply_flow_lpm", jreal(c->supply_flow_lpm));
    json_object_set_new(o, "supply_pressure_bar", jreal(c->supply_pressure_bar));
    json_object_set_new(o, "settle_before_ms", jreal(c->settle_before_ms));
    json_object_set_new(o, "settle_after_ms", jreal(c->settle_after_ms));
    json_object_set_new(o, "step_command", json_string(ecav_client_command_name(c->step_command)));
    json_object_set_new(o, "step_position_mm", jreal(c->step_position_mm));
    json_object_set_new(o, "initial_position_mm", jreal(c->initial_position_mm));
    json_object_set_new(o, "cycles", juint(c->cycles));
    json_object_set_new(o, "period_ms", jreal(c->period_ms));
    json_object_set_new(o, "hold_position_mm", jreal(c->hold_position_mm));
    json_object_set_new(o, "flows_lpm", jlist(&c->flows_lpm));
    json_object_set_new(o, "dwell_ms", jreal(c->dwell_ms));
    json_object_set_new(o, "amplitude_mm", jreal(c->amplitude_mm));
    json_object_set_new(o, "offset_mm", jreal(c->offset_mm));
    json_object_set_new(o, "frequencies_hz", jlist(&c->frequencies_hz));
    json_object_set_new(o, "periods_per_frequency", juint(c->periods_per_frequency));
    json_object_set_new(o, "sweep_param", json_string(ecav_client_drive_param_name(c->sweep_param)));
    json_object_set_new(o, "sweep_values", jlist(&c->sweep_values));
    json_object_set_new(o, "sweep_inner", json_string(ecav_client_experiment_kind_name(c->sweep_inner)));
    json_object_set_new(o, "load_opening", c->load_opening_set ? jreal(c->load_opening) : json_null());
    return o;
}

static json_t *result_json(const ecav_ExperimentResult *r)
{
    char hash[24];
    json_t *o = json_object(), *ev = json_array(), *pq = json_array(), *bode = json_array(),
           *fl = json_array();

    if (!o || !ev || !pq || !bode || !fl) {
        json_decref(o);
        json_decref(ev);
        json_decref(pq);
        json_decref(bode);
        json_decref(fl);
        return NULL;
    }
    snprintf(hash, sizeof(hash), "%016" PRIx64, r->config_hash);
    json_object_set_new(o, "valve_id", jstr(r->valve_id));
    json_object_set_new(o, "run_id", jstr(r->run_id));
    json_object_set_new(o, "client_id", jstr(r->client_id));
    json_object_set_new(o, "seq", juint(r->seq));
    json_object_set_new(o, "config_hash", json_string(hash));
    json_object_set_new(o, "config", config_json(&r->config));
    json_object_set_new(o, "outcome", json_string(ecav_client_outcome_name(r->outcome)));
    json_object_set_new(o, "reason", jstr(r->reason));
    json_object_set_new(o, "faults", juint(r->faults));
    for (unsigned i = 0; i < 32; i++) {
        if (r->faults & (1u << i)) {
            const char *n = ecav_client_fault_name(1u << i);
            char hex[16];

            snprintf(hex, sizeof(hex), "0x%x", 1u << i);
            json_array_append_new(fl, json_string(n ? n : hex));
        }
    }
    json_object_set_new(o, "fault_names", fl);
    json_object_set_new(o, "end_state", json_string(ecav_client_state_name(r->end_state)));
    json_object_set_new(o, "criterion", jstr(r->criterion));
    for (uint32_t i = 0; i < r->events._length; i++) {
        const ecav_SwitchEvent *e = &r->events._buffer[i];

        json_array_append_new(ev, json_pack("{s:o, s:i, s:o, s:o, s:o, s:b, s:o}", "t_ms", jreal(e->t_ms),
                                            "direction", (int)e->direction, "delay_ms", jreal(e->delay_ms),
                                            "transition_ms", jreal(e->transition_ms), "response_ms",
                                            jreal(e->response_ms), "complete", (int)e->complete,
                                            "sweep_value", jreal(e->sweep_value)));
    }
    json_object_set_new(o, "events", ev);
    json_object_set_new(o, "delay_ms", jstats(&r->delay_ms));
    json_object_set_new(o, "transition_ms", jstats(&r->transition_ms));
    json_object_set_new(o, "response_ms", jstats(&r->response_ms));
    json_object_set_new(o, "events_total", juint(r->events_total));
    json_object_set_new(o, "opening", jdir(&r->opening));
    json_object_set_new(o, "closing", jdir(&r->closing));
    json_object_set_new(o, "duration_ms", jreal(r->duration_ms));
    for (uint32_t i = 0; i < r->pq._length; i++)
        json_array_append_new(pq, json_pack("{s:o, s:o}", "flow_lpm", jreal(r->pq._buffer[i].flow_lpm),
                                            "dp_bar", jreal(r->pq._buffer[i].dp_bar)));
    json_object_set_new(o, "pq", pq);
    for (uint32_t i = 0; i < r->bode._length; i++)
        json_array_append_new(bode, json_pack("{s:o, s:o, s:o}", "frequency_hz",
                                              jreal(r->bode._buffer[i].frequency_hz), "amplitude_ratio",
                                              jreal(r->bode._buffer[i].amplitude_ratio), "phase_deg",
                                              jreal(r->bode._buffer[i].phase_deg)));
    json_object_set_new(o, "bode", bode);
    json_object_set_new(o, "first_sample_seq", juint(r->first_sample_seq));
    json_object_set_new(o, "last_sample_seq", juint(r->last_sample_seq));
    return o;
}

/* ----- plots ----- */

/* Run a gnuplot script; a failure is a warning. */
static void gnuplot(const char *script, const char *what)
{
    FILE *p = popen("gnuplot 2>&1", "w");

    if (!p) {
        fprintf(stderr, PROG ": warning: cannot run gnuplot for the %s plot: %s\n", what, strerror(errno));
        return;
    }
    fputs(script, p);
    int st = pclose(p);
    if (st != 0)
        fprintf(stderr, PROG ": warning: gnuplot failed on the %s plot (status %d); is gnuplot installed?\n",
                what, st);
}

/* Append to a growing script buffer. */
struct sbuf {
    char *s;
    size_t len, cap;
};

__attribute__((format(printf, 2, 3))) static void sb_printf(struct sbuf *b, const char *fmt, ...)
{
    va_list ap;

    for (;;) {
        va_start(ap, fmt);
        int n = vsnprintf(b->s ? b->s + b->len : NULL, b->s ? b->cap - b->len : 0, fmt, ap);
        va_end(ap);
        if (n < 0)
            return;
        if (b->s && b->len + (size_t)n < b->cap) {
            b->len += (size_t)n;
            return;
        }
        size_t cap = (b->cap + (size_t)n + 1) * 2;
        char *s = realloc(b->s, cap);
        if (!s)
            return;
        b->s = s;
        b->cap = cap;
    }
}

/* Gnuplot string literal of a path (single quotes doubled). */
static void sb_path(struct sbuf *b, const char *dir, const char *file)
{
    sb_printf(b, "'");
    for (const char *p = dir; *p; p++)
        sb_printf(b, *p == '\'' ? "''" : "%c", *p);
    sb_printf(b, "/%s'", file);
}

/* Both panels of a two-panel plot get the same plot area (margins fixed in screen coordinates): gnuplot
 * otherwise sizes each panel's area by its own key and tick labels, and the time axes of the two panels do
 * not line up (a command drawn at the same time in both sat 0.4 ms apart on a 25 ms zoom). */
#define PANEL_MARGINS "set lmargin at screen 0.08\nset rmargin at screen 0.82\n"

/* Timeline of the run: coil voltages (top) and the criterion's signal (bottom) against time from t0_ns, the
 * t_ns of the run's first tick, with each event's command, 10 % and 90 % crossings marked in both panels. */
static void plot_timeline(const char *dir, const ecav_ExperimentResult *r, double t0_ns, bool pressure,
                          const char *out, double x_from, double x_to, const char *title)
{
    struct sbuf b = {0};
    const char *ycol = pressure ? "($11-$12)" : "3";
    bool zoom = x_to > x_from;

    sb_printf(&b, "set terminal pngcairo size 1400,900 noenhanced\nset output ");
    sb_path(&b, dir, out);
    sb_printf(&b,
              "\nset datafile separator ','\nT0 = %.1f\nset grid\nset key outside right top\n" PANEL_MARGINS,
              t0_ns);
    if (zoom)
        sb_printf(&b, "set xrange [%g:%g]\n", x_from, x_to);
    /* Delay and transition of each event, as in thesis Figure 6.10: command, 10 %, 90 %. */
    for (uint32_t i = 0; i < r->events._length && i < MAX_ARROW_EVENTS; i++) {
        const ecav_SwitchEvent *e = &r->events._buffer[i];

        if (zoom && (e->t_ms < x_from || e->t_ms > x_to))
            continue;
        sb_printf(&b, "set arrow from %.6f, graph 0 to %.6f, graph 1 nohead dt 2 lc rgb 'gray40'\n", e->t_ms,
                  e->t_ms);
        if (isfinite(e->delay_ms))
            sb_printf(&b, "set arrow from %.6f, graph 0 to %.6f, graph 1 nohead lc rgb 'blue'\n",
                      e->t_ms + e->delay_ms, e->t_ms + e->delay_ms);
        if (isfinite(e->response_ms))
            sb_printf(&b, "set arrow from %.6f, graph 0 to %.6f, graph 1 nohead lc rgb 'red'\n",
                      e->t_ms + e->response_ms, e->t_ms + e->response_ms);
    }
    sb_printf(&b, "set multiplot layout 2,1 title '%s'\n", title);
    sb_printf(&b, "set ylabel 'coil voltage [V]'\nplot ");
    sb_path(&b, dir, "telemetry.csv");
    sb_printf(&b,
              " every ::1 using (($1-T0)/1e6):8 with steps lw 1.5 title 'open (right) coil', '' every ::1 "
              "using (($1-T0)/1e6):9 with steps lw 1.5 title 'close (left) coil'\n");
    for (uint32_t i = 0; zoom && i < r->events._length && i < MAX_ARROW_EVENTS; i++) {
        const ecav_SwitchEvent *e = &r->events._buffer[i];

        if (e->t_ms < x_from || e->t_ms > x_to)
            continue;
        if (isfinite(e->delay_ms))
            sb_printf(&b, "set label 'delay %.2f ms' at %.6f, graph 0.92 left tc rgb 'blue'\n", e->delay_ms,
                      e->t_ms + 0.3);
        if (isfinite(e->transition_ms))
            sb_printf(&b, "set label 'transition %.2f ms' at %.6f, graph 0.84 left tc rgb 'red'\n",
                      e->transition_ms, e->t_ms + e->delay_ms + 0.3);
    }
    sb_printf(&b, "set xlabel 'time from run start [ms]   (gray: command, blue: 10 %%, red: 90 %%)'\n");
    sb_printf(&b, "set ylabel '%s'\nplot ", pressure ? "A-B pressure drop [bar]" : "displacement [mm]");
    sb_path(&b, dir, "telemetry.csv");
    sb_printf(&b, " every ::1 using (($1-T0)/1e6):%s with lines lw 2 lc rgb 'black' title '%s'\n", ycol,
              pressure ? "p_a - p_b" : "position");
    sb_printf(&b, "unset multiplot\n");
    if (b.s)
        gnuplot(b.s, out);
    free(b.s);
}

static void plot_pq(const char *dir, const ecav_ExperimentResult *r)
{
    struct sbuf b = {0};

    sb_printf(&b, "set terminal pngcairo size 1000,700 noenhanced\nset output ");
    sb_path(&b, dir, "pq.png");
    sb_printf(&b,
              "\nset grid\nset xlabel 'flow [L/min]'\nset ylabel 'pressure drop [bar]'\n"
              "set title 'PQ curve, run %s (compare thesis Figure 6.7: 0.97 / 1.05 bar at 33 L/min)'\n"
              "plot '-' using 1:2 with linespoints pt 7 lw 2 title 'measured'\n",
              r->run_id);
    for (uint32_t i = 0; i < r->pq._length; i++)
        if (isfinite(r->pq._buffer[i].flow_lpm) && isfinite(r->pq._buffer[i].dp_bar))
            sb_printf(&b, "%.9g %.9g\n", r->pq._buffer[i].flow_lpm, r->pq._buffer[i].dp_bar);
    sb_printf(&b, "e\n");
    if (b.s)
        gnuplot(b.s, "pq");
    free(b.s);
}

static void plot_bode(const char *dir, const ecav_ExperimentResult *r)
{
    struct sbuf b = {0};

    sb_printf(&b, "set terminal pngcairo size 1000,900 noenhanced\nset output ");
    sb_path(&b, dir, "bode.png");
    sb_printf(&b,
              "\nset grid\nset logscale x\n" PANEL_MARGINS
              "set multiplot layout 2,1 title 'frequency response, run %s'\n"
              "set ylabel 'amplitude ratio [dB]'\nplot '-' using 1:2 with linespoints pt 7 lw 2 notitle\n",
              r->run_id);
    for (uint32_t i = 0; i < r->bode._length; i++)
        if (r->bode._buffer[i].amplitude_ratio > 0.0)
            sb_printf(&b, "%.9g %.9g\n", r->bode._buffer[i].frequency_hz,
                      20.0 * log10(r->bode._buffer[i].amplitude_ratio));
    sb_printf(&b, "e\nset xlabel 'frequency [Hz]'\nset ylabel 'phase [deg]'\n"
                  "plot '-' using 1:2 with linespoints pt 7 lw 2 notitle\n");
    for (uint32_t i = 0; i < r->bode._length; i++)
        if (isfinite(r->bode._buffer[i].phase_deg))
            sb_printf(&b, "%.9g %.9g\n", r->bode._buffer[i].frequency_hz, r->bode._buffer[i].phase_deg);
    sb_printf(&b, "e\nunset multiplot\n");
    if (b.s)
        gnuplot(b.s, "bode");
    free(b.s);
}

static void make_plots(const char *dir, const ecav_ExperimentResult *r, const struct rec *rec)
{
    bool pressure = strcmp(r->criterion, "pressure") == 0;
    char title[200];

    if (rec->samples > 0 && rec->have_t0) {
        /* Time 0 is the run's first tick, result.first_sample_seq. The recorder knows the first sample it
         * saw in state EXPERIMENT; when that is a later one (the first were lost), step back by the
         * recorded mean sample period and say so. */
        double t0 = (double)rec->t0_ns;
        if (rec->first_exp_seq != r->first_sample_seq) {
            double period =
                rec->have_last && rec->last.seq > rec->first_exp_seq
                    ? (double)(rec->last.t_ns - rec->t0_ns) / (double)(rec->last.seq - rec->first_exp_seq)
                    : 0.0;
            t0 -= ((double)rec->first_exp_seq - (double)r->first_sample_seq) * period;
            fprintf(stderr,
                    PROG ": warning: the run's first sample (seq %" PRIu64
                         ") was not recorded (first seen: %" PRIu64 "); the plots' time 0 is estimated\n",
                    r->first_sample_seq, rec->first_exp_seq);
        }
        snprintf(title, sizeof(title), "run %s: %s, %s", r->run_id,
                 ecav_client_experiment_kind_name(r->config.kind), ecav_client_outcome_name(r->outcome));
        plot_timeline(dir, r, t0, pressure, "timeline.png", 0, 0, title);
        /* Zoom on the first opening and the first closing (thesis Figure 6.10, bottom). */
        for (int dir_sign = 1; dir_sign >= -1; dir_sign -= 2) {
            for (uint32_t i = 0; i < r->events._length; i++) {
                const ecav_SwitchEvent *e = &r->events._buffer[i];

                if (e->direction != dir_sign)
                    continue;
                double span = isfinite(e->response_ms) ? 1.6 * e->response_ms : 40.0;
                snprintf(title, sizeof(title), "run %s: first %s at %.1f ms", r->run_id,
                         dir_sign > 0 ? "opening" : "closing", e->t_ms);
                plot_timeline(dir, r, t0, pressure, dir_sign > 0 ? "zoom-open.png" : "zoom-close.png",
                              e->t_ms - 0.25 * span, e->t_ms + fmax(span, 5.0), title);
                break;
            }
        }
    }
    if (r->pq._length > 0)
        plot_pq(dir, r);
    if (r->bode._length > 0)
        plot_bode(dir, r);
}

/* ----- output ----- */

static void print_summary(FILE *f, const ecav_ExperimentResult *r, const char *dir, const struct rec *rec)
{
    fprintf(f, "run %s: %s", r->run_id, ecav_client_outcome_name(r->outcome));
    if (r->reason[0]) {
        char clean[200];

        cli_sanitize(clean, sizeof(clean), r->reason, false);
        fprintf(f, " (%s)", clean);
    }
    fprintf(f, ", end state %s, criterion %s, %.1f ms, samples %" PRIu64 "..%" PRIu64 "\n",
            ecav_client_state_name(r->end_state), r->criterion, r->duration_ms, r->first_sample_seq,
            r->last_sample_seq);
    if (r->events._length > 0) {
        fprintf(f, "%5s %10s %4s %9s %13s %11s %8s %s\n", "#", "t_ms", "dir", "delay_ms", "transition_ms",
                "response_ms", "complete", r->config.kind == ecav_EXP_DRIVE_SWEEP ? "sweep_value" : "");
        for (uint32_t i = 0; i < r->events._length; i++) {
            const ecav_SwitchEvent *e = &r->events._buffer[i];

            fprintf(f, "%5u %10.3f %+4d %9.3f %13.3f %11.3f %8s", i, e->t_ms, e->direction, e->delay_ms,
                    e->transition_ms, e->response_ms, e->complete ? "yes" : "no");
            if (r->config.kind == ecav_EXP_DRIVE_SWEEP)
                fprintf(f, " %g", e->sweep_value);
            fputc('\n', f);
        }
        fprintf(f, "delay      ms: mean %.3f min %.3f max %.3f (n %u)\n", r->delay_ms.mean, r->delay_ms.min,
                r->delay_ms.max, r->delay_ms.count);
        fprintf(f, "transition ms: mean %.3f min %.3f max %.3f (n %u)\n", r->transition_ms.mean,
                r->transition_ms.min, r->transition_ms.max, r->transition_ms.count);
        fprintf(f, "response   ms: mean %.3f min %.3f max %.3f (n %u)\n", r->response_ms.mean,
                r->response_ms.min, r->response_ms.max, r->response_ms.count);
        for (int k = 0; k < 2; k++) {
            const ecav_DirectionStats *d = k == 0 ? &r->opening : &r->closing;

            if (d->delay_ms.count == 0)
                continue;
            fprintf(f, "%s: delay %.3f, transition %.3f, response %.3f ms (means of %u / %u / %u)\n",
                    k == 0 ? "opening" : "closing", d->delay_ms.mean, d->transition_ms.mean,
                    d->response_ms.mean, d->delay_ms.count, d->transition_ms.count, d->response_ms.count);
        }
        if (r->events_total > r->events._length)
            fprintf(f, "events: %u measured, the first %u listed (statistics over all)\n", r->events_total,
                    r->events._length);
    }
    for (uint32_t i = 0; i < r->pq._length; i++)
        fprintf(f, "pq %2u: %8.3f L/min %8.4f bar\n", i, r->pq._buffer[i].flow_lpm, r->pq._buffer[i].dp_bar);
    for (uint32_t i = 0; i < r->bode._length; i++)
        fprintf(f, "bode %2u: %8.3f Hz ratio %.4f (%.2f dB) phase %.2f deg\n", i,
                r->bode._buffer[i].frequency_hz, r->bode._buffer[i].amplitude_ratio,
                20.0 * log10(r->bode._buffer[i].amplitude_ratio), r->bode._buffer[i].phase_deg);
    if (rec->off)
        fprintf(f, "telemetry: not recorded (--no-record)\n");
    else
        fprintf(f, "telemetry: %" PRIu64 " samples, lost %" PRIu64 " in %" PRIu64 " gaps\n", rec->samples,
                rec->seq.lost, rec->seq.gaps);
    fprintf(f, "saved in %s\n", dir);
}

/* ----- commands ----- */

struct args {
    const char *verb;
    const char *file;
    const char *out;
    const char *valve_id;
    const char *run_id;
    dds_domainid_t domain;
    double timeout_s;
    bool json, no_plot, no_record, quiet;
};

enum opt_id {
    OPT_OUT = 1,
    OPT_JSON,
    OPT_VALVE,
    OPT_DOMAIN,
    OPT_TIMEOUT,
    OPT_RUN_ID,
    OPT_NO_PLOT,
    OPT_NO_RECORD,
    OPT_QUIET,
    OPT_HELP
};

static const struct cli_opt options[] = {
    {"out", 'o', true, OPT_OUT},
    {"json", 0, false, OPT_JSON},
    {"valve-id", 0, true, OPT_VALVE},
    {"domain", 0, true, OPT_DOMAIN},
    {"timeout", 0, true, OPT_TIMEOUT},
    {"run-id", 0, true, OPT_RUN_ID},
    {"no-plot", 0, false, OPT_NO_PLOT},
    {"no-record", 0, false, OPT_NO_RECORD},
    {"quiet", 'q', false, OPT_QUIET},
    {"help", 'h', false, OPT_HELP},
    {NULL, 0, false, 0},
};

static void usage_short(FILE *f)
{
    fprintf(f, "usage: " PROG " run FILE [--out DIR] [--json] [--valve-id ID] [--domain N] [--timeout S]\n"
               "       " PROG " abort [--valve-id ID] [--domain N] [--timeout S]\n"
               "Try '" PROG " --help' for more information.\n");
}

static void help(void)
{
    printf(
        "NAME\n"
        "    " PROG " - run a thesis experiment on an ECAV valve served by ecavd and save its results\n"
        "\n"
        "SYNOPSIS\n"
        "    " PROG " run FILE [--out DIR] [--json] [--valve-id ID] [--domain N] [--timeout S]\n"
        "                 [--run-id ID] [--no-plot] [--no-record] [--quiet]\n"
        "    " PROG " abort [--valve-id ID] [--domain N] [--timeout S]\n"
        "\n"
        "DESCRIPTION\n"
        "    run reads the experiment file FILE, subscribes to the valve's telemetry and results, sends the\n"
        "    experiment on ecav/experiment_config and waits for ecavd's acknowledgement (ecav/command_ack,\n"
        "    matched by client id and sequence number) and then for the ExperimentResult of the run\n"
        "    (ecav/experiment_result, matched by run id). The valve must be ARMED. While it runs a progress\n"
        "    line (elapsed / planned time, coil switches seen, position) is shown on stderr. Ctrl-C sends\n"
        "    STOP, which aborts the run; the ABORTED result is still saved.\n"
        "\n"
        "    Everything is saved in DIR/run-RUN_ID/:\n"
        "      config.ini     a copy of FILE\n"
        "      telemetry.csv  every telemetry sample from just before the config was sent to the run's\n"
        "                     last sample, with ecavmon's columns:\n"
        "                     " CSV_HEADER
        "      result.json    every ExperimentResult field (events, statistics over all events and per\n"
        "                     direction, PQ and Bode points, outcome, reason, faults, duration, the\n"
        "                     config it ran); NaN as null\n"
        "      timeline.png   coil voltages and displacement (spool: A-B pressure drop) against time with\n"
        "                     each event's command, 10 %% and 90 %% crossings marked (thesis Figure 6.10);\n"
        "                     zoom-open.png / zoom-close.png zoom on the first opening and closing;\n"
        "                     pq.png (PQ sweep) and bode.png (frequency response) when there are points.\n"
        "    Plots are drawn by gnuplot; a plot that fails is a warning, not an error.\n"
        "\n"
        "    abort sends STOP to the valve: a running experiment ends ABORTED, the coils are released and\n"
        "    the valve stays ARMED.\n"
        "\n"
        "EXPERIMENT FILE\n"
        "    An ini file; unknown sections and keys, keys set twice, keys the kind does not use, and bad\n"
        "    values are errors reported as FILE:LINE: [section] key: reason. Lists are comma separated.\n"
        "    [experiment]\n"
        "      kind = step | train | pq | freq | drive_sweep      (required)\n"
        "      run_id = ID            A-Z a-z 0-9 . _ - (default KIND-YYYYMMDD-HHMMSS-PID)\n"
        "      valve_type = poppet | spool    refuse to run on the other valve type\n"
        "      settle_before_ms, settle_after_ms    1..60000 (default 200)\n"
        "      step:  step_command = open | close | position (required), step_position_mm,\n"
        "             initial_position_mm (held in position mode before the step; default 0)\n"
        "      train: cycles 1..1000, period_ms 2..60000 (>= 2 * peak_ms): open at t, close at t+period/2\n"
        "      pq:    hold_position_mm, flows_lpm (1..64 values, 0..100), dwell_ms 10..60000 (default 1000)\n"
        "      freq:  amplitude_mm, offset_mm, frequencies_hz (1..32 values, (0, 500]),\n"
        "             periods_per_frequency 2..1000 (default 10; the first period is skipped)\n"
        "      drive_sweep: sweep_param = peak_ms | reverse_peak_ms | peak_v | disk_rpm | hold_v,\n"
        "             sweep_values (1..32), sweep_inner = step | train, plus the inner kind's keys\n"
        "    [drive]  peak_v (55), hold_v (12), peak_ms (12), reverse_peak_ms (6), disk_rpm (300)\n"
        "    [bench]  supply_flow_lpm (33), supply_pressure_bar (34.5), load_opening 0..1 (the load\n"
        "             needle valve; default: left as it is)\n"
        "    Defaults are the thesis's Section 6.5.1 controls. What depends on the valve (stroke, drive\n"
        "    limits) is checked by the service, which names the field in its rejection.\n"
        "    Examples: deploy/experiments/*.ini\n"
        "\n"
        "OPTIONS\n"
        "    -o, --out DIR    directory for run-RUN_ID/ (default '.'; created if missing)\n"
        "    --json           print result.json on stdout instead of the summary\n"
        "    --valve-id ID    valve to run on (default \"" DEFAULT_VALVE "\")\n"
        "    --domain N       DDS domain id 0..%d (default: from CYCLONEDDS_URI, else 0)\n"
        "    --timeout S      seconds to wait for the service and its ack, and for the result after the\n"
        "                     planned duration (default %g)\n"
        "    --run-id ID      override the file's run_id\n"
        "    --no-plot        do not call gnuplot\n"
        "    --no-record      do not subscribe to the telemetry: no telemetry.csv and no timeline plots,\n"
        "                     only the config, the result and its PQ / Bode plots (for scripts that want\n"
        "                     the numbers, and for a free-running simulation, which outruns a recorder)\n"
        "    -q, --quiet      no progress line\n"
        "    -h, --help       show this help\n"
        "\n"
        "EXIT STATUS\n"
        "    0  the experiment completed (run), STOP accepted (abort)\n"
        "    1  rejected by the service, aborted or faulted (the reason is printed on stderr), or the\n"
        "       results could not be written\n"
        "    2  usage error or an error in the experiment file\n"
        "    3  no service answered for the valve, or no result arrived in time\n"
        "    4  local failure (DDS could not be set up)\n"
        "\n"
        "EXAMPLES\n"
        "    ecavctl arm && " PROG " run deploy/experiments/poppet-train-12ms.ini --out results\n"
        "    " PROG " run deploy/experiments/poppet-pq.ini --json | jq .pq\n"
        "    " PROG " abort\n",
        MAX_DOMAIN_ID, DEFAULT_TIMEOUT_S);
}

__attribute__((format(printf, 1, 2))) static int usage_error(const char *fmt, ...)
{
    va_list ap;

    fputs(PROG ": ", stderr);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    usage_short(stderr);
    return EXIT_USAGE;
}

static int parse_args(int argc, char **argv, struct args *a)
{
    struct cli_scan sc = {.idx = 1};
    char err[160];
    const char *arg, *why;
    uint64_t v;
    int id;

    while ((id = cli_next(&sc, argc, argv, options, &arg, err, sizeof(err))) != CLI_END) {
        switch (id) {
        case CLI_ERROR:
            return usage_error("%s", err);
        case CLI_POSITIONAL:
            if (!a->verb)
                a->verb = arg;
            else if (strcmp(a->verb, "run") == 0 && !a->file)
                a->file = arg;
            else
                return usage_error("unexpected argument '%.64s'", arg);
            break;
        case OPT_HELP:
            help();
            return EXIT_COMPLETED;
        case OPT_OUT:
            if (arg[0] == '\0')
                return usage_error("--out: empty directory name");
            a->out = arg;
            break;
        case OPT_JSON:
            a->json = true;
            break;
        case OPT_VALVE:
            if (arg[0] == '\0' || strlen(arg) > ECAV_CLIENT_VALVE_ID_MAX)
                return usage_error("--valve-id: must be 1 to %d characters", ECAV_CLIENT_VALVE_ID_MAX);
            a->valve_id = arg;
            break;
        case OPT_DOMAIN:
            if (cli_parse_u64(arg, 0, MAX_DOMAIN_ID, &v, &why) < 0)
                return usage_error("--domain '%s': %s (expected 0..%d)", arg, why, MAX_DOMAIN_ID);
            a->domain = (dds_domainid_t)v;
            break;
        case OPT_TIMEOUT:
            if (cli_parse_double(arg, &a->timeout_s, &why) < 0)
                return usage_error("--timeout '%.64s': %s", arg, why);
            if (!(a->timeout_s > 0.0) || a->timeout_s > MAX_TIMEOUT_S)
                return usage_error("--timeout '%.64s': out of range (expected > 0 and <= %g seconds)", arg,
                                   MAX_TIMEOUT_S);
            break;
        case OPT_RUN_ID:
            a->run_id = arg;
            break;
        case OPT_NO_PLOT:
            a->no_plot = true;
            break;
        case OPT_NO_RECORD:
            a->no_record = true;
            break;
        case OPT_QUIET:
            a->quiet = true;
            break;
        default:
            return usage_error("internal: unhandled option");
        }
    }
    if (!a->verb)
        return usage_error("missing command (run or abort)");
    if (strcmp(a->verb, "run") == 0) {
        if (!a->file)
            return usage_error("run: missing experiment FILE");
    } else if (strcmp(a->verb, "abort") == 0) {
        if (a->json || a->run_id || a->no_plot || a->no_record || a->out != NULL)
            return usage_error("abort takes only --valve-id, --domain and --timeout");
    } else {
        return usage_error("unknown command '%.64s' (run or abort)", a->verb);
    }
    return -1;
}

static int64_t mono_ns(void)
{
    struct timespec ts;

    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static int mkdir_p(const char *path)
{
    char tmp[4096];

    if (snprintf(tmp, sizeof(tmp), "%s", path) >= (int)sizeof(tmp))
        return -ENAMETOOLONG;
    for (char *p = tmp + 1; *p; p++) {
        if (*p != '/')
            continue;
        *p = '\0';
        if (mkdir(tmp, 0777) != 0 && errno != EEXIST)
            return -errno;
        *p = '/';
    }
    if (mkdir(tmp, 0777) != 0 && errno != EEXIST)
        return -errno;
    return 0;
}

static int copy_file(const char *from, const char *to)
{
    char buf[8192];
    size_t n;
    int rc = 0;
    FILE *in = fopen(from, "rb"), *out = in ? fopen(to, "wb") : NULL;

    if (!in || !out)
        rc = -errno;
    while (rc == 0 && (n = fread(buf, 1, sizeof(buf), in)) > 0)
        if (fwrite(buf, 1, n, out) != n)
            rc = -errno;
    if (in && ferror(in))
        rc = -EIO;
    if (in)
        fclose(in);
    if (out && fclose(out) != 0 && rc == 0)
        rc = -errno;
    return rc;
}

static struct ecav_client *connect_valve(const struct args *a, int *ret_exit)
{
    struct ecav_client_options o;
    struct ecav_client *c;
    int r;

    ecav_client_options_init(&o);
    o.domain = a->domain;
    o.program = PROG;
    r = ecav_client_create(a->valve_id, &o, &c);
    if (r < 0) {
        cli_report_join_error(PROG, a->domain, r);
        *ret_exit = EXIT_LOCAL;
        return NULL;
    }
    return c;
}

static void progress(const struct rec *rec, const char *run_id, double planned, bool tty)
{
    double el = rec->have_t0 && rec->have_last ? (double)(rec->last.t_ns - rec->t0_ns) * 1e-9 : 0.0;
    char line[256];

    snprintf(line, sizeof(line), "%s: %7.2f / %.2f s  %-10s switches %u  x %.4f mm  lost %" PRIu64, run_id,
             el, planned, rec->have_last ? ecav_client_state_name(rec->last.state) : "-", rec->switches,
             rec->have_last ? rec->last.position_mm : NAN, rec->seq.lost);
    if (tty)
        fprintf(stderr, "\r%s\033[K", line);
    else
        fprintf(stderr, "%s\n", line);
    fflush(stderr);
}

static int do_abort(const struct args *a)
{
    int ex = EXIT_COMPLETED, r;
    struct ecav_client *c = connect_valve(a, &ex);
    ecav_CommandAck ack;
    int tmo = (int)(a->timeout_s * 1000.0);

    if (!c)
        return ex;
    r = ecav_client_wait_for_service(c, tmo);
    if (r == 0)
        r = ecav_client_abort_experiment(c, tmo, &ack);
    if (r == 0) {
        fprintf(stderr, PROG ": STOP accepted by valve '%s'\n", a->valve_id);
    } else if (r == ECAV_CLIENT_REJECTED) {
        char clean[200];

        cli_sanitize(clean, sizeof(clean), ack.reason, false);
        fprintf(stderr, PROG ": STOP rejected (%s): %s\n", ecav_client_errno_name(ack.code), clean);
        ex = EXIT_FAILED;
    } else {
        fprintf(stderr, PROG ": no ecavd answers for valve '%s' on domain %u within %g s (%s)\n", a->valve_id,
                (unsigned)ecav_client_domain_id(c), a->timeout_s, strerror(-r));
        ex = EXIT_NO_SERVICE;
    }
    ecav_client_destroy(c);
    return ex;
}

static int do_run(const struct args *a)
{
    static struct expfile ef; /* ~12 KB of lists */
    ecav_ExperimentConfig cfg;
    ecav_ExperimentResult *res = NULL;
    ecav_CommandAck ack;
    ecav_Status st;
    struct rec rec;
    char dir[4096], path[4200];
    int ex = EXIT_COMPLETED, r;
    int tmo = (int)(a->timeout_s * 1000.0);
    bool tty = isatty(STDERR_FILENO) != 0;

    if (load_file(&ef, a->file, &cfg) < 0) {
        fprintf(stderr, PROG ": %s\n", ef.err);
        return EXIT_USAGE;
    }
    if (a->run_id) {
        size_t n = strlen(a->run_id);

        if (n == 0 || n > 64 || a->run_id[0] == '.' ||
            strspn(a->run_id, "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789._-") != n)
            return usage_error("--run-id: must be 1 to 64 of A-Z a-z 0-9 . _ - (not starting with '.')");
        snprintf(cfg.run_id, sizeof(cfg.run_id), "%s", a->run_id);
    }
    if (cfg.run_id[0] == '\0') {
        time_t now = time(NULL);
        struct tm tmv;
        char stamp[32];

        localtime_r(&now, &tmv);
        strftime(stamp, sizeof(stamp), "%Y%m%d-%H%M%S", &tmv);
        snprintf(cfg.run_id, sizeof(cfg.run_id), "%s-%s-%ld", ecav_client_experiment_kind_name(cfg.kind),
                 stamp, (long)getpid());
    }
    double planned = planned_s(&cfg);

    struct ecav_client *c = connect_valve(a, &ex);
    if (!c)
        return ex;
    memset(&rec, 0, sizeof(rec));
    ecav_client_seq_init(&rec.seq);
    rec.off = a->no_record;
    if ((!a->no_record && (r = ecav_client_telemetry_subscribe(c)) < 0) ||
        (r = ecav_client_experiment_open(c)) < 0) {
        fprintf(stderr, PROG ": cannot create the DDS readers and writers: %s\n", strerror(-r));
        ex = EXIT_LOCAL;
        goto out_destroy;
    }
    r = ecav_client_wait_for_experiment_service(c, tmo);
    if (r < 0) {
        fprintf(stderr,
                PROG
                ": no ecavd answers for valve '%s' on domain %u within %g s (is the service running? same "
                "domain / CYCLONEDDS_URI?)\n",
                a->valve_id, (unsigned)ecav_client_domain_id(c), a->timeout_s);
        ex = EXIT_NO_SERVICE;
        goto out_destroy;
    }
    if (ef.valve_type[0] && ecav_client_get_status(c, NULL, tmo, &st) == 0 &&
        strcmp(st.valve_type, ef.valve_type) != 0) {
        char clean[40];

        cli_sanitize(clean, sizeof(clean), st.valve_type, true);
        fprintf(stderr, PROG ": %s:%d: [experiment] valve_type: the file is for a %s, valve '%s' is a %s\n",
                a->file, ef.line[KY_VALVE_TYPE], ef.valve_type, a->valve_id, clean);
        ex = EXIT_USAGE;
        goto out_destroy;
    }

    /* The run's directory, the config copy and the CSV, before anything is sent. */
    if (snprintf(dir, sizeof(dir), "%s/run-%s", a->out ? a->out : DEFAULT_OUT, cfg.run_id) >=
            (int)sizeof(dir) ||
        (r = mkdir_p(dir)) < 0) {
        fprintf(stderr, PROG ": cannot create '%s': %s\n", dir, strerror(r < 0 ? -r : ENAMETOOLONG));
        ex = EXIT_FAILED;
        goto out_destroy;
    }
    snprintf(path, sizeof(path), "%s/config.ini", dir);
    if ((r = copy_file(a->file, path)) < 0) {
        fprintf(stderr, PROG ": cannot write '%s': %s\n", path, strerror(-r));
        ex = EXIT_FAILED;
        goto out_destroy;
    }
    if (!a->no_record) {
        snprintf(rec.csv_path, sizeof(rec.csv_path), "%s/telemetry.csv", dir);
        rec.csv = fopen(rec.csv_path, "w");
        if (!rec.csv) {
            fprintf(stderr, PROG ": cannot write '%s': %s\n", rec.csv_path, strerror(errno));
            ex = EXIT_FAILED;
            goto out_destroy;
        }
        setvbuf(rec.csv, NULL, _IOFBF, 1 << 20);
        fputs(CSV_HEADER, rec.csv);
    }

    r = ecav_client_start_experiment(c, &cfg, tmo, &ack);
    if (r == ECAV_CLIENT_REJECTED) {
        char clean[200];

        cli_sanitize(clean, sizeof(clean), ack.reason, false);
        fprintf(stderr, PROG ": rejected (-%s): %s\n", ecav_client_errno_name(ack.code), clean);
        ex = EXIT_FAILED;
        goto out_close;
    }
    if (r < 0) {
        fprintf(stderr, PROG ": the service did not acknowledge the experiment within %g s (%s)\n",
                a->timeout_s, strerror(-r));
        ex = EXIT_NO_SERVICE;
        goto out_close;
    }

    int64_t t_start = mono_ns(), deadline = t_start + (int64_t)((planned + a->timeout_s) * 1e9);
    int64_t next_line = t_start, tail_end = 0;
    bool stop_sent = false;
    for (;;) {
        /* Without a record, the wait for the result is the pause between progress lines. */
        r = a->no_record ? 0 : ecav_client_telemetry_poll(c, POLL_MS, on_batch, &rec);
        if (r < 0) {
            fprintf(stderr, PROG ": reading telemetry failed: %s\n", strerror(-r));
            ex = EXIT_FAILED;
            break;
        }
        int64_t now = mono_ns();
        if (stop_signal && !stop_sent) {
            stop_sent = true;
            if (!a->quiet && tty)
                fputc('\n', stderr);
            fprintf(stderr, PROG ": interrupted: sending STOP (the run ends ABORTED)\n");
            if (ecav_client_abort_experiment(c, tmo, &ack) != 0)
                fprintf(stderr, PROG ": STOP was not accepted\n");
        }
        if (!res) {
            r = ecav_client_wait_experiment_result(c, cfg.run_id, cfg.seq, a->no_record ? POLL_MS : 0, &res);
            if (r == 0) {
                rec.stop_after = true;
                rec.last_stop_seq = res->last_sample_seq;
                tail_end = now + TAIL_NS;
            } else if (r != -ETIMEDOUT) {
                fprintf(stderr, PROG ": reading the result failed: %s\n", strerror(-r));
                ex = EXIT_FAILED;
                break;
            } else if (now > deadline) {
                if (!a->quiet && tty)
                    fputc('\n', stderr);
                fprintf(stderr, PROG ": no result for run %s within %.1f s (planned %.1f s + --timeout)\n",
                        cfg.run_id, (double)(now - t_start) * 1e-9, planned);
                ex = EXIT_NO_SERVICE;
                break;
            }
        }
        if (!a->quiet && now >= next_line) {
            progress(&rec, cfg.run_id, planned, tty);
            next_line = now + (tty ? 100000000 : 1000000000);
        }
        if (res && (a->no_record || rec.tail_done || now >= tail_end))
            break;
    }
    if (!a->quiet && tty)
        fputc('\n', stderr);

out_close:
    if (rec.csv) {
        if (fclose(rec.csv) != 0 && rec.csv_errno == 0)
            rec.csv_errno = errno;
        rec.csv = NULL;
        if (rec.csv_errno) {
            fprintf(stderr, PROG ": writing '%s' failed: %s\n", rec.csv_path, strerror(rec.csv_errno));
            ex = EXIT_FAILED;
        }
    }
    if (res) {
        json_t *j = result_json(res);

        snprintf(path, sizeof(path), "%s/result.json", dir);
        if (!j ||
            json_dump_file(j, path, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(12)) != 0) {
            fprintf(stderr, PROG ": cannot write '%s'\n", path);
            ex = EXIT_FAILED;
        }
        if (!a->no_plot)
            make_plots(dir, res, &rec);
        if (a->json) {
            if (j)
                json_dumpf(j, stdout, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(12));
            fputc('\n', stdout);
        } else {
            print_summary(stdout, res, dir, &rec);
        }
        json_decref(j);
        if (res->outcome != ecav_EXP_COMPLETED) {
            char clean[200];

            cli_sanitize(clean, sizeof(clean), res->reason, false);
            fprintf(stderr, PROG ": run %s %s: %s\n", res->run_id, ecav_client_outcome_name(res->outcome),
                    clean);
            if (ex == EXIT_COMPLETED)
                ex = EXIT_FAILED;
        }
        ecav_client_experiment_result_free(res);
    }
out_destroy:
    if (rec.csv)
        fclose(rec.csv);
    ecav_client_destroy(c);
    return ex;
}

int main(int argc, char **argv)
{
    struct args a = {.valve_id = DEFAULT_VALVE, .domain = DDS_DOMAIN_DEFAULT, .timeout_s = DEFAULT_TIMEOUT_S};
    int rc = parse_args(argc, argv, &a);
    struct sigaction sa;

    if (rc >= 0)
        return rc;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    if (strcmp(a.verb, "abort") == 0)
        return do_abort(&a);
    return do_run(&a);
}
