/* lcan_fd.c - lcan_open() of the test build (aseha-ecu-linux-fd-san): "-i N" names an inherited
 * descriptor N, one end of an AF_UNIX SOCK_SEQPACKET socket pair whose other end a host test
 * holds; each datagram is one struct can_frame, in both directions.  The kernel stamps a datagram
 * when it is sent (SO_TIMESTAMPNS on the receiving end), as vcan stamps a frame when it is
 * looped back: the test sends PlantSensors frames paced in real time and reads the ECU's frames. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>

#include "lcan.h"

int lcan_open(lcan_t *c, const char *iface, char *err, size_t errlen)
{
    char *end = NULL;
    long n;
    int type = 0;
    socklen_t len = (socklen_t)sizeof type;
    int rc;
    c->fd = -1;
    (void)snprintf(c->name, sizeof c->name, "%s", iface);
    errno = 0;
    n = strtol(iface, &end, 10);
    if ((errno != 0) || (end == iface) || (*end != '\0') || (n < 0) || (n > 65535)) {
        (void)snprintf(err, errlen, "bad interface '%s': this test build takes a descriptor number",
                       iface);
        return LCAN_EXIT_USAGE;
    }
    if ((getsockopt((int)n, SOL_SOCKET, SO_TYPE, &type, &len) != 0) || (type != SOCK_SEQPACKET)) {
        (void)snprintf(err, errlen, "descriptor %ld is not an AF_UNIX SOCK_SEQPACKET socket (%s)", n,
                       (errno != 0) ? strerror(errno) : "wrong type");
        return LCAN_EXIT_USAGE;
    }
    rc = lcan_setup_fd((int)n);
    if (rc != 0) {
        (void)snprintf(err, errlen, "descriptor %ld: cannot set up (%s)", n, strerror(-rc));
        return LCAN_EXIT_USAGE;
    }
    c->fd = (int)n;
    return 0;
}
