/* ecav-sim: run the ECAV model offline with a peak-and-hold drive and print the Section 6.7 response
 * metrics (delay to 10 %, transition 10-90 %, interpolated crossings) and the real-time factor.
 *
 *   ecav-sim [--valve poppet|spool|actuator] [--params FILE] [--set section.key=value]...
 *            [--drive open@MS|close@MS|off@MS]... [--peak-v 55] [--hold-v 12] [--peak-ms 12]
 *            [--reverse-ms 0] [--rpm R] [--duration MS] [--dt-us 200] [--csv FILE] [--json]
 *            [--dump-params]
 *
 * Default drive: open at 1 ms. The metric signal is the position (poppet, actuator) or the A-B pressure
 * difference (spool); the final value of a move is the signal just before the next command (or the end).
 */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ecav/sim.h"

#define MAX_EVENTS 1024

enum ev_kind { EV_OPEN, EV_CLOSE, EV_OFF };

struct event {
    enum ev_kind kind;
    double t_s;
};

struct drive_cfg {
    double peak_v, hold_v, peak_s, reverse_s, rpm;
};

static void usage(FILE *f)
{
    fprintf(f,
            "usage: ecav-sim [--valve poppet|spool|actuator] [--params FILE] [--set section.key=value]...\n"
            "                [--drive open@MS|close@MS|off@MS]... [--peak-v V] [--hold-v V] [--peak-ms MS]\n"
            "                [--reverse-ms MS] [--rpm RPM] [--duration MS] [--dt-us US] [--csv FILE]\n"
            "                [--json] [--dump-params]\n");
}

static int parse_num(const char *s, double lo, double hi, double *ret)
{
    char *end;
    double d;

    errno = 0;
    d = strtod(s, &end);
    if (end == s || *end || errno || !isfinite(d) || d < lo || d > hi)
        return -EINVAL;
    *ret = d;
    return 0;
}

static int parse_event(const char *s, struct event *ev)
{
    const char *at = strchr(s, '@');
    size_t n = at ? (size_t)(at - s) : 0;

    if (!at)
        return -EINVAL;
    if (n == 4 && !strncmp(s, "open", 4))
        ev->kind = EV_OPEN;
    else if (n == 5 && !strncmp(s, "close", 5))
        ev->kind = EV_CLOSE;
    else if (n == 3 && !strncmp(s, "off", 3))
        ev->kind = EV_OFF;
    else
        return -EINVAL;
    if (parse_num(at + 1, 0.0, 1e6, &ev->t_s) < 0)
        return -EINVAL;
    ev->t_s *= 1e-3;
    return 0;
}

/* The peak-and-hold sequencer of the bench (Section 6.5.1): the driven coil gets peak_v for peak_s, then
 * hold_v as PWM average; the released coil gets a reverse peak for reverse_s, then the bridge is off. */
static void drive_at(const struct drive_cfg *d, const struct event *evs, int nev, double t,
                     struct sim_input *in)
{
    int active = -1; /* coil driven, or -1 */
    double t_on = 0.0, t_rel[SIM_NCOILS] = {-1.0, -1.0};

    for (int e = 0; e < nev && evs[e].t_s <= t; e++) {
        int coil = evs[e].kind == EV_OPEN ? SIM_COIL_OPEN : evs[e].kind == EV_CLOSE ? SIM_COIL_CLOSE : -1;
        if (active >= 0 && active != coil)
            t_rel[active] = evs[e].t_s;
        if (coil >= 0 && coil != active) {
            t_on = evs[e].t_s;
            t_rel[coil] = -1.0;
        }
        active = coil;
    }
    in->supply_v = d->peak_v;
    in->disk_rpm = d->rpm;
    for (int k = 0; k < SIM_NCOILS; k++) {
        in->coil_polarity[k] = 0;
        in->coil_duty[k] = 0.0;
        if (k == active) {
            in->coil_polarity[k] = 1;
            in->coil_duty[k] = t - t_on < d->peak_s ? 1.0 : d->hold_v / d->peak_v;
        } else if (t_rel[k] >= 0.0 && t - t_rel[k] < d->reverse_s) {
            in->coil_polarity[k] = -1;
            in->coil_duty[k] = 1.0;
        }
    }
}

