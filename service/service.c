/* ecavd service: control-loop thread, DDS thread and the queues between them (see service.h). */
#include "ecav/service.h"

#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>
#include <time.h>

#include <dds/dds.h>
#include <systemd/sd-daemon.h>

#include "ecav/backend.h"
#include "ecav/controller.h"
#include "ecav/experiment.h"
#include "ecav/experiment_idl.h"
#include "ecav/spsc.h"
#include "ecav/state.h"
#include "ecav/topics.h"
#include "ecav/types.h"

/* The core's numbers are the IDL's numbers: checked here, where both are visible. */
_Static_assert(ECAV_FAULT_COMMAND_EXPIRED == ecav_FAULT_COMMAND_EXPIRED, "fault bits");
_Static_assert(ECAV_FAULT_OVERCURRENT_PEAK == ecav_FAULT_OVERCURRENT_PEAK, "fault bits");
_Static_assert(ECAV_FAULT_OVERCURRENT_CONT == ecav_FAULT_OVERCURRENT_CONT, "fault bits");
_Static_assert(ECAV_FAULT_POSITION_SENSOR == ecav_FAULT_POSITION_SENSOR, "fault bits");
_Static_assert(ECAV_FAULT_SUPPLY_PRESSURE == ecav_FAULT_SUPPLY_PRESSURE, "fault bits");
_Static_assert(ECAV_FAULT_FOLLOWING_ERROR == ecav_FAULT_FOLLOWING_ERROR, "fault bits");
_Static_assert(ECAV_FAULT_BACKEND_IO == ecav_FAULT_BACKEND_IO, "fault bits");
_Static_assert(ECAV_FAULT_LOOP_OVERRUN == ecav_FAULT_LOOP_OVERRUN, "fault bits");
_Static_assert(ECAV_FAULT_SENSOR == ecav_FAULT_SENSOR, "fault bits");
_Static_assert(ECAV_FAULT_COIL == ecav_FAULT_COIL, "fault bits");
_Static_assert((int)CTL_DISARMED == (int)ecav_VALVE_DISARMED && (int)CTL_ESTOP == (int)ecav_VALVE_ESTOP,
               "states");
_Static_assert((int)CTL_CMD_ARM == (int)ecav_CMD_ARM && (int)CTL_CMD_ESTOP == (int)ecav_CMD_ESTOP,
               "commands");
_Static_assert((int)CTL_MODE_SAFE == (int)ecav_MODE_SAFE && (int)CTL_MODE_RELEASE == (int)ecav_MODE_RELEASE,
               "modes");

#define CMD_QUEUE    256
#define EVENT_QUEUE  1024
#define TAKE_BATCH   32
#define LAT_BINS     10000 /* wake-up latency histogram: 1 us bins, last bin is ">= 9999 us" */
#define DDS_POLL_NS  DDS_MSECS(1)
#define FLUSH_AGE_NS 5000000 /* publish a partial telemetry batch once its oldest sample is this old */
#define THREAD_STACK (512 * 1024)
#define ACK_BACKLOG  8192 /* acks waiting for the ack writer (a slow reader filled its history) */
#define MAX_CLIENTS  512  /* (writer, client_id) pairs whose last seq is remembered, least recent evicted */
/* client_id prefix of what the service itself publishes (the republished experiment config): reserved, so
 * no ecavd ever runs a config another ecavd republished from its state file. */
#define SERVICE_CLIENT_PREFIX "ecavd/"

/* DDS thread -> loop: one command to apply, or (set_drive) a new drive from ecav/settings. */
struct cmd_msg {
    struct ctl_command cmd;
    bool set_drive;
    struct ctl_drive_settings drive; /* as sent: a NaN field keeps the value in effect */
    uint64_t writer; /* the DDS writer it came from: acks are matched to (writer, client_id, seq) */
    char client_id[65];
};

/* Loop -> DDS thread: the verdict on a command, or a change of the valve's state. */
/* DDS thread -> loop: an experiment to start (created, validated; the loop only starts and steps it). */
struct exp_msg {
    struct exp_runner *run;
    uint32_t seq;
    uint64_t writer;
    char client_id[65];
};

/* EV_EXP_DONE hands a finished runner back for publication and freeing; EV_EXP_DISCARD one that never ran:
 * the loop neither allocates nor frees. */
enum event_type { EV_ACK, EV_STATUS, EV_LOG, EV_EXP_DONE, EV_EXP_DISCARD };
struct event_msg {
    enum event_type type;
    uint32_t seq;
    int32_t code;
    uint64_t writer; /* EV_ACK */
    char client_id[65];
    char reason[161];
    /* EV_STATUS */
    enum ctl_state state;
    enum ctl_mode mode;
    uint32_t faults;
    double setpoint_mm;
    /* EV_EXP_DONE, EV_EXP_DISCARD */
    struct exp_runner *run;
    /* EV_ACK of an experiment config */
    bool experiment;
    /* EV_ACK of a settings change that was applied */
    bool drive_changed;
    struct ctl_drive_settings drive;
};

struct valve {
    char id[33];
    const struct ecav_backend_ops *ops;
    void *be;
    struct ecav_backend_info info;
    struct ctl *ctl;
    struct spsc *cmd_q;     /* DDS -> loop */
    struct spsc *ev_q;      /* loop -> DDS */
    struct spsc *tel_q;     /* loop -> DDS: ecav_TelemetrySample */
    struct spsc *exp_q;     /* DDS -> loop: struct exp_msg */
    struct ctl_config cc;   /* the controller's config (experiment configs are validated against it) */
    struct exp_runner *exp; /* loop thread: the running experiment, or NULL */

    /* Loop-thread state. */
    uint64_t sample_seq;
    uint32_t io_faults; /* backend I/O errors seen, fed to the next ctl_step */
    char io_reason[96];
    struct ctl_output last;
    bool have_last;
    char last_client[65];
    _Atomic uint64_t tel_dropped;
    _Atomic uint64_t ev_dropped;

    /* DDS-thread state. */
    ecav_TelemetrySample batch[128];
    uint32_t nbatch;
    int64_t batch_first_wall_ns;
    uint64_t batch_seq;
    uint64_t tel_published;
    ecav_Status status;
    bool status_dirty;
    /* Configs handed to the loop (exp_q), kept until the loop's ack says whether they started. */
    struct pending_exp {
        bool used;
        uint64_t writer;
        uint32_t seq;
        struct exp_config cfg;
    } pending[4];
    int64_t status_next_ns;
};

/* Last seq seen from one client_id on one DDS writer (DDS thread only). A seq orders the commands of one
 * sender session: a new writer (a new ecavctl run, a restarted program) starts its own sequence, while a
 * replay or reordering within a session is refused however long the session was silent. */
struct client_seq {
    char id[65];
    uint64_t writer; /* publication handle */
    uint32_t last_seq;
    int64_t last_ns;
    /* The last ack written to this client, replayed when the same seq arrives again (a client's resend). */
    bool acked;
    uint32_t ack_seq;
    int32_t ack_code;
    char ack_reason[161];
};

struct svc {
    struct ecav_config cfg;
    int64_t period_ns;
    bool free_running;
    struct valve valves[ECAV_CONFIG_MAX_VALVES];
    size_t nvalves;

    dds_entity_t participant, t[ECAV_T_COUNT];
    dds_entity_t rd_cmd, wr_ack, wr_status, wr_tel, waitset, rc_cmd;
    dds_entity_t rd_exp, wr_result, rc_exp;
    dds_entity_t rd_settings, rc_settings, wr_expcfg; /* wr_expcfg: republishes the saved experiment config */
    pthread_t loop_thread, dds_thread;
    int dma_fd; /* /dev/cpu_dma_latency held open while running, or -1 */
    bool loop_started, dds_started;
    _Atomic int stop_req;        /* set by svc_stop */
    _Atomic int loop_done;       /* loop has driven everything safe and exited */
    _Atomic unsigned inject_req; /* fault drills requested (svc_inject_next) */
    unsigned inject_done;        /* ... and applied by the loop */
    int loop_rc, dds_rc;

    /* Loop statistics (written by the loop, read by the DDS thread). */
    _Atomic uint64_t lat_bins[LAT_BINS];
    _Atomic uint64_t lat_max_ns;
    _Atomic uint64_t loop_count;
    _Atomic uint64_t overruns;
    uint64_t lat_snapshot[LAT_BINS]; /* DDS thread's copy for percentiles */

