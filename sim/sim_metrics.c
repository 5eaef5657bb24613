/* Response metrics by the thesis's Section 6.7 definitions. */
#include <errno.h>
#include <math.h>

#include "ecav/sim.h"

/* First time after t_cmd at which the signal, normalised to 0 (y0) .. 1 (y1), reaches level; NAN if never. */
static double crossing(const double *t, const double *y, size_t n, double t_cmd, double y0, double y1,
                       double level)
{
    double span = y1 - y0;
    double prev_t = NAN, prev_u = NAN;

    for (size_t i = 0; i < n; i++) {
        double u = (y[i] - y0) / span;

        if (t[i] < t_cmd)
            continue;
        if (u >= level) {
            if (isnan(prev_u) || prev_u >= level)
                return t[i];
            return prev_t + (level - prev_u) / (u - prev_u) * (t[i] - prev_t);
        }
        prev_t = t[i];
        prev_u = u;
    }
    return NAN;
}

int sim_response_metrics(const double *t, const double *y, size_t n, double t_cmd_s, double y0, double y1,
                         struct sim_response *ret)
{
    double t10, t90;

    if (!t || !y || !ret || n < 2 || !isfinite(y0) || !isfinite(y1) || y0 == y1)
        return -EINVAL;
    t10 = crossing(t, y, n, t_cmd_s, y0, y1, 0.1);
    t90 = crossing(t, y, n, t_cmd_s, y0, y1, 0.9);
    if (isnan(t10) || isnan(t90))
        return -ENODATA;
    ret->t10_s = t10;
    ret->t90_s = t90;
    ret->t98_s = crossing(t, y, n, t_cmd_s, y0, y1, 0.98);
    ret->delay_s = t10 - t_cmd_s;
    ret->transition_s = t90 - t10;
    ret->total_s = t90 - t_cmd_s;
    return 0;
}
