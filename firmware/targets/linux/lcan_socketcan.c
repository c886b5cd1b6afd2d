/* lcan_socketcan.c - lcan_open() on a SocketCAN interface: a CAN_RAW socket bound to it, no
 * receive filter (every frame on the bus reaches the ECU task, which ignores or counts what is
 * not for it), own frames not looped back to this socket (the CAN_RAW default), kernel receive
 * time stamps (SO_TIMESTAMPNS), non-blocking. */
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include "lcan.h"

#define HOW_TO_CREATE                                                                           \
    "create it: sudo modprobe vcan; sudo ip link add dev %s type vcan; sudo ip link set up %s " \
    "(or sudo tools/vcan-up.sh %s)"

static int fail(lcan_t *c, int fd)
{
    if (fd >= 0) {
        (void)close(fd);
    }
    c->fd = -1;
    return LCAN_EXIT_USAGE;
}

int lcan_open(lcan_t *c, const char *iface, char *err, size_t errlen)
{
    struct sockaddr_can addr;
    struct ifreq ifr;
    unsigned int idx;
    int fd;
    int rc;
    c->fd = -1;
    (void)snprintf(c->name, sizeof c->name, "%s", iface);
    if ((iface[0] == '\0') || (strlen(iface) >= (size_t)IFNAMSIZ)) {
        (void)snprintf(err, errlen, "bad interface name '%s' (1 to %d characters)", iface,
                       IFNAMSIZ - 1);
        return fail(c, -1);
    }
    idx = if_nametoindex(iface);
    if (idx == 0U) {
        const int why = errno;
        const int probe = socket(PF_CAN, SOCK_RAW, CAN_RAW); /* loads can.ko if it exists */
        const int no_can = (probe < 0) && (errno == EAFNOSUPPORT);
        if (probe >= 0) {
            (void)close(probe);
        }
        (void)snprintf(err, errlen, "no CAN interface %s (%s); " HOW_TO_CREATE "%s", iface,
                       strerror(why), iface, iface, iface,
                       (no_can != 0) ? "; but this kernel has no SocketCAN (CONFIG_CAN): run in "
                                       "a VM that has it, tools/vm/run.sh"
                                     : "");
        return fail(c, -1);
    }
    fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        (void)snprintf(err, errlen,
                       "cannot open a SocketCAN socket for %s (%s): this kernel has no CAN "
                       "(CONFIG_CAN, CONFIG_CAN_RAW); run in a VM that has it: tools/vm/run.sh",
                       iface, strerror(errno));
        return fail(c, -1);
    }
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)idx;
    if (bind(fd, (struct sockaddr *)&addr, (socklen_t)sizeof addr) != 0) {
        (void)snprintf(err, errlen, "%s is not a usable CAN interface (bind: %s)", iface,
                       strerror(errno));
        return fail(c, fd);
    }
    memset(&ifr, 0, sizeof ifr);
    (void)snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", iface);
    if ((ioctl(fd, SIOCGIFFLAGS, &ifr) == 0) && ((ifr.ifr_flags & IFF_UP) == 0)) {
        (void)snprintf(err, errlen, "CAN interface %s is down: sudo ip link set up %s", iface, iface);
        return fail(c, fd);
    }
    rc = lcan_setup_fd(fd);
    if (rc != 0) {
        (void)snprintf(err, errlen, "%s: cannot set up the socket (%s)", iface, strerror(-rc));
        return fail(c, fd);
    }
    c->fd = fd;
    return 0;
}