    /* DDS thread only. */
    struct client_seq clients[MAX_CLIENTS];
    /* Acks the writer could not take yet (its history is full until a slow reader catches up): written, in
     * order, before any newer one, so every command still gets its one ack without the DDS thread blocking.
     */
    ecav_CommandAck *ack_backlog;
    size_t ack_head, ack_count;
    uint64_t acks_lost;           /* only when the backlog itself overflowed: logged */
    struct state state;           /* what [service] state_file holds (or will hold) */
    uint64_t watchdog_loop_count; /* loop_count at the last systemd watchdog ping */
    int64_t watchdog_next_ns, watchdog_period_ns;
};

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static struct timespec to_ts(int64_t ns)
{
    struct timespec ts = {.tv_sec = ns / 1000000000, .tv_nsec = ns % 1000000000};
    return ts;
}

static const struct ecav_backend_ops *const backends[] = {&ecav_backend_sim, &ecav_backend_hw};

const struct ecav_backend_ops *ecav_backend_find(const char *name)
{
    for (size_t i = 0; i < sizeof(backends) / sizeof(backends[0]); i++)
        if (strcmp(backends[i]->name, name) == 0)
            return backends[i];
    return NULL;
}

/* ---------------------------------------------------------------- loop thread */

static void push_event(struct valve *v, const struct event_msg *ev)
{
    if (spsc_push(v->ev_q, ev) < 0)
        atomic_fetch_add_explicit(&v->ev_dropped, 1, memory_order_relaxed);
}

/* Experiments handed over by the DDS thread: started now (acked with the verdict) or handed back. */
static void start_experiments(struct valve *v)
{
    struct exp_msg m;
    struct event_msg ev;
    while (spsc_pop(v->exp_q, &m) == 0) {
        memset(&ev, 0, sizeof(ev));
        ev.type = EV_ACK;
        ev.seq = m.seq;
        ev.writer = m.writer;
        memcpy(ev.client_id, m.client_id, sizeof(ev.client_id));
        if (v->exp != NULL) {
            ev.code = -EBUSY;
            snprintf(ev.reason, sizeof(ev.reason),
                     "experiment: another run is in progress (abort it with stop)");
        } else {
            ev.code = exp_start(m.run, v->ctl, v->sample_seq, ev.reason, sizeof(ev.reason));
        }
        ev.experiment = true;
        push_event(v, &ev);
        if (ev.code == 0) {
            v->exp = m.run;
            memcpy(v->last_client, m.client_id, sizeof(v->last_client));
        } else {
            struct event_msg back = {.type = EV_EXP_DISCARD, .run = m.run};
            push_event(v, &back);
        }
    }
}

static void apply_commands(struct valve *v)
{
    struct cmd_msg m;
    struct event_msg ev;
    /* Every command popped here must get its ack event: take one only while the event queue has room for its
     * ack and for this tick's status event. The rest wait in cmd_q; when that fills, the DDS thread answers
     * -EBUSY itself, so no command ever goes without exactly one ack. */
    while (spsc_capacity(v->ev_q) - spsc_count(v->ev_q) >= 2 && spsc_pop(v->cmd_q, &m) == 0) {
        memset(&ev, 0, sizeof(ev));
        ev.type = EV_ACK;
        ev.seq = m.cmd.seq;
        ev.writer = m.writer;
        memcpy(ev.client_id, m.client_id, sizeof(ev.client_id));
        if (!m.set_drive) {
            ev.code = ctl_command(v->ctl, &m.cmd, ev.reason, sizeof(ev.reason));
            if (ev.code == 0)
                memcpy(v->last_client, m.client_id, sizeof(v->last_client));
        } else if (v->exp != NULL) {
            ev.code = -EBUSY;
            snprintf(ev.reason, sizeof(ev.reason),
                     "settings: an experiment is running (its config sets the drive); retry when it ends");
        } else {
            struct ctl_config cur;
            ctl_get_config(v->ctl, &cur);
            struct ctl_drive_settings d = m.drive;
            double *f[] = {&d.peak_v, &d.hold_v, &d.peak_ms, &d.reverse_peak_ms, &d.disk_rpm};
            const double keep[] = {cur.drive.peak_v, cur.drive.hold_v, cur.drive.peak_ms,
                                   cur.drive.reverse_peak_ms, cur.drive.disk_rpm};
            for (size_t k = 0; k < sizeof(f) / sizeof(f[0]); k++)
                if (isnan(*f[k]))
                    *f[k] = keep[k];
            if ((ev.code = ctl_set_drive(v->ctl, &d, ev.reason, sizeof(ev.reason))) == 0) {
                ev.drive_changed = true;
                ev.drive = d;
            }
        }
        push_event(v, &ev);
    }
}

static void fill_sample(struct valve *v, const struct ecav_sensors *s, const struct ctl_output *o,
                        int64_t t_ns, ecav_TelemetrySample *ts)
{
    ts->t_ns = (uint64_t)t_ns;
    ts->seq = v->sample_seq++;
    ts->position_mm = s->position_mm;
    ts->velocity_mm_s = o->velocity_mm_s;
    ts->setpoint_mm = o->setpoint_mm;
    ts->coil_open_a = s->coil_a[ECAV_COIL_OPEN];
    ts->coil_close_a = s->coil_a[ECAV_COIL_CLOSE];
    ts->coil_open_v =
        o->drive.coil[ECAV_COIL_OPEN].polarity * o->drive.coil[ECAV_COIL_OPEN].duty * o->drive.supply_v;
    ts->coil_close_v =
        o->drive.coil[ECAV_COIL_CLOSE].polarity * o->drive.coil[ECAV_COIL_CLOSE].duty * o->drive.supply_v;
    ts->p_supply_bar = s->p_supply_bar;
    ts->p_a_bar = s->p_a_bar;
    ts->p_b_bar = s->p_b_bar;
    ts->flow_lpm = s->flow_lpm;
    ts->disk_rpm = s->disk_rpm;
    ts->applied_seq = o->applied_seq;
    ts->state = (ecav_ValveState)o->state;
    ts->mode = (ecav_ControlMode)o->mode;
    ts->faults = o->faults;
}

/* One tick of one valve. dt_ns is the time since its previous tick. */
static void valve_tick(struct svc *s, struct valve *v, int64_t t_ns, int64_t dt_ns, uint32_t loop_faults,
                       const char *loop_reason)
{
    struct ecav_sensors sens;
    memset(&sens, 0, sizeof(sens));
    apply_commands(v);
    start_experiments(v);
    int rc = v->ops->read(v->be, &sens);
    if (rc < 0 && !(v->io_faults & ECAV_FAULT_BACKEND_IO)) {
        v->io_faults |= ECAV_FAULT_BACKEND_IO;
        snprintf(v->io_reason, sizeof(v->io_reason), "%s backend read failed (error %d)", v->ops->name, rc);
    }
    if (v->exp != NULL) {
        /* The experiment runner issues its commands before this tick's ctl_step. */
        struct exp_status es;
        exp_step(v->exp, v->ctl, &sens, v->have_last ? &v->last : NULL, dt_ns, &es);
        /* A backend without set_bench (hw: the operator sets pump, relief and needle valve by hand) only
         * runs configs whose bench is informative; PQ sweeps were refused when the config came in. */
        if (es.bench_changed && v->ops->set_bench != NULL && v->ops->set_bench(v->be, &es.bench) < 0)
            exp_abort(v->exp, "bench: the backend refused the supply flow / pressure / load setting");
        if (es.done) {
            struct event_msg done = {.type = EV_EXP_DONE, .run = v->exp};
            push_event(v, &done);
            v->exp = NULL;
        }
    }

    struct ctl_input in = {.sensors = sens,
                           .faults = loop_faults | v->io_faults,
                           .fault_reason = loop_faults ? loop_reason : v->io_reason};
    struct ctl_output out;
    ctl_step(v->ctl, &in, dt_ns, &out);

    if ((rc = v->ops->write(v->be, &out.drive)) < 0) {
        if (!(v->io_faults & ECAV_FAULT_BACKEND_IO))
            snprintf(v->io_reason, sizeof(v->io_reason), "%s backend write failed (error %d)", v->ops->name,
                     rc);
        v->io_faults |= ECAV_FAULT_BACKEND_IO;
        v->ops->safe(v->be);
    }
    if ((rc = v->ops->tick(v->be, dt_ns)) < 0) {
        if (!(v->io_faults & ECAV_FAULT_BACKEND_IO))
            snprintf(v->io_reason, sizeof(v->io_reason), "%s backend step failed (error %d%s)", v->ops->name,
                     rc, rc == -EIO && v->info.simulated ? ": the model's solver failed" : "");
        v->io_faults |= ECAV_FAULT_BACKEND_IO;
        v->ops->safe(v->be);
    }

    ecav_TelemetrySample ts;
    fill_sample(v, &sens, &out, t_ns, &ts);
    if (s->free_running) {
        /* Simulated time: wait for room rather than lose a sample (the clock does not run meanwhile). */
        while (spsc_push(v->tel_q, &ts) < 0 && !atomic_load(&s->loop_done)) {
            struct timespec d = {0, 100000};
            nanosleep(&d, NULL);
        }
    } else if (spsc_push(v->tel_q, &ts) < 0) {
        atomic_fetch_add_explicit(&v->tel_dropped, 1, memory_order_relaxed);
    }

    if (!v->have_last || out.state != v->last.state || out.mode != v->last.mode ||
        out.faults != v->last.faults || out.applied_seq != v->last.applied_seq) {
        struct event_msg ev;
        memset(&ev, 0, sizeof(ev));
        ev.type = EV_STATUS;
        ev.state = out.state;
        ev.mode = out.mode;
        ev.faults = out.faults;
        ev.seq = out.applied_seq;
        ev.setpoint_mm = out.setpoint_mm;
        memcpy(ev.client_id, v->last_client, sizeof(ev.client_id));
        snprintf(ev.reason, sizeof(ev.reason), "%s", out.fault_reason ? out.fault_reason : "");
        push_event(v, &ev);
    }
    v->last = out;
    v->have_last = true;
}

