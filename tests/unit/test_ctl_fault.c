/* Controller supervision: every fault drives both coils off in the step that sees it, latches, keeps the
 * first reason, and RESET returns to DISARMED. */
#include <errno.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "ecav/controller.h"

#define DT 200000

static unsigned noise_n;

static void nominal(struct ctl_input *in, double x)
{
    memset(in, 0, sizeof(*in));
    /* A real laser reading is never bit-identical from sample to sample. */
    in->sensors.position_mm = x + ((noise_n++ & 1) ? 1e-4 : -1e-4);
    in->sensors.coil_a[0] = 2.5;
    in->sensors.coil_a[1] = -0.1;
    in->sensors.p_supply_bar = 34.5;
}

static struct ctl *make_cfg(const struct ctl_config *cfg)
{
    struct ctl *c = NULL;

    assert_int_equal(ctl_create(cfg, &c), 0);
    return c;
}

static int cmd(struct ctl *c, enum ctl_cmd_kind kind, double pos, uint32_t seq)
{
    struct ctl_command k = {.kind = kind, .position_mm = pos, .seq = seq};
    char r[160];

    return ctl_command(c, &k, r, sizeof(r));
}

static void assert_coils_off(const struct ctl_output *o)
{
    for (int i = 0; i < ECAV_NCOILS; i++) {
        assert_int_equal(o->drive.coil[i].polarity, 0);
        assert_true(o->drive.coil[i].duty == 0.0);
    }
}

struct fault_case {
    const char *name;
    void (*inject)(struct ctl_input *in);
    uint32_t bits;
    const char *reason; /* exact first-fault reason */
};

static void inj_peak_open(struct ctl_input *in)
{
    in->sensors.coil_a[0] = 15.5;
}
static void inj_peak_close_neg(struct ctl_input *in)
{
    in->sensors.coil_a[1] = -16.0;
}
static void inj_pos_high(struct ctl_input *in)
{
    in->sensors.position_mm = 9.3;
}
static void inj_pos_low(struct ctl_input *in)
{
    in->sensors.position_mm = -0.6;
}
static void inj_pos_nan(struct ctl_input *in)
{
    in->sensors.position_mm = NAN;
}
static void inj_pos_inf(struct ctl_input *in)
{
    in->sensors.position_mm = -INFINITY;
}
static void inj_pressure(struct ctl_input *in)
{
    in->sensors.p_supply_bar = 100.5;
}
static void inj_pressure_nan(struct ctl_input *in)
{
    in->sensors.p_supply_bar = NAN;
}
static void inj_current_nan(struct ctl_input *in)
{
    in->sensors.coil_a[1] = NAN;
}
static void inj_backend_io(struct ctl_input *in)
{
    in->faults = ECAV_FAULT_BACKEND_IO;
}
static void inj_overrun(struct ctl_input *in)
{
    in->faults = ECAV_FAULT_LOOP_OVERRUN;
}
static void inj_sensor(struct ctl_input *in)
{
    in->sensors.faults = ECAV_FAULT_SENSOR;
}
static void inj_coil(struct ctl_input *in)
{
    in->sensors.faults = ECAV_FAULT_COIL | ECAV_FAULT_POSITION_SENSOR;
}

static const struct fault_case cases[] = {
    {"peak open", inj_peak_open, ECAV_FAULT_OVERCURRENT_PEAK,
     "overcurrent_peak: coil open 15.5 A outside [-15, 15] A"},
    {"peak close", inj_peak_close_neg, ECAV_FAULT_OVERCURRENT_PEAK,
     "overcurrent_peak: coil close -16 A outside [-15, 15] A"},
    {"pos high", inj_pos_high, ECAV_FAULT_POSITION_SENSOR,
     "position_sensor: reading 9.3 mm outside [-0.5, 6] mm"},
    {"pos low", inj_pos_low, ECAV_FAULT_POSITION_SENSOR,
     "position_sensor: reading -0.6 mm outside [-0.5, 6] mm"},
    {"pos nan", inj_pos_nan, ECAV_FAULT_POSITION_SENSOR, "position_sensor: reading nan mm is not finite"},
    {"pos inf", inj_pos_inf, ECAV_FAULT_POSITION_SENSOR, "position_sensor: reading -inf mm is not finite"},
    {"pressure", inj_pressure, ECAV_FAULT_SUPPLY_PRESSURE,
     "supply_pressure: reading 100.5 bar above p_supply_max_bar 100 bar"},
    {"pressure nan", inj_pressure_nan, ECAV_FAULT_SENSOR,
     "sensor: p_supply_bar reading nan bar is not finite"},
    {"current nan", inj_current_nan, ECAV_FAULT_SENSOR, "sensor: coil_a[close] reading nan A is not finite"},
    {"backend io", inj_backend_io, ECAV_FAULT_BACKEND_IO,
     "backend_io: raised by the service (faults 0x00000040)"},
    {"overrun", inj_overrun, ECAV_FAULT_LOOP_OVERRUN,
     "loop_overrun: raised by the service (faults 0x00000080)"},
    {"sensor", inj_sensor, ECAV_FAULT_SENSOR, "sensor: raised by the backend (faults 0x00000100)"},
    {"coil", inj_coil, ECAV_FAULT_COIL | ECAV_FAULT_POSITION_SENSOR,
     "position_sensor: raised by the backend (faults 0x00000208)"},
};