static double now_s(void)
{
    struct timespec ts;

    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"valve", required_argument, NULL, 'v'},   {"params", required_argument, NULL, 'p'},
        {"set", required_argument, NULL, 's'},     {"drive", required_argument, NULL, 'd'},
        {"peak-v", required_argument, NULL, 'P'},  {"hold-v", required_argument, NULL, 'H'},
        {"peak-ms", required_argument, NULL, 'T'}, {"reverse-ms", required_argument, NULL, 'R'},
        {"rpm", required_argument, NULL, 'r'},     {"duration", required_argument, NULL, 'D'},
        {"dt-us", required_argument, NULL, 't'},   {"csv", required_argument, NULL, 'c'},
        {"json", no_argument, NULL, 'j'},          {"dump-params", no_argument, NULL, 'u'},
        {"help", no_argument, NULL, 'h'},          {NULL, 0, NULL, 0},
    };
    enum sim_valve valve = SIM_POPPET;
    const char *params_path = NULL, *csv_path = NULL;
    const char *sets[64];
    int nsets = 0, json = 0, dump = 0, have_rpm = 0;
    struct event evs[MAX_EVENTS];
    int nev = 0;
    struct drive_cfg dc = {55.0, 12.0, 12e-3, 0.0, 0.0};
    double duration = 0.05, dt = 200e-6, d;
    struct sim_params *p = NULL;
    struct sim *s = NULL;
    struct sim_input in;
    struct sim_outputs o;
    FILE *csv = NULL;
    double *ts = NULL, *xs = NULL, *dps = NULL;
    size_t n, cap;
    char err[512];
    int c, rc, status = 1;
    double wall, worst = 0.0;
    unsigned long n_over = 0;

    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (c) {
        case 'v':
            if (sim_valve_parse(optarg, &valve) < 0) {
                fprintf(stderr, "ecav-sim: --valve %s: allowed poppet, spool, actuator\n", optarg);
                return 2;
            }
            break;
        case 'p':
            params_path = optarg;
            break;
        case 's':
            if (nsets == 64) {
                fprintf(stderr, "ecav-sim: at most 64 --set\n");
                return 2;
            }
            sets[nsets++] = optarg;
            break;
        case 'd':
            if (nev == MAX_EVENTS || parse_event(optarg, &evs[nev]) < 0 ||
                (nev > 0 && evs[nev].t_s < evs[nev - 1].t_s)) {
                fprintf(stderr,
                        "ecav-sim: --drive %s: allowed open@MS, close@MS, off@MS in time order (max %d)\n",
                        optarg, MAX_EVENTS);
                return 2;
            }
            nev++;
            break;
        case 'P':
        case 'H':
        case 'T':
        case 'R':
        case 'r':
        case 'D':
        case 't':
            if (parse_num(optarg, 0.0, 1e6, &d) < 0) {
                fprintf(stderr, "ecav-sim: %s: \"%s\": allowed a non-negative number\n", argv[optind - 1],
                        optarg);
                return 2;
            }
            if (c == 'P')
                dc.peak_v = d;
            else if (c == 'H')
                dc.hold_v = d;
            else if (c == 'T')
                dc.peak_s = d * 1e-3;
            else if (c == 'R')
                dc.reverse_s = d * 1e-3;
            else if (c == 'r') {
                dc.rpm = d;
                have_rpm = 1;
            } else if (c == 'D')
                duration = d * 1e-3;
            else
                dt = d * 1e-6;
            break;
        case 'c':
            csv_path = optarg;
            break;
        case 'j':
            json = 1;
            break;
        case 'u':
            dump = 1;
            break;
        case 'h':
            usage(stdout);
            return 0;
        default:
            usage(stderr);
            return 2;
        }
    }
    if (optind < argc || dc.peak_v <= 0.0 || dc.hold_v > dc.peak_v || dt < 1e-7 || dt > 1.0) {
        usage(stderr);
        return 2;
    }
    rc = params_path ? sim_params_load(params_path, valve, &p, err, sizeof(err))
                     : sim_params_create(valve, &p);
    if (rc < 0) {
        fprintf(stderr, "ecav-sim: %s\n", params_path ? err : strerror(-rc));
        return 1;
    }
    for (int i = 0; i < nsets; i++) {
        char name[128];
        const char *eq = strchr(sets[i], '=');
        size_t len = eq ? (size_t)(eq - sets[i]) : 0;

        if (!eq || len == 0 || len >= sizeof(name)) {
            fprintf(stderr, "ecav-sim: --set %s: allowed section.key=value\n", sets[i]);
            goto out;
        }
        memcpy(name, sets[i], len);
        name[len] = '\0';
        if (sim_params_set(p, name, eq + 1, err, sizeof(err)) < 0) {
            fprintf(stderr, "ecav-sim: --set %s\n", err);
            goto out;
        }
    }
    if (dump) {
        status = sim_params_write(p, stdout) < 0;
        goto out;
    }
    if (nev == 0) {
        evs[0].kind = EV_OPEN;
        evs[0].t_s = 1e-3;
        nev = 1;
    }
    rc = sim_create(p, &s);
    if (rc < 0) {
        fprintf(stderr, "ecav-sim: cannot create the model: %s\n", strerror(-rc));
        goto out;
    }
    sim_default_input(p, &in);
    if (!have_rpm)
        dc.rpm = in.disk_rpm;
    if (csv_path) {
        csv = fopen(csv_path, "w");
        if (!csv) {
            fprintf(stderr, "ecav-sim: %s: %s\n", csv_path, strerror(errno));
            goto out;
        }
        fprintf(csv, "t_ms,position_mm,velocity_m_s,i_open_a,i_close_a,b_open_t,b_close_t,brem_open_t,"
                     "brem_close_t,f_open_n,f_close_n,f_spring_n,f_friction_n,f_flow_n,f_wall_n,p_supply_bar,"
                     "p_a_bar,p_b_bar,flow_lpm,disk_rpm,steps\n");
    }
    cap = (size_t)(duration / dt) + 2;
    ts = malloc(cap * sizeof(*ts));
    xs = malloc(cap * sizeof(*xs));
    dps = malloc(cap * sizeof(*dps));
    if (!ts || !xs || !dps) {
        fprintf(stderr, "ecav-sim: out of memory\n");
        goto out;
    }
    n = 0;
    wall = 0.0;
    for (;;) {
        sim_get_outputs(s, &o);
        if (n < cap) {
            ts[n] = o.t_s;
            xs[n] = o.position_mm;
            dps[n] = o.p_a_bar - o.p_b_bar;
            n++;
        }
        if (csv)
            fprintf(
                csv,
                "%.4f,%.6f,%.6f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,"
                "%.4f,%.2f,%lu\n",
                o.t_s * 1e3, o.position_mm, o.velocity_m_s, o.coil_a[0], o.coil_a[1], o.b_t[0], o.b_t[1],
                o.b_rem_t[0], o.b_rem_t[1], o.f_clutch_n[0], o.f_clutch_n[1], o.f_spring_n, o.f_friction_n,
                o.f_flow_n, o.f_wall_n, o.p_supply_bar, o.p_a_bar, o.p_b_bar, o.flow_lpm, o.disk_rpm,
                o.steps);
        if (o.t_s >= duration - 0.5 * dt)
            break;
        drive_at(&dc, evs, nev, o.t_s + 0.5 * dt, &in);
        {
            double t0 = now_s(), w;
            rc = sim_step(s, &in, dt);
            w = now_s() - t0;
            wall += w;
            if (w > worst)
                worst = w;
            if (w > dt)
                n_over++;
        }
        if (rc < 0) {
            fprintf(stderr, "ecav-sim: solver failed at t = %.4f ms: %s\n", o.t_s * 1e3, strerror(-rc));
            goto out;
        }
    }
    sim_get_outputs(s, &o);

    if (json)
        printf("{\"valve\": \"%s\", \"dt_us\": %g, \"duration_ms\": %g, \"realtime_factor\": %.1f, "
               "\"worst_step_us\": %.1f, \"steps_over_dt\": %lu, \"cvode_steps\": %lu, \"moves\": [",
               sim_valve_name(sim_params_valve(p)), dt * 1e6, duration * 1e3, duration / wall, worst * 1e6,
               n_over, o.steps);
    else
        printf(
            "valve %s, dt %g us, %g ms simulated in %.3f ms: real-time factor %.1f, %lu CVODE steps; worst "
            "step %.1f us, %lu steps longer than dt\n",
            sim_valve_name(sim_params_valve(p)), dt * 1e6, duration * 1e3, wall * 1e3, duration / wall,
            o.steps, worst * 1e6, n_over);
    for (int e = 0; e < nev; e++) {
        const double *sig = sim_params_valve(p) == SIM_SPOOL ? dps : xs;
        double tend = e + 1 < nev ? evs[e + 1].t_s : duration;
        size_t i0 = 0, i1 = 0;
        struct sim_response r;

        for (size_t i = 0; i < n; i++) {
            if (ts[i] <= evs[e].t_s + 1e-12)
                i0 = i;
            if (ts[i] <= tend - 0.5 * dt)
                i1 = i;
        }
        rc = sim_response_metrics(ts, sig, i1 + 1, evs[e].t_s, sig[i0], sig[i1], &r);
        if (json)
            printf("%s{\"command\": \"%s\", \"t_ms\": %g, \"from\": %.4f, \"to\": %.4f, ", e ? ", " : "",
                   evs[e].kind == EV_OPEN    ? "open"
                   : evs[e].kind == EV_CLOSE ? "close"
                                             : "off",
                   evs[e].t_s * 1e3, sig[i0], sig[i1]);
        else
            printf("%-5s at %8.3f ms: %s %.4f -> %.4f",
                   evs[e].kind == EV_OPEN    ? "open"
                   : evs[e].kind == EV_CLOSE ? "close"
                                             : "off",
                   evs[e].t_s * 1e3, sim_params_valve(p) == SIM_SPOOL ? "dp_ab_bar" : "position_mm", sig[i0],
                   sig[i1]);
        if (rc == 0 && fabs(sig[i1] - sig[i0]) > 1e-3) {
            if (json)
                printf(
                    "\"delay_ms\": %.4f, \"transition_ms\": %.4f, \"total_ms\": %.4f, \"reach98_ms\": %.4f}",
                    r.delay_s * 1e3, r.transition_s * 1e3, r.total_s * 1e3, (r.t98_s - evs[e].t_s) * 1e3);
            else
                printf("  delay %.3f ms  transition %.3f ms  total %.3f ms  98%% at %.3f ms\n",
                       r.delay_s * 1e3, r.transition_s * 1e3, r.total_s * 1e3, (r.t98_s - evs[e].t_s) * 1e3);
        } else {
            if (json)
                printf(
                    "\"delay_ms\": null, \"transition_ms\": null, \"total_ms\": null, \"reach98_ms\": null}");
            else
                printf("  (no move)\n");
        }
    }
    if (json)
        printf("], \"final\": {\"position_mm\": %.4f, \"p_supply_bar\": %.3f, \"p_a_bar\": %.3f, "
               "\"p_b_bar\": %.3f, "
               "\"flow_lpm\": %.3f}}\n",
               o.position_mm, o.p_supply_bar, o.p_a_bar, o.p_b_bar, o.flow_lpm);
    else
        printf(
            "final: position %.4f mm, p_supply %.3f bar, p_a %.3f bar, p_b %.3f bar, flow %.3f L/min, coil "
            "%.3f / %.3f A\n",
            o.position_mm, o.p_supply_bar, o.p_a_bar, o.p_b_bar, o.flow_lpm, o.coil_a[0], o.coil_a[1]);
    status = 0;
out:
    if (csv && fclose(csv) != 0) {
        fprintf(stderr, "ecav-sim: %s: write failed\n", csv_path);
        status = 1;
    }
    free(ts);
    free(xs);
    free(dps);
    sim_destroy(s);
    sim_params_destroy(p);
    return status;
}