static void record_latency(struct svc *s, int64_t late_ns)
{
    if (late_ns < 0)
        late_ns = 0;
    int64_t us = late_ns / 1000;
    size_t bin = us >= LAT_BINS ? LAT_BINS - 1 : (size_t)us;
    atomic_fetch_add_explicit(&s->lat_bins[bin], 1, memory_order_relaxed);
    if ((uint64_t)late_ns > atomic_load_explicit(&s->lat_max_ns, memory_order_relaxed))
        atomic_store_explicit(&s->lat_max_ns, (uint64_t)late_ns, memory_order_relaxed);
}

/* Fault drill: the next configured injection, to every valve's backend (loop thread). */
static void apply_injection(struct svc *s)
{
    unsigned k = s->inject_done++;
    if (k >= s->cfg.ninject)
        return;
    char name[48];
    double value = 0.0;
    snprintf(name, sizeof(name), "%s", s->cfg.inject[k]);
    char *colon = strchr(name, ':');
    if (colon != NULL) {
        *colon = '\0';
        value = strtod(colon + 1, NULL);
    }
    for (size_t i = 0; i < s->nvalves; i++) {
        struct valve *v = &s->valves[i];
        int rc = v->ops->inject != NULL ? v->ops->inject(v->be, name, value) : -ENOTSUP;
        struct event_msg ev;
        memset(&ev, 0, sizeof(ev));
        ev.type = EV_LOG;
        snprintf(ev.reason, sizeof(ev.reason), "fault drill %u on %s: %s%s%s", k + 1, v->id, s->cfg.inject[k],
                 rc < 0 ? " refused by the backend: " : " injected", rc < 0 ? strerror(-rc) : "");
        push_event(v, &ev);
    }
}

static void *loop_main(void *arg)
{
    struct svc *s = arg;
    const int64_t period = s->period_ns;
    const int64_t fault_late_ns = (int64_t)(s->cfg.overrun_fault_ms * 1e6);
    int64_t deadline = now_ns() + period;
    /* Start-up (page faults, DDS discovery, the first solver steps) is not what Status should report. */
    const int64_t stats_from = deadline + (int64_t)s->cfg.stats_warmup_ms * 1000000;
    int64_t sim_t = 0;
    int64_t stop_at = -1; /* tick time after which the loop exits (shutdown_ms after the stop request) */
    int64_t prev_t = deadline - period;
    char late_reason[96] = "";

    for (;;) {
        int64_t t, dt;
        uint32_t loop_faults = 0;
        if (s->free_running) {
            sim_t += period;
            t = sim_t;
            dt = period;
        } else {
            struct timespec ts = to_ts(deadline);
            while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR)
                ;
            t = now_ns();
            int64_t late = t - deadline;
            if (t >= stats_from)
                record_latency(s, late);
            if (late >= period) {
                /* Missed deadlines: count them and resynchronise to the next one in the future. */
                int64_t missed = late / period;
                if (t >= stats_from)
                    atomic_fetch_add_explicit(&s->overruns, (uint64_t)missed, memory_order_relaxed);
                deadline += missed * period;
            }
            if (late > fault_late_ns) {
                loop_faults |= ECAV_FAULT_LOOP_OVERRUN;
                snprintf(late_reason, sizeof(late_reason),
                         "loop woke %.3f ms after its deadline (limit %.3f ms)", (double)late / 1e6,
                         (double)fault_late_ns / 1e6);
            }
            /* The real time since the previous tick: the controller's clock (valid_for_ms, peak durations)
             * and the simulation then follow wall time exactly, also around overruns. Never 0 (ctl_step needs
             * dt > 0), but never rounded up either: that would make the controller's clock run fast. */
            dt = t - prev_t;
            if (dt < 1000)
                dt = 1000;
            prev_t = t;
            deadline += period;
        }

        if (stop_at < 0 && atomic_load_explicit(&s->stop_req, memory_order_acquire)) {
            /* Shutdown: disarm every valve (coils off) and keep ticking for shutdown_ms. */
            for (size_t i = 0; i < s->nvalves; i++) {
                struct ctl_command c = {.kind = CTL_CMD_DISARM, .seq = 0};
                char reason[80];
                (void)ctl_command(s->valves[i].ctl, &c, reason, sizeof(reason));
            }
            stop_at = t + (int64_t)s->cfg.shutdown_ms * 1000000;
        }
        if (atomic_load_explicit(&s->inject_req, memory_order_relaxed) != s->inject_done)
            apply_injection(s);
        for (size_t i = 0; i < s->nvalves; i++)
            valve_tick(s, &s->valves[i], t, dt, loop_faults, late_reason);
        atomic_fetch_add_explicit(
            &s->loop_count, 1,
            memory_order_relaxed); /* Stop once shutdown_ms has passed and every valve has finished its
                                    * release (mode SAFE), so the last sample shows the coils off even after a
                                    * stall; at most 1 s more. */
        if (stop_at >= 0 && t >= stop_at) {
            bool all_safe = true;
            for (size_t i = 0; i < s->nvalves; i++)
                all_safe &= s->valves[i].last.mode == CTL_MODE_SAFE;
            if (all_safe || t >= stop_at + 1000000000)
                break;
        }
    }
    for (size_t i = 0; i < s->nvalves; i++)
        s->valves[i].ops->safe(s->valves[i].be);
    atomic_store_explicit(&s->loop_done, 1, memory_order_release);
    return NULL;
}

/* ---------------------------------------------------------------- DDS thread */

static struct valve *find_valve(struct svc *s, const char *id)
{
    for (size_t i = 0; i < s->nvalves; i++)
        if (strcmp(s->valves[i].id, id) == 0)
            return &s->valves[i];
    return NULL;
}

static struct client_seq *find_client(struct svc *s, const char *client_id, uint64_t writer)
{
    for (size_t i = 0; i < MAX_CLIENTS; i++)
        if (s->clients[i].writer == writer && s->clients[i].id[0] != '\0' &&
            strcmp(s->clients[i].id, client_id) == 0)
            return &s->clients[i];
    return NULL;
}

