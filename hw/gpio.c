/* GPIO output lines through sysfs or the GPIO character device (see hw_gpio.h). */
#include "ecav/hw_gpio.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <linux/gpio.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sysfs.h"

#define EXPORT_WAIT_MS 2000

struct hw_gpio {
    enum hw_gpio_driver driver;
    unsigned int line;
    int safe_value;
    int fd; /* sysfs: value file; cdev: line request */
    char path[PATH_MAX];
};

static int sysfs_open(struct hw_gpio *g, const struct hw_gpio_config *cfg, char *err, size_t errlen)
{
    const char *root = cfg->sysfs_root;
    unsigned int num = cfg->sysfs_base + cfg->line;
    int phys = (cfg->safe_value ? 1 : 0) ^ (cfg->active_low ? 1 : 0);
    char dir[PATH_MAX], path[PATH_MAX], al[PATH_MAX], buf[32];
    struct stat st;
    int r, fresh = 0;

    if (hw_path(dir, sizeof(dir), root, "/sys/class/gpio/gpio%u", num) < 0) {
        hw_set_err(err, errlen, "gpio %u: path under %s too long", num, root);
        return -ENAMETOOLONG;
    }
    if (stat(dir, &st) < 0) {
        /* Not exported yet. A real kernel creates gpioN on export; EBUSY means someone else just did. */
        if (hw_path(path, sizeof(path), root, "/sys/class/gpio/export") < 0)
            return -ENAMETOOLONG;
        snprintf(buf, sizeof(buf), "%u", num);
        r = hw_attr_write(path, buf, err, errlen);
        if (r < 0 && r != -EBUSY)
            return r;
        fresh = 1;
    }
    if (hw_path(path, sizeof(path), root, "/sys/class/gpio/gpio%u/direction", num) < 0)
        return -ENAMETOOLONG;
    if (fresh) {
        r = hw_wait_writable(path, EXPORT_WAIT_MS);
        if (r < 0) {
            hw_set_err(err, errlen, "gpio %u exported but %s is not writable: %s", num, path, strerror(-r));
            return r;
        }
    }

    /* active_low first: "low"/"high" below set the raw level, value writes are logical. */
    if (hw_path(al, sizeof(al), root, "/sys/class/gpio/gpio%u/active_low", num) < 0)
        return -ENAMETOOLONG;
    r = hw_attr_write(al, cfg->active_low ? "1" : "0", err, errlen);
    if (r < 0)
        return r;
    r = hw_attr_write(path, phys ? "high" : "low", err, errlen);
    if (r < 0)
        return r;

    if (hw_path(g->path, sizeof(g->path), root, "/sys/class/gpio/gpio%u/value", num) < 0)
        return -ENAMETOOLONG;
    r = hw_attr_open(g->path, err, errlen);
    if (r < 0)
        return r;
    g->fd = r;
    return 0;
}

static int cdev_open(struct hw_gpio *g, const struct hw_gpio_config *cfg, char *err, size_t errlen)
{
    struct gpio_v2_line_request req;
    int chip, r;

    if (!cfg->chip_path || !*cfg->chip_path) {
        hw_set_err(err, errlen, "gpio %u: no chip path", cfg->line);
        return -EINVAL;
    }
    snprintf(g->path, sizeof(g->path), "%s", cfg->chip_path);
    chip = open(cfg->chip_path, O_RDWR | O_CLOEXEC);
    if (chip < 0) {
        r = -errno;
        hw_set_err(err, errlen, "cannot open %s: %s", cfg->chip_path, strerror(-r));
        return r;
    }
    memset(&req, 0, sizeof(req));
    req.offsets[0] = cfg->line;
    req.num_lines = 1;
    snprintf(req.consumer, sizeof(req.consumer), "%s", cfg->consumer ? cfg->consumer : "ecavd");
    req.config.flags = GPIO_V2_LINE_FLAG_OUTPUT | (cfg->active_low ? GPIO_V2_LINE_FLAG_ACTIVE_LOW : 0);
    /* The initial output value is given with the request, so the line comes up already safe. */
    req.config.num_attrs = 1;
    req.config.attrs[0].attr.id = GPIO_V2_LINE_ATTR_ID_OUTPUT_VALUES;
    req.config.attrs[0].attr.values = cfg->safe_value ? 1 : 0;
    req.config.attrs[0].mask = 1;
    if (ioctl(chip, GPIO_V2_GET_LINE_IOCTL, &req) < 0) {
        r = -errno;
        close(chip);
        hw_set_err(err, errlen, "cannot request line %u of %s: %s", cfg->line, cfg->chip_path, strerror(-r));
        return r;
    }
    close(chip);
    g->fd = req.fd;
    return 0;
}

int hw_gpio_create(const struct hw_gpio_config *cfg, struct hw_gpio **ret, char *err, size_t errlen)
{
    struct hw_gpio *g;
    int r;

    if (!cfg || !ret || (cfg->driver != HW_GPIO_SYSFS && cfg->driver != HW_GPIO_CDEV)) {
        hw_set_err(err, errlen, "invalid gpio configuration");
        return -EINVAL;
    }
    g = calloc(1, sizeof(*g));
    if (!g)
        return -ENOMEM;
    g->driver = cfg->driver;
    g->line = cfg->line;
    g->safe_value = cfg->safe_value ? 1 : 0;
    g->fd = -1;
    r = cfg->driver == HW_GPIO_SYSFS ? sysfs_open(g, cfg, err, errlen) : cdev_open(g, cfg, err, errlen);
    if (r < 0) {
        free(g);
        return r;
    }
    /* sysfs: direction already set the level; write the logical value too, so value agrees on every kernel.
     */
    r = hw_gpio_safe(g);
    if (r < 0) {
        hw_set_err(err, errlen, "cannot write %s: %s", g->path, strerror(-r));
        close(g->fd);
        free(g);
        return r;
    }
    *ret = g;
    return 0;
}

int hw_gpio_set(struct hw_gpio *g, int value)
{
    if (g->driver == HW_GPIO_SYSFS)
        return hw_attr_pwrite(g->fd, value ? "1\n" : "0\n", 2);

    struct gpio_v2_line_values v = {.bits = value ? 1 : 0, .mask = 1};
    if (ioctl(g->fd, GPIO_V2_LINE_SET_VALUES_IOCTL, &v) < 0)
        return -errno;
    return 0;
}

int hw_gpio_safe(struct hw_gpio *g)
{
    if (!g)
        return 0;
    return hw_gpio_set(g, g->safe_value);
}

void hw_gpio_destroy(struct hw_gpio *g)
{
    if (!g)
        return;
    if (g->fd >= 0) {
        (void)hw_gpio_safe(g);
        close(g->fd);
    }
    free(g);
}

unsigned int hw_gpio_line(const struct hw_gpio *g)
{
    return g->line;
}

const char *hw_gpio_path(const struct hw_gpio *g)
{
    return g->path;
}