/* Each fault, injected in every driving mode (peak, hold, release, position), switches the coils off in that
 * same step and latches. */
static void test_fault_table(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
        for (int when = 0; when < 4; when++) {
            const struct fault_case *f = &cases[i];
            struct ctl_config cfg;
            struct ctl *c;
            struct ctl_input in;
            struct ctl_output o;
            int pre;

            ctl_config_default(ECAV_VALVE_POPPET, &cfg);
            c = make_cfg(&cfg);
            assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 1), 0);
            assert_int_equal(cmd(c, when == 3 ? CTL_CMD_SET_POSITION : CTL_CMD_OPEN, 3.0, 2), 0);
            pre = when == 0 ? 10 : 100;
            for (int n = 0; n < pre; n++) {
                nominal(&in, 3.0);
                assert_int_equal(ctl_step(c, &in, DT, &o), 0);
            }
            if (when == 2) {
                assert_int_equal(cmd(c, CTL_CMD_STOP, 0, 3), 0);
                nominal(&in, 3.0);
                assert_int_equal(ctl_step(c, &in, DT, &o), 0);
                assert_int_equal(o.mode, CTL_MODE_RELEASE);
            }
            assert_int_equal(o.state, CTL_ARMED);
            assert_true(o.drive.coil[0].polarity != 0 || o.drive.coil[1].polarity != 0 || when == 3);

            nominal(&in, 3.0);
            f->inject(&in);
            assert_int_equal(ctl_step(c, &in, DT, &o), 0);
            if (o.state != CTL_FAULT)
                fail_msg("%s (when %d): state %s", f->name, when, ctl_state_name(o.state));
            assert_coils_off(&o);
            assert_int_equal(o.mode, CTL_MODE_SAFE);
            assert_int_equal(o.faults, f->bits);
            assert_string_equal(o.fault_reason, f->reason);

            /* Latched: nominal readings do not clear it, motion and ARM are refused. */
            for (int n = 0; n < 50; n++) {
                nominal(&in, 3.0);
                assert_int_equal(ctl_step(c, &in, DT, &o), 0);
                assert_int_equal(o.state, CTL_FAULT);
                assert_coils_off(&o);
            }
            assert_int_equal(o.faults, f->bits);
            assert_string_equal(o.fault_reason, f->reason);
            assert_int_equal(cmd(c, CTL_CMD_OPEN, 0, 4), -EPERM);
            assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 5), -EPERM);
            assert_int_equal(cmd(c, CTL_CMD_RESET, 0, 6), 0);
            nominal(&in, 3.0);
            assert_int_equal(ctl_step(c, &in, DT, &o), 0);
            assert_int_equal(o.state, CTL_DISARMED);
            assert_int_equal(o.faults, 0);
            assert_string_equal(o.fault_reason, "");
            assert_coils_off(&o);
            assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 7), 0);
            ctl_destroy(c);
        }
    }
}

/* The first fault's reason stays; later faults still add their bits. */
static void test_first_reason_kept(void **state)
{
    struct ctl_config cfg;
    struct ctl *c;
    struct ctl_input in;
    struct ctl_output o;
    (void)state;

    ctl_config_default(ECAV_VALVE_SPOOL, &cfg);
    c = make_cfg(&cfg);
    nominal(&in, 0.0);
    in.sensors.p_supply_bar = 120.0;
    assert_int_equal(ctl_step(c, &in, DT, &o), 0); /* faults in DISARMED too */
    assert_int_equal(o.state, CTL_FAULT);
    nominal(&in, 0.0);
    in.sensors.position_mm = 8.0;
    in.sensors.coil_a[0] = 20.0;
    assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    assert_int_equal(o.faults,
                     ECAV_FAULT_SUPPLY_PRESSURE | ECAV_FAULT_POSITION_SENSOR | ECAV_FAULT_OVERCURRENT_PEAK);
    assert_string_equal(o.fault_reason, "supply_pressure: reading 120 bar above p_supply_max_bar 100 bar");
    /* A fault that persists through RESET latches again on the next step. */
    assert_int_equal(cmd(c, CTL_CMD_RESET, 0, 1), 0);
    assert_int_equal(ctl_get_state(c), CTL_DISARMED);
    assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    assert_int_equal(o.state, CTL_FAULT);
    assert_string_equal(o.fault_reason, "position_sensor: reading 8 mm outside [-4, 4] mm");
    ctl_destroy(c);
}