static void write_ack(struct svc *s, const char *valve_id, const char *client_id, uint64_t writer,
                      uint32_t seq, int32_t code, const char *reason)
{
    ecav_CommandAck ack;
    memset(&ack, 0, sizeof(ack));
    snprintf(ack.valve_id, sizeof(ack.valve_id), "%s", valve_id);
    snprintf(ack.client_id, sizeof(ack.client_id), "%s", client_id);
    ack.seq = seq;
    ack.code = code;
    snprintf(ack.reason, sizeof(ack.reason), "%s", reason);
    dds_return_t rc = s->ack_count == 0 ? dds_write(s->wr_ack, &ack) : DDS_RETCODE_TIMEOUT;
    if (rc == DDS_RETCODE_TIMEOUT) {
        if (s->ack_count < ACK_BACKLOG) {
            s->ack_backlog[(s->ack_head + s->ack_count++) % ACK_BACKLOG] = ack;
        } else if (s->acks_lost++ % 1000 == 0) {
            fprintf(stderr, "ecavd: ack backlog full (%d): ack for %s seq %u lost (%" PRIu64 " so far)\n",
                    ACK_BACKLOG, client_id, seq, s->acks_lost);
        }
    } else if (rc < 0) {
        fprintf(stderr, "ecavd: writing ack for %s seq %u: %s\n", client_id, seq, dds_strretcode(rc));
    }
    struct client_seq *cs = find_client(s, client_id, writer);
    if (cs != NULL && cs->last_seq == seq) {
        cs->acked = true;
        cs->ack_seq = seq;
        cs->ack_code = code;
        snprintf(cs->ack_reason, sizeof(cs->ack_reason), "%s", reason);
    }
}

/* Write the backlog, oldest first, until the writer blocks again. bounded_ns > 0: keep trying that long
 * (shutdown). */
static void flush_acks(struct svc *s, int64_t bounded_ns)
{
    int64_t until = now_ns() + bounded_ns;
    while (s->ack_count > 0) {
        dds_return_t rc = dds_write(s->wr_ack, &s->ack_backlog[s->ack_head]);
        if (rc == DDS_RETCODE_TIMEOUT) {
            if (now_ns() >= until)
                return;
            continue;
        }
        if (rc < 0)
            fprintf(stderr, "ecavd: writing ack for %s seq %u: %s\n", s->ack_backlog[s->ack_head].client_id,
                    s->ack_backlog[s->ack_head].seq, dds_strretcode(rc));
        s->ack_head = (s->ack_head + 1) % ACK_BACKLOG;
        s->ack_count--;
    }
}

/* What every client_id must be: 1..64 bytes, no control characters (it is printed in logs, acks and CSV
 * records), not the service's own prefix. 0, or -EINVAL / -EPERM with the reason written. */
static int check_client_id(const char *id, char *reason, size_t len)
{
    size_t n = strlen(id);
    if (n == 0) {
        snprintf(reason, len, "client_id: empty (1..64 characters identifying the sender)");
        return -EINVAL;
    }
    for (size_t i = 0; i < n; i++) {
        unsigned char c = (unsigned char)id[i];
        if (c < 0x20 || c == 0x7f) {
            snprintf(reason, len,
                     "client_id: control character 0x%02x at byte %zu (printable characters only)", c, i);
            return -EINVAL;
        }
    }
    if (strncmp(id, SERVICE_CLIENT_PREFIX, strlen(SERVICE_CLIENT_PREFIX)) == 0) {
        snprintf(reason, len, "client_id: the prefix '%s' is reserved for ecavd itself",
                 SERVICE_CLIENT_PREFIX);
        return -EPERM;
    }
    return 0;
}

/* Per (writer, client_id) seq must increase: a reordered or older command is refused, and a command is never
 * applied twice. Returns 0 (new: apply it), 1 (the last seq again: a resend, answered with the same ack or,
 * while the first copy is still being applied, not at all), or -EINVAL with the reason written. */
static int check_seq(struct svc *s, const char *valve_id, const char *client_id, uint64_t writer,
                     uint32_t seq, int64_t wall, char *reason, size_t len)
{
    struct client_seq *slot = find_client(s, client_id, writer);
    if (slot != NULL && seq == slot->last_seq) {
        slot->last_ns = wall;
        if (slot->acked && slot->ack_seq == seq)
            write_ack(s, valve_id, client_id, writer, seq, slot->ack_code, slot->ack_reason);
        return 1;
    }
    if (slot != NULL && seq < slot->last_seq) {
        snprintf(reason, len,
                 "seq: %u not above %u, the last seq of client_id '%.40s' (replayed or out of order)", seq,
                 slot->last_seq, client_id);
        return -EINVAL;
    }
    if (slot == NULL) {
        /* A new session: take a free slot, or evict the least recently heard one. */
        slot = &s->clients[0];
        for (size_t i = 0; i < MAX_CLIENTS && slot->id[0] != '\0'; i++)
            if (s->clients[i].id[0] == '\0' || s->clients[i].last_ns < slot->last_ns)
                slot = &s->clients[i];
        memset(slot, 0, sizeof(*slot));
        snprintf(slot->id, sizeof(slot->id), "%s", client_id);
        slot->writer = writer;
    }
    slot->last_seq = seq;
    slot->last_ns = wall;
    return 0;
}

static void take_commands(struct svc *s)
{
    char reason[161];
    int64_t wall = now_ns();
    ecav_Command samples[TAKE_BATCH];
    void *ptrs[TAKE_BATCH];
    dds_sample_info_t info[TAKE_BATCH];
    for (;;) {
        for (size_t i = 0; i < TAKE_BATCH; i++)
            ptrs[i] = &samples[i];
        dds_return_t n = dds_take(s->rd_cmd, ptrs, info, TAKE_BATCH, TAKE_BATCH);
        if (n <= 0)
            return;
        for (dds_return_t i = 0; i < n; i++) {
            if (!info[i].valid_data)
                continue;
            const ecav_Command *c = &samples[i];
            struct valve *v = find_valve(s, c->valve_id);
            if (v == NULL)
                continue; /* another service's valve */
            const uint64_t wr = info[i].publication_handle;
            int code = check_client_id(c->client_id, reason, sizeof(reason));
            if (code < 0) {
                write_ack(s, c->valve_id, c->client_id, wr, c->seq, code, reason);
                continue;
            }
            int sq = check_seq(s, c->valve_id, c->client_id, wr, c->seq, wall, reason, sizeof(reason));
            if (sq < 0)
                write_ack(s, c->valve_id, c->client_id, wr, c->seq, -EINVAL, reason);
            if (sq != 0)
                continue;
            struct cmd_msg m;
            memset(&m, 0, sizeof(m));
            m.cmd.kind = (enum ctl_cmd_kind)c->kind;
            m.cmd.position_mm = c->position_mm;
            m.cmd.valid_for_ms = c->valid_for_ms;
            m.cmd.seq = c->seq;
            m.writer = wr;
            snprintf(m.client_id, sizeof(m.client_id), "%s", c->client_id);
            if (spsc_push(v->cmd_q, &m) < 0)
                write_ack(s, c->valve_id, c->client_id, wr, c->seq, -EBUSY,
                          "command queue full: the control loop is not keeping up; retry");
        }
        if (n < TAKE_BATCH)
            return;
    }
}

/* Experiment configs: validated here (every field, against this valve's limits), created, handed to the
 * loop, which starts the run and acks it. A config refused here is acked here. */
static void take_experiments(struct svc *s)
{
    char reason[161];
    int64_t wall = now_ns();
    for (;;) {
        void *ptr = NULL;
        dds_sample_info_t info;
        dds_return_t n = dds_take(s->rd_exp, &ptr, &info, 1, 1);
        if (n <= 0)
            return;
        const ecav_ExperimentConfig *c = ptr;
        struct valve *v = info.valid_data ? find_valve(s, c->valve_id) : NULL;
        /* A config some ecavd republished from its state file (this one after a restart, or another one
         * serving a valve of the same id) is a record, never a request: no ecavd runs or answers it. */
        if (v == NULL || strncmp(c->client_id, SERVICE_CLIENT_PREFIX, strlen(SERVICE_CLIENT_PREFIX)) == 0) {
            dds_return_loan(s->rd_exp, &ptr, n);
            continue;
        }
        const uint64_t wr = info.publication_handle;
        struct exp_config ec;
        struct exp_runner *run = NULL;
        int code = 0;
        if ((code = check_client_id(c->client_id, reason, sizeof(reason))) < 0) {
        } else if ((code = check_seq(s, c->valve_id, c->client_id, wr, c->seq, wall, reason,
                                     sizeof(reason))) != 0) {
            if (code > 0) { /* a resend of a config already taken: answered (or being answered) already */
                dds_return_loan(s->rd_exp, &ptr, n);
                continue;
            }
        } else if ((code = exp_config_from_idl(c, &ec, reason, sizeof(reason))) < 0 ||
                   (code = exp_config_validate(&ec, &v->cc, reason, sizeof(reason))) < 0) {
        } else if (exp_config_needs_bench(&ec) && v->ops->set_bench == NULL) {
            code = -EOPNOTSUPP;
            snprintf(
                reason, sizeof(reason),
                "supply_flow_lpm/supply_pressure_bar: the %s backend cannot set the bench (set the pump and "
                "relief by hand and leave these fields at 0)",
                v->ops->name);
        } else if ((code = exp_create(&ec, &v->cc, v->info.valve_type, &run)) < 0) {
            snprintf(reason, sizeof(reason), "experiment: cannot create the run (%s)", strerror(-code));
        } else {
            struct exp_msg m = {.run = run, .seq = c->seq, .writer = wr};
            snprintf(m.client_id, sizeof(m.client_id), "%s", c->client_id);
            if (spsc_push(v->exp_q, &m) < 0) {
                exp_destroy(run);
                code = -EBUSY;
                snprintf(reason, sizeof(reason), "experiment: another config is waiting to start; retry");
            } else {
                /* exp_q holds at most 4: a slot is free unless the loop has not acked 4 earlier ones. */
                struct pending_exp *pe = &v->pending[0];
                for (size_t k = 0; k < sizeof(v->pending) / sizeof(v->pending[0]); k++)
                    if (!v->pending[k].used) {
                        pe = &v->pending[k];
                        break;
                    }
                *pe = (struct pending_exp){.used = true, .writer = wr, .seq = c->seq, .cfg = ec};
            }
        }
        if (code < 0)
            write_ack(s, c->valve_id, c->client_id, wr, c->seq, code, reason);
        dds_return_loan(s->rd_exp, &ptr, n);
    }
}

/* ecav/settings: the drive of one valve changed at run time. Checked here (client, seq, every field against
 * the valve's limits), applied by the loop (which refuses it while an experiment owns the drive) and acked
 * there; drain_events then publishes and saves it. A NaN field keeps the value in effect. */
static void take_settings(struct svc *s)
{
    char reason[161];
    int64_t wall = now_ns();
    for (;;) {
        ecav_Settings st;
        void *ptr = &st;
        dds_sample_info_t info;
        if (dds_take(s->rd_settings, &ptr, &info, 1, 1) <= 0)
            return;
        struct valve *v = info.valid_data ? find_valve(s, st.valve_id) : NULL;
        if (v == NULL)
            continue;
        const uint64_t wr = info.publication_handle;
        int code = check_client_id(st.client_id, reason, sizeof(reason));
        if (code == 0 &&
            (code = check_seq(s, st.valve_id, st.client_id, wr, st.seq, wall, reason, sizeof(reason))) > 0)
            continue; /* a resend: answered already (or about to be) */
        struct cmd_msg m;
        memset(&m, 0, sizeof(m));
        if (code == 0) {
            /* As sent (NaN: keep): the loop fills the NaN fields from the drive in effect when it applies the
             * change, so two changes in flight never undo each other, and validates the result. */
            m.drive = (struct ctl_drive_settings){st.drive.peak_v, st.drive.hold_v, st.drive.peak_ms,
                                                  st.drive.reverse_peak_ms, st.drive.disk_rpm};
            m.set_drive = true;
            m.cmd.seq = st.seq;
            m.writer = wr;
            snprintf(m.client_id, sizeof(m.client_id), "%s", st.client_id);
            if (spsc_push(v->cmd_q, &m) < 0) {
                code = -EBUSY;
                snprintf(reason, sizeof(reason),
                         "command queue full: the control loop is not keeping up; retry");
            }
        }
        if (code < 0)
            write_ack(s, st.valve_id, st.client_id, wr, st.seq, code, reason);
    }
}

/* ---------------------------------------------------------------- state file (DDS thread) */

static void save_state(struct svc *s)
{
    char err[400];
    if (s->cfg.state_file[0] != '\0' && state_save(s->cfg.state_file, &s->state, err, sizeof(err)) < 0)
        fprintf(stderr, "ecavd: state file not saved: %s\n", err);
}

/* The saved experiment configs, published again (transient-local: late joiners see what each valve last
 * accepted) with the reserved client_id prefix, so that nothing runs them. */
static void republish_experiments(struct svc *s)
{
    for (size_t i = 0; i < s->nvalves; i++) {
        struct state_valve *sv = state_valve_find(&s->state, s->valves[i].id, false);
        if (sv == NULL || !sv->have_experiment)
            continue;
        ecav_ExperimentConfig msg;
        if (exp_config_to_idl(&sv->experiment, &msg) < 0) {
            fprintf(stderr, "ecavd: valve %s: saved experiment config not republished: out of memory\n",
                    sv->id);
            continue;
        }
        snprintf(msg.client_id, sizeof(msg.client_id), "%sstate:%.50s", SERVICE_CLIENT_PREFIX,
                 sv->experiment.client_id);
        dds_return_t rc = dds_write(s->wr_expcfg, &msg);
        if (rc < 0)
            fprintf(stderr, "ecavd: valve %s: republishing experiment config %s: %s\n", sv->id, msg.run_id,
                    dds_strretcode(rc));
        ecav_ExperimentConfig_free(&msg, DDS_FREE_CONTENTS);
    }
}

static void publish_result(struct svc *s, struct valve *v, struct exp_runner *run)
{
    const struct exp_result *r = exp_get_result(run);
    ecav_ExperimentResult msg;
    if (r == NULL || exp_result_to_idl(r, &msg) < 0) {
        fprintf(stderr, "ecavd: valve %s: experiment result could not be built (out of memory)\n", v->id);
        exp_destroy(run);
        return;
    }
    dds_return_t rc = dds_write(s->wr_result, &msg);
    if (rc < 0)
        fprintf(stderr, "ecavd: valve %s: writing experiment result %s: %s\n", v->id, msg.run_id,
                dds_strretcode(rc));
    ecav_ExperimentResult_free(&msg, DDS_FREE_CONTENTS);
    exp_destroy(run);
}

static void publish_batch(struct svc *s, struct valve *v)
{
    if (v->nbatch == 0)
        return;
    ecav_Telemetry msg;
    memset(&msg, 0, sizeof(msg));
    memcpy(msg.valve_id, v->id, sizeof(msg.valve_id));
    msg.batch_seq = v->batch_seq++;
    msg.clock = v->info.sim_time ? ecav_CLOCK_SIMULATED_NS : ecav_CLOCK_MONOTONIC_NS;
    msg.dropped_total = atomic_load_explicit(&v->tel_dropped, memory_order_relaxed);
    msg.samples._maximum = v->nbatch;
    msg.samples._length = v->nbatch;
    msg.samples._buffer = v->batch;
    msg.samples._release = false;
    dds_return_t rc = dds_write(s->wr_tel, &msg);
    if (rc < 0) {
        /* Counted as dropped, never hidden. */
        atomic_fetch_add_explicit(&v->tel_dropped, v->nbatch, memory_order_relaxed);
    } else {
        v->tel_published += v->nbatch;
    }
    v->nbatch = 0;
}

static void drain_telemetry(struct svc *s, struct valve *v, int64_t wall)
{
    const uint32_t batch = s->cfg.telemetry_batch;
    ecav_TelemetrySample ts;
    while (spsc_pop(v->tel_q, &ts) == 0) {
        if (v->nbatch == 0)
            v->batch_first_wall_ns = wall;
        v->batch[v->nbatch++] = ts;
        v->status.position_mm = ts.position_mm;
        if (v->nbatch >= batch)
            publish_batch(s, v);
    }
    if (v->nbatch > 0 && wall - v->batch_first_wall_ns >= FLUSH_AGE_NS)
        publish_batch(s, v);
}

static double percentile_us(const uint64_t *bins, uint64_t total, double q)
{
    if (total == 0)
        return 0.0;
    uint64_t target = (uint64_t)ceil(q * (double)total), acc = 0;
    for (size_t i = 0; i < LAT_BINS; i++) {
        acc += bins[i];
        if (acc >= target)
            return (double)i + 0.5;
    }
    return (double)LAT_BINS;
}