/* Continuous over-current: |i| above 3 A for longer than 200 ms, i.e. on the 1001st sample in a row. */
static void test_overcurrent_continuous(void **state)
{
    struct ctl_config cfg;
    struct ctl *c;
    struct ctl_input in;
    struct ctl_output o;
    (void)state;

    ctl_config_default(ECAV_VALVE_POPPET, &cfg);
    c = make_cfg(&cfg);
    assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 1), 0);
    assert_int_equal(cmd(c, CTL_CMD_OPEN, 0, 2), 0);
    /* 999 samples above, one at the limit (not above) resets the timer. */
    for (int n = 0; n < 999; n++) {
        nominal(&in, 2.0);
        in.sensors.coil_a[0] = 3.01;
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    }
    nominal(&in, 2.0);
    in.sensors.coil_a[0] = 3.0;
    assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    for (int n = 1; n <= 1000; n++) {
        nominal(&in, 2.0);
        in.sensors.coil_a[1] = -3.5; /* the sign does not matter */
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
        if (o.state != CTL_ARMED)
            fail_msg("faulted after %d samples", n);
    }
    nominal(&in, 2.0);
    in.sensors.coil_a[1] = -3.5;
    assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    assert_int_equal(o.state, CTL_FAULT);
    assert_int_equal(o.faults, ECAV_FAULT_OVERCURRENT_CONT);
    assert_string_equal(o.fault_reason,
                        "overcurrent_continuous: coil close -3.5 A above 3 A for longer than 200 ms");
    assert_coils_off(&o);
    ctl_destroy(c);
}

/* Stuck sensor: bit-identical readings while the drive should move the valve, for position_stuck_ms. */
static void test_position_stuck(void **state)
{
    struct ctl_config cfg;
    struct ctl *c;
    struct ctl_input in;
    struct ctl_output o;
    int n;
    (void)state;

    /* During a forward peak (5 ms stuck limit, 12 ms peak): the 25th identical reading faults. The first
     * reading after the command has no predecessor under drive. */
    ctl_config_default(ECAV_VALVE_POPPET, &cfg);
    cfg.limits.position_stuck_ms = 5.0;
    c = make_cfg(&cfg);
    assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 1), 0);
    assert_int_equal(cmd(c, CTL_CMD_OPEN, 0, 2), 0);
    nominal(&in, 1.0);
    in.sensors.position_mm = 1.0;
    for (n = 0; n < 100; n++) {
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
        if (o.state == CTL_FAULT)
            break;
    }
    assert_int_equal(n, 25);
    assert_int_equal(o.faults, ECAV_FAULT_POSITION_SENSOR);
    assert_string_equal(o.fault_reason, "position_sensor: reading 1 mm bit-identical for 5 ms while driven");
    assert_coils_off(&o);
    ctl_destroy(c);

    /* A hold on the end stop does not count: 2 s of identical readings after the peak, no fault. */
    ctl_config_default(ECAV_VALVE_POPPET, &cfg);
    c = make_cfg(&cfg);
    assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 1), 0);
    assert_int_equal(cmd(c, CTL_CMD_OPEN, 0, 2), 0);
    for (n = 0; n < 60; n++) {
        nominal(&in, 4.0);
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    }
    nominal(&in, 4.0);
    in.sensors.position_mm = 4.0;
    for (n = 0; n < 10000; n++)
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    assert_int_equal(o.state, CTL_ARMED);
    ctl_destroy(c);

    /* Position mode pushing with an error outside the deadband (1.5 mm, below the following-error limit):
     * faults after 100 ms = 500 samples (the first is the reference). */
    ctl_config_default(ECAV_VALVE_POPPET, &cfg);
    c = make_cfg(&cfg);
    assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 1), 0);
    assert_int_equal(cmd(c, CTL_CMD_SET_POSITION, 2.0, 2), 0);
    nominal(&in, 1.2);
    in.sensors.position_mm = 1.2;
    for (n = 1; n < 2000; n++) {
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
        if (o.state == CTL_FAULT)
            break;
    }
    assert_int_equal(n, 501);
    assert_int_equal(o.faults, ECAV_FAULT_POSITION_SENSOR);
    ctl_destroy(c);

    /* Position loop at rest inside its deadband: nothing should move, identical readings are fine. */
    ctl_config_default(ECAV_VALVE_POPPET, &cfg);
    c = make_cfg(&cfg);
    assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 1), 0);
    assert_int_equal(cmd(c, CTL_CMD_SET_POSITION, 2.0, 2), 0);
    nominal(&in, 2.0);
    in.sensors.position_mm = 2.004;
    in.sensors.coil_a[0] = in.sensors.coil_a[1] = 0.0;
    for (n = 1; n < 5000; n++)
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    assert_int_equal(o.state, CTL_ARMED);
    assert_int_equal(o.drive.coil[ECAV_COIL_OPEN].polarity, 1); /* holding against the spring */
    ctl_destroy(c);

    /* position_stuck_ms = 0 disables the check. */
    ctl_config_default(ECAV_VALVE_POPPET, &cfg);
    cfg.limits.position_stuck_ms = 0.0;
    c = make_cfg(&cfg);
    assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 1), 0);
    assert_int_equal(cmd(c, CTL_CMD_SET_POSITION, 2.0, 2), 0);
    for (n = 1; n < 900; n++)
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    assert_int_equal(o.state, CTL_ARMED);
    ctl_destroy(c);
}