static void publish_status(struct svc *s, struct valve *v, int64_t wall)
{
    uint64_t *bins = s->lat_snapshot;
    uint64_t total = 0;
    for (size_t i = 0; i < LAT_BINS; i++) {
        bins[i] = atomic_load_explicit(&s->lat_bins[i], memory_order_relaxed);
        total += bins[i];
    }
    ecav_Status *st = &v->status;
    st->status_seq++;
    st->t_ns = (uint64_t)wall;
    st->loop_rate_hz = s->cfg.rate_hz;
    st->wake_latency_p50_us = percentile_us(bins, total, 0.50);
    st->wake_latency_p99_us = percentile_us(bins, total, 0.99);
    st->wake_latency_p999_us = percentile_us(bins, total, 0.999);
    st->wake_latency_max_us = (double)atomic_load_explicit(&s->lat_max_ns, memory_order_relaxed) / 1000.0;
    st->loop_count = atomic_load_explicit(&s->loop_count, memory_order_relaxed);
    st->overruns = atomic_load_explicit(&s->overruns, memory_order_relaxed);
    st->telemetry_published = v->tel_published;
    st->telemetry_dropped = atomic_load_explicit(&v->tel_dropped, memory_order_relaxed);
    dds_return_t rc = dds_write(s->wr_status, st);
    if (rc < 0)
        fprintf(stderr, "ecavd: writing status of %s: %s\n", v->id, dds_strretcode(rc));
    v->status_dirty = false;
    v->status_next_ns = wall + (int64_t)s->cfg.status_heartbeat_ms * 1000000;
}

static void set_status_drive(struct valve *v, const struct ctl_drive_settings *d, const char *client_id)
{
    ecav_Status *st = &v->status;
    st->drive.peak_v = d->peak_v;
    st->drive.hold_v = d->hold_v;
    st->drive.peak_ms = d->peak_ms;
    st->drive.reverse_peak_ms = d->reverse_peak_ms;
    st->drive.disk_rpm = d->disk_rpm;
    snprintf(st->drive_client_id, sizeof(st->drive_client_id), "%s", client_id);
    v->status_dirty = true;
}

static void drain_events(struct svc *s, struct valve *v)
{
    struct event_msg ev;
    while (spsc_pop(v->ev_q, &ev) == 0) {
        if (ev.type == EV_ACK) {
            write_ack(s, v->id, ev.client_id, ev.writer, ev.seq, ev.code, ev.reason);
            struct state_valve *sv = NULL;
            struct pending_exp *pe = NULL;
            for (size_t k = 0; ev.experiment && k < sizeof(v->pending) / sizeof(v->pending[0]); k++)
                if (v->pending[k].used && v->pending[k].writer == ev.writer && v->pending[k].seq == ev.seq)
                    pe = &v->pending[k];
            if (pe != NULL)
                pe->used = false;
            if (ev.code == 0 && (ev.drive_changed || pe != NULL) &&
                (sv = state_valve_find(&s->state, v->id, true)) != NULL) {
                if (ev.drive_changed) {
                    v->cc.drive = ev.drive;
                    sv->have_drive = true;
                    sv->drive = ev.drive;
                    snprintf(sv->drive_client_id, sizeof(sv->drive_client_id), "%s", ev.client_id);
                    set_status_drive(v, &ev.drive, ev.client_id);
                } else {
                    sv->have_experiment = true;
                    sv->experiment = pe->cfg;
                }
                save_state(s);
            }
            continue;
        }
        if (ev.type == EV_EXP_DONE) {
            publish_result(s, v, ev.run);
            continue;
        }
        if (ev.type == EV_EXP_DISCARD) {
            exp_destroy(ev.run);
            continue;
        }
        if (ev.type == EV_LOG) { /* the loop never logs; the DDS thread does it for it */
            fprintf(stderr, "ecavd: %s\n", ev.reason);
            continue;
        }
        ecav_Status *st = &v->status;
        st->state = (ecav_ValveState)ev.state;
        st->mode = (ecav_ControlMode)ev.mode;
        st->faults = ev.faults;
        st->last_seq = ev.seq;
        st->setpoint_mm = ev.setpoint_mm;
        snprintf(st->last_client_id, sizeof(st->last_client_id), "%s", ev.client_id);
        snprintf(st->fault_reason, sizeof(st->fault_reason), "%s", ev.reason);
        v->status_dirty = true;
    }
}

static void dds_service_round(struct svc *s)
{
    int64_t wall = now_ns();
    for (size_t i = 0; i < s->nvalves; i++) {
        struct valve *v = &s->valves[i];
        /* Status first: it reflects events that precede the samples drained below. */
        drain_events(s, v);
        drain_telemetry(s, v, wall);
        if (v->status_dirty || wall >= v->status_next_ns)
            publish_status(s, v, wall);
    }
}

/* systemd watchdog: ping only while the control loop is making progress, so a stalled loop (not just a
 * stalled DDS thread) gets the service restarted. No-op outside systemd. */
static void watchdog_round(struct svc *s)
{
    if (s->watchdog_period_ns <= 0)
        return;
    int64_t wall = now_ns();
    if (wall < s->watchdog_next_ns)
        return;
    uint64_t n = atomic_load_explicit(&s->loop_count, memory_order_relaxed);
    if (n != s->watchdog_loop_count)
        sd_notify(0, "WATCHDOG=1");
    s->watchdog_loop_count = n;
    s->watchdog_next_ns = wall + s->watchdog_period_ns;
}

static void *dds_main(void *arg)
{
    struct svc *s = arg;
    uint64_t wd_usec = 0;
    if (sd_watchdog_enabled(0, &wd_usec) > 0)
        s->watchdog_period_ns = (int64_t)wd_usec * 1000 / 2;
    for (size_t i = 0; i < s->nvalves; i++)
        publish_status(s, &s->valves[i], now_ns());
    republish_experiments(s);
    sd_notify(0, "READY=1");
    while (!atomic_load_explicit(&s->loop_done, memory_order_acquire)) {
        (void)dds_waitset_wait(s->waitset, NULL, 0, DDS_POLL_NS);
        flush_acks(s, 0);
        take_commands(s);
        take_experiments(s);
        take_settings(s);
        dds_service_round(s);
        watchdog_round(s);
    }
    sd_notify(0, "STOPPING=1");
    /* The loop has stopped: publish what is left, the final status, and let readers acknowledge it. */
    dds_service_round(s);
    for (size_t i = 0; i < s->nvalves; i++) {
        publish_batch(s, &s->valves[i]);
        publish_status(s, &s->valves[i], now_ns());
    }
    dds_wait_for_acks(s->wr_tel, DDS_SECS(1));
    dds_wait_for_acks(s->wr_status, DDS_SECS(1));
    flush_acks(s, DDS_SECS(1));
    dds_wait_for_acks(s->wr_ack, DDS_SECS(1));
    return NULL;
}

/* ---------------------------------------------------------------- lifecycle */

static void init_status(struct valve *v, const struct ctl_config *cc)
{
    ecav_Status *st = &v->status;
    memcpy(st->valve_id, v->id, sizeof(st->valve_id));
    st->state = ecav_VALVE_DISARMED;
    st->mode = ecav_MODE_SAFE;
    st->simulated = v->info.simulated != 0;
    snprintf(st->valve_type, sizeof(st->valve_type), "%s", ecav_valve_type_name(v->info.valve_type));
    snprintf(st->backend, sizeof(st->backend), "%s", v->ops->name);
    st->setpoint_mm = NAN;
    st->position_mm = NAN;
    st->stroke_min_mm = cc->limits.stroke_min_mm;
    st->stroke_max_mm = cc->limits.stroke_max_mm;
}

static int create_valve(struct svc *s, size_t index, char *err, size_t errlen)
{
    const struct ecav_config *cfg = &s->cfg;
    struct valve *v = &s->valves[index];
    char backend[16];
    size_t nkv = 0;
    struct ecav_kv *kv = calloc(2 * ECAV_CONFIG_MAX_KV, sizeof(*kv));
    if (kv == NULL) {
        snprintf(err, errlen, "out of memory");
        return -ENOMEM;
    }
    struct ecav_kv *bkv = kv + ECAV_CONFIG_MAX_KV;
    int rc = ecav_config_valve(cfg, index, v->id, sizeof(v->id), backend, sizeof(backend), kv,
                               ECAV_CONFIG_MAX_KV, &nkv);
    if (rc < 0) {
        snprintf(err, errlen, "valve %zu: too many config lines", index);
        goto out;
    }
    v->ops = ecav_backend_find(backend);
    if (v->ops == NULL) {
        snprintf(err, errlen, "valve %s: backend '%s' is not built in (allowed: sim, hw)", v->id, backend);
        rc = -EINVAL;
        goto out;
    }
    size_t nbkv = ecav_config_backend_kv(kv, nkv, backend, bkv, ECAV_CONFIG_MAX_KV);
    struct ecav_backend_params bp = {
        .valve_id = v->id,
        .config_path = cfg->path[0] ? cfg->path : "<defaults>",
        .kv = bkv,
        .nkv = nbkv,
        .period_ns = s->period_ns,
    };
    rc = v->ops->create(&bp, &v->be, err, errlen);
    if (rc < 0)
        goto out;
    v->ops->info(v->be, &v->info);

    /* Controller defaults for the valve type, narrowed to the stroke the backend reports (the valve as
     * built), then the config file's [drive]/[limits]/[gains] on top. */
    struct ctl_config cc;
    ctl_config_default(v->info.valve_type, &cc);
    if (v->info.stroke_max_mm > v->info.stroke_min_mm) {
        double margin = fmax(0.5, 0.125 * (v->info.stroke_max_mm - v->info.stroke_min_mm));
        cc.limits.stroke_min_mm = v->info.stroke_min_mm;
        cc.limits.stroke_max_mm = v->info.stroke_max_mm;
        cc.limits.position_sensor_min_mm = v->info.stroke_min_mm - margin;
        cc.limits.position_sensor_max_mm = v->info.stroke_max_mm + margin;
    }
    rc = ecav_config_apply_ctl(cfg, kv, nkv, &cc, err, errlen);
    if (rc < 0)
        goto out;
    /* A drive an operator set at run time (ecav/settings) outlives a restart, if the limits still allow it.
     */
    const char *drive_by = "";
    struct state_valve *sv = state_valve_find(&s->state, v->id, false);
    if (sv != NULL && sv->have_drive) {
        char why[160];
        if (ctl_drive_validate(&sv->drive, &cc.limits, why, sizeof(why)) == 0) {
            cc.drive = sv->drive;
            drive_by = sv->drive_client_id;
            fprintf(stderr,
                    "ecavd: valve %s: drive from %s (set by %s): %.1f V / %.1f V, peak %.2f ms, reverse %.2f "
                    "ms, %.0f rpm\n",
                    v->id, cfg->state_file, sv->drive_client_id, cc.drive.peak_v, cc.drive.hold_v,
                    cc.drive.peak_ms, cc.drive.reverse_peak_ms, cc.drive.disk_rpm);
        } else {
            fprintf(stderr, "ecavd: valve %s: saved drive in %s ignored (%s): using the config file's\n",
                    v->id, cfg->state_file, why);
            sv->have_drive = false;
        }
    }
    if (sv != NULL && sv->have_experiment) {
        char why[160];
        if (exp_config_validate(&sv->experiment, &cc, why, sizeof(why)) < 0) {
            fprintf(stderr, "ecavd: valve %s: saved experiment config in %s not republished (%s)\n", v->id,
                    cfg->state_file, why);
            sv->have_experiment = false;
        }
    }
    rc = ctl_create(&cc, &v->ctl);
    if (rc < 0) {
        snprintf(err, errlen, "valve %s: controller: %s", v->id, strerror(-rc));
        goto out;
    }
    if ((rc = spsc_create(sizeof(struct cmd_msg), CMD_QUEUE, &v->cmd_q)) < 0 ||
        (rc = spsc_create(sizeof(struct event_msg), EVENT_QUEUE, &v->ev_q)) < 0 ||
        (rc = spsc_create(sizeof(ecav_TelemetrySample), cfg->telemetry_queue, &v->tel_q)) < 0 ||
        (rc = spsc_create(sizeof(struct exp_msg), 4, &v->exp_q)) < 0) {
        snprintf(err, errlen, "queues: %s", strerror(-rc));
        goto out;
    }
    v->cc = cc;
    init_status(v, &cc);
    set_status_drive(v, &cc.drive, drive_by);
out:
    free(kv);
    return rc;
}

static int create_dds(struct svc *s, char *err, size_t errlen)
{
    dds_domainid_t dom = s->cfg.domain < 0 ? DDS_DOMAIN_DEFAULT : (dds_domainid_t)s->cfg.domain;
    /* Cyclone creates its own threads (receive, timed events, delivery queues) with the participant, and
     * they inherit the creating thread's policy: with dds_priority they get the DDS thread's SCHED_FIFO
     * priority too, so a command is received as promptly as it is handled. Without the privilege the
     * policy stays; svc_start then reports the missing privilege for the DDS thread itself. */
    int old_policy = SCHED_OTHER;
    struct sched_param old_sp = {0};
    bool raised = false;
    if (s->cfg.dds_priority > 0 && pthread_getschedparam(pthread_self(), &old_policy, &old_sp) == 0) {
        struct sched_param sp = {.sched_priority = s->cfg.dds_priority};
        raised = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    }
    s->participant = dds_create_participant(dom, NULL, NULL);
    if (raised)
        (void)pthread_setschedparam(pthread_self(), old_policy, &old_sp);
    if (s->participant < 0) {
        snprintf(err, errlen, "DDS participant on domain %d: %s (check CYCLONEDDS_URI)", (int)s->cfg.domain,
                 dds_strretcode(s->participant));
        return -EIO;
    }
    for (int i = 0; i < ECAV_T_COUNT; i++) {
        s->t[i] = ecav_topic_create(s->participant, (enum ecav_topic_id)i);
        if (s->t[i] < 0) {
            snprintf(err, errlen, "DDS topic %s: %s", ecav_topic_name((enum ecav_topic_id)i),
                     dds_strretcode(s->t[i]));
            return -EIO;
        }
    }
    dds_qos_t *q;
    q = ecav_qos(ECAV_T_COMMAND);
    s->rd_cmd = dds_create_reader(s->participant, s->t[ECAV_T_COMMAND], q, NULL);
    dds_delete_qos(q);
    q = ecav_qos(ECAV_T_COMMAND_ACK);
    /* Never block the DDS thread on a slow ack reader: a write that would wait goes to the backlog. */
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(1));
    s->wr_ack = dds_create_writer(s->participant, s->t[ECAV_T_COMMAND_ACK], q, NULL);
    dds_delete_qos(q);
    q = ecav_qos(ECAV_T_STATUS);
    s->wr_status = dds_create_writer(s->participant, s->t[ECAV_T_STATUS], q, NULL);
    dds_delete_qos(q);
    q = ecav_qos(ECAV_T_TELEMETRY);
    s->wr_tel = dds_create_writer(s->participant, s->t[ECAV_T_TELEMETRY], q, NULL);
    dds_delete_qos(q);
    q = ecav_qos_service_config_reader();
    s->rd_exp = dds_create_reader(s->participant, s->t[ECAV_T_EXPERIMENT_CONFIG], q, NULL);
    dds_delete_qos(q);
    q = ecav_qos(ECAV_T_EXPERIMENT_RESULT);
    s->wr_result = dds_create_writer(s->participant, s->t[ECAV_T_EXPERIMENT_RESULT], q, NULL);
    dds_delete_qos(q);
    q = ecav_qos(ECAV_T_SETTINGS);
    s->rd_settings = dds_create_reader(s->participant, s->t[ECAV_T_SETTINGS], q, NULL);
    dds_delete_qos(q);
    s->wr_expcfg = 0;
    if (s->cfg.state_file[0] != '\0') {
        q = ecav_qos(ECAV_T_EXPERIMENT_CONFIG);
        s->wr_expcfg = dds_create_writer(s->participant, s->t[ECAV_T_EXPERIMENT_CONFIG], q, NULL);
        dds_delete_qos(q);
    }
    if (s->rd_cmd < 0 || s->wr_ack < 0 || s->wr_status < 0 || s->wr_tel < 0 || s->rd_exp < 0 ||
        s->wr_result < 0 || s->rd_settings < 0 || s->wr_expcfg < 0) {
        snprintf(err, errlen, "DDS readers/writers: %s",
                 dds_strretcode(s->rd_cmd < 0   ? s->rd_cmd
                                : s->wr_ack < 0 ? s->wr_ack
                                                : s->wr_status));
        return -EIO;
    }
    s->waitset = dds_create_waitset(s->participant);
    s->rc_cmd = dds_create_readcondition(s->rd_cmd, DDS_ANY_STATE);
    s->rc_exp = dds_create_readcondition(s->rd_exp, DDS_ANY_STATE);
    s->rc_settings = dds_create_readcondition(s->rd_settings, DDS_ANY_STATE);
    if (s->waitset < 0 || s->rc_cmd < 0 || s->rc_exp < 0 || s->rc_settings < 0 ||
        dds_waitset_attach(s->waitset, s->rc_cmd, 0) < 0 ||
        dds_waitset_attach(s->waitset, s->rc_exp, 1) < 0 ||
        dds_waitset_attach(s->waitset, s->rc_settings, 2) < 0) {
        snprintf(err, errlen, "DDS waitset: cannot create");
        return -EIO;
    }
    return 0;
}