/* Following error: above 1 mm for longer than 200 ms, in position mode only. */
static void test_following_error(void **state)
{
    struct ctl_config cfg;
    struct ctl *c;
    struct ctl_input in;
    struct ctl_output o;
    int n;
    (void)state;

    ctl_config_default(ECAV_VALVE_POPPET, &cfg);
    c = make_cfg(&cfg);
    assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 1), 0);
    assert_int_equal(cmd(c, CTL_CMD_SET_POSITION, 3.0, 2), 0);
    for (n = 1; n < 5000; n++) {
        nominal(&in, 1.5);
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
        if (o.state == CTL_FAULT)
            break;
    }
    assert_int_equal(n, 1001);
    assert_int_equal(o.faults, ECAV_FAULT_FOLLOWING_ERROR);
    assert_non_null(strstr(o.fault_reason, "following_error: |3 - 1.")); /* 1.5 +- noise */
    assert_non_null(strstr(o.fault_reason, "above 1 mm for longer than 200 ms"));
    assert_coils_off(&o);
    ctl_destroy(c);

    /* The same error in on/off mode is no fault. */
    c = make_cfg(&cfg);
    assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 1), 0);
    assert_int_equal(cmd(c, CTL_CMD_OPEN, 0, 2), 0);
    for (n = 1; n < 5000; n++) {
        nominal(&in, 1.5);
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    }
    assert_int_equal(o.state, CTL_ARMED);
    ctl_destroy(c);
}

/* ESTOP: coils off with no release pulse, supply and disk to 0; faults during ESTOP keep ESTOP. */
static void test_estop(void **state)
{
    struct ctl_config cfg;
    struct ctl *c;
    struct ctl_input in;
    struct ctl_output o;
    (void)state;

    ctl_config_default(ECAV_VALVE_POPPET, &cfg);
    c = make_cfg(&cfg);
    assert_int_equal(cmd(c, CTL_CMD_ARM, 0, 1), 0);
    assert_int_equal(cmd(c, CTL_CMD_OPEN, 0, 2), 0);
    for (int n = 0; n < 100; n++) {
        nominal(&in, 2.0);
        assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    }
    assert_int_equal(cmd(c, CTL_CMD_ESTOP, 0, 3), 0);
    nominal(&in, 2.0);
    assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    assert_int_equal(o.state, CTL_ESTOP);
    assert_coils_off(&o);
    assert_true(o.drive.supply_v == 0.0 && o.drive.disk_rpm == 0.0);
    assert_string_equal(o.fault_reason, "estop: commanded (seq 3)");
    nominal(&in, 2.0);
    in.faults = ECAV_FAULT_BACKEND_IO;
    assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    assert_int_equal(o.state, CTL_ESTOP);
    assert_int_equal(o.faults, ECAV_FAULT_BACKEND_IO);
    assert_int_equal(cmd(c, CTL_CMD_RESET, 0, 4), 0);
    nominal(&in, 2.0);
    assert_int_equal(ctl_step(c, &in, DT, &o), 0);
    assert_int_equal(o.state, CTL_DISARMED);
    assert_true(o.drive.supply_v == 55.0 && o.drive.disk_rpm == 300.0);
    ctl_destroy(c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fault_table),
        cmocka_unit_test(test_first_reason_kept),
        cmocka_unit_test(test_overcurrent_continuous),
        cmocka_unit_test(test_position_stuck),
        cmocka_unit_test(test_following_error),
        cmocka_unit_test(test_estop),
    };

    return cmocka_run_group_tests_name("ctl_fault", tests, NULL, NULL);
}