int svc_create(const struct ecav_config *cfg, struct svc **ret, char *err, size_t errlen)
{
    struct svc *s = calloc(1, sizeof(*s));
    if (s == NULL) {
        snprintf(err, errlen, "out of memory");
        return -ENOMEM;
    }
    s->cfg = *cfg;
    s->dma_fd = -1;
    s->ack_backlog = calloc(ACK_BACKLOG, sizeof(*s->ack_backlog));
    if (s->ack_backlog == NULL) {
        free(s);
        snprintf(err, errlen, "out of memory");
        return -ENOMEM;
    }
    s->period_ns = (int64_t)llround(1e9 / cfg->rate_hz);
    s->nvalves = ecav_config_nvalves(cfg);
    int rc = 0;
    if (cfg->state_file[0] != '\0') {
        /* A state file that cannot be read is reported and replaced at the next change, never fatal: the
         * valve starts DISARMED with the config file's drive either way. */
        char why[400];
        int lrc = state_load(cfg->state_file, &s->state, why, sizeof(why));
        if (lrc < 0 && lrc != -ENOENT)
            fprintf(stderr, "ecavd: state file ignored: %s\n", why);
        /* Entries of valves this config does not serve are kept and saved back unchanged. */
    }
    for (size_t i = 0; i < s->nvalves; i++) {
        rc = create_valve(s, i, err, errlen);
        if (rc < 0) {
            s->nvalves = i + 1; /* destroy what was built, this one included */
            goto err_destroy;
        }
        /* All valves of one loop run on the same clock: free-running only if every backend is. */
        if (i == 0)
            s->free_running = s->valves[i].info.sim_time != 0;
        else if (s->free_running != (s->valves[i].info.sim_time != 0)) {
            snprintf(err, errlen, "valve %s: cannot mix free-running simulated valves with real-time ones",
                     s->valves[i].id);
            rc = -EINVAL;
            s->nvalves = i + 1;
            goto err_destroy;
        }
    }
    rc = create_dds(s, err, errlen);
    if (rc < 0)
        goto err_destroy;
    *ret = s;
    return 0;

err_destroy:
    svc_destroy(s);
    return rc;
}

int svc_start(struct svc *s, char *err, size_t errlen)
{
    int rc;
    if (s->cfg.mlockall && mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
        rc = -errno;
        snprintf(err, errlen, "[loop] mlockall: %s (needs root or CAP_IPC_LOCK / LimitMEMLOCK)",
                 strerror(-rc));
        return rc;
    }
    if (s->cfg.cpu_dma_latency_us >= 0) {
        /* Keep the CPUs out of deep idle states while the loop runs (as cyclictest does): the wake-up
         * latency of an idle core is otherwise the exit latency of its idle state. */
        s->dma_fd = open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
        int32_t v = s->cfg.cpu_dma_latency_us;
        if (s->dma_fd < 0 || write(s->dma_fd, &v, sizeof(v)) != (ssize_t)sizeof(v)) {
            rc = -errno;
            snprintf(err, errlen, "[loop] cpu_dma_latency_us: cannot hold /dev/cpu_dma_latency: %s",
                     strerror(-rc));
            if (s->dma_fd >= 0)
                close(s->dma_fd);
            s->dma_fd = -1;
            return rc;
        }
    }
    pthread_attr_t attr;
    pthread_attr_init(&attr);
    /* Small stacks: with mlockall every thread's stack is locked whole (8 MB by default). */
    pthread_attr_setstacksize(&attr, THREAD_STACK);
    /* A free-running simulation never sleeps: at SCHED_FIFO it would starve everything else on its core,
     * and its time is simulated anyway, so it runs SCHED_OTHER whatever [loop] sched_fifo says. */
    if (s->cfg.sched_fifo && !s->free_running) {
        struct sched_param sp = {.sched_priority = s->cfg.priority};
        pthread_attr_setinheritsched(&attr, PTHREAD_EXPLICIT_SCHED);
        pthread_attr_setschedpolicy(&attr, SCHED_FIFO);
        pthread_attr_setschedparam(&attr, &sp);
    }
    if (s->cfg.cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(s->cfg.cpu, &set);
        pthread_attr_setaffinity_np(&attr, sizeof(set), &set);
    }
    rc = pthread_create(&s->loop_thread, &attr, loop_main, s);
    pthread_attr_destroy(&attr);
    if (rc != 0) {
        snprintf(err, errlen, "[loop] cannot start the control-loop thread%s: %s",
                 s->cfg.sched_fifo ? " with SCHED_FIFO (needs root or CAP_SYS_NICE / LimitRTPRIO)" : "",
                 strerror(rc));
        return -rc;
    }
    s->loop_started = true;
    pthread_setname_np(s->loop_thread, "ecavd-loop");
    pthread_attr_init(&attr);
    pthread_attr_setstacksize(&attr, THREAD_STACK);
    if (s->cfg.dds_priority > 0) {
        struct sched_param sp = {.sched_priority = s->cfg.dds_priority};
        pthread_attr_setinheritsched(&attr, PTHREAD_EXPLICIT_SCHED);
        pthread_attr_setschedpolicy(&attr, SCHED_FIFO);
        pthread_attr_setschedparam(&attr, &sp);
    }
    rc = pthread_create(&s->dds_thread, &attr, dds_main, s);
    pthread_attr_destroy(&attr);
    if (rc != 0) {
        snprintf(err, errlen, "cannot start the DDS thread%s: %s",
                 s->cfg.dds_priority > 0 ? " with SCHED_FIFO (needs root or CAP_SYS_NICE / LimitRTPRIO)" : "",
                 strerror(rc));
        svc_stop(s);
        pthread_join(s->loop_thread, NULL);
        s->loop_started = false;
        return -rc;
    }
    s->dds_started = true;
    pthread_setname_np(s->dds_thread, "ecavd-dds");
    return 0;
}

void svc_inject_next(struct svc *s)
{
    atomic_fetch_add_explicit(&s->inject_req, 1, memory_order_relaxed);
}

void svc_stop(struct svc *s)
{
    atomic_store_explicit(&s->stop_req, 1, memory_order_release);
}

int svc_join(struct svc *s)
{
    if (s->loop_started) {
        pthread_join(s->loop_thread, NULL);
        s->loop_started = false;
    }
    if (s->dds_started) {
        pthread_join(s->dds_thread, NULL);
        s->dds_started = false;
    }
    return 0;
}

void svc_destroy(struct svc *s)
{
    if (s == NULL)
        return;
    if (s->loop_started || s->dds_started) {
        svc_stop(s);
        svc_join(s);
    }
    for (size_t i = 0; i < s->nvalves; i++) {
        struct valve *v = &s->valves[i];
        if (v->ops != NULL && v->be != NULL)
            v->ops->destroy(v->be); /* drives safe first */
        exp_destroy(v->exp);
        if (v->exp_q != NULL) {
            struct exp_msg m;
            while (spsc_pop(v->exp_q, &m) == 0)
                exp_destroy(m.run);
        }
        if (v->ev_q != NULL) { /* runners handed back but not yet published when the DDS thread stopped */
            struct event_msg ev;
            while (spsc_pop(v->ev_q, &ev) == 0)
                if (ev.type == EV_EXP_DONE || ev.type == EV_EXP_DISCARD)
                    exp_destroy(ev.run);
        }
        ctl_destroy(v->ctl);
        spsc_destroy(v->exp_q);
        spsc_destroy(v->cmd_q);
        spsc_destroy(v->ev_q);
        spsc_destroy(v->tel_q);
    }
    if (s->participant > 0)
        dds_delete(s->participant);
    if (s->dma_fd >= 0)
        close(s->dma_fd);
    free(s->ack_backlog);
    free(s);
}
